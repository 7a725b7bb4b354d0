"""Explorer parameter table and validation; AOI coverage on the explorer's own map."""


from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_explorer.config import parameter_table, settings_from_values
from aslam_explorer.core.coverage import map_coverage
from aslam_explorer.core.types import ExplorerConfig


def test_every_config_field_is_a_parameter_with_a_description():
    table = {name: (default, text) for name, default, text in parameter_table()}
    for name, value in ExplorerConfig().__dict__.items():
        assert table[name][0] == value and table[name][1]
    for name in ('aoi', 'autostart', 'max_speed_mps', 'tick_period_s'):
        assert name in table


def test_defaults_validate_and_values_convert():
    s = settings_from_values({})
    assert s.aoi is None and s.autostart is False and s.config == ExplorerConfig()
    s = settings_from_values({'aoi': [0, 30, -1.25, 1.25], 'max_iterations': 13,
                              'arrival_tolerance_m': 1})
    assert s.aoi == (0.0, 30.0, -1.25, 1.25)
    assert s.config.max_iterations == 13 and s.config.arrival_tolerance_m == 1.0


@pytest.mark.parametrize('values, name', [
    ({'aoi': [1.0, 0.0, 0.0, 1.0]}, 'aoi'), ({'aoi': [1.0, 2.0]}, 'aoi'),
    ({'max_iterations': 2.5}, 'max_iterations'), ({'return_home': 'yes'}, 'return_home'),
    ({'tick_period_s': 0.0}, 'tick_period_s'), ({'strategy': ''}, 'strategy'),
    ({'arrival_timeout_min_s': 50.0, 'arrival_timeout_max_s': 10.0}, 'arrival_timeout_max_s'),
    ({'max_speed_mps': -0.1}, 'max_speed_mps')])
def test_bad_values_name_the_parameter(values, name):
    with pytest.raises(ValueError, match=name):
        settings_from_values(values)


def test_coverage_counts_aoi_cells_beyond_the_grid_as_unknown():
    grid = np.zeros((10, 10), np.int8)           # 1 m x 1 m at 0.1 m, origin (0, 0), all known
    grid[:, 5:] = -1
    cov = map_coverage(grid, 0.1, (0.0, 0.0), (0.0, 1.0, 0.0, 1.0))
    assert (cov.aoi_cells, cov.unknown_cells, cov.pct) == (100, 50, 50.0)
    cov = map_coverage(grid, 0.1, (0.0, 0.0), (0.0, 2.0, 0.0, 1.0))   # half the AOI off-grid
    assert (cov.aoi_cells, cov.unknown_cells) == (200, 150)
    assert map_coverage(grid, 0.1, (0.0, 0.0), None).pct == 50.0


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 12), st.integers(1, 12), st.floats(-1, 1), st.floats(-1, 1),
       st.floats(-2, 2), st.floats(0.05, 3), st.floats(-2, 2), st.floats(0.05, 3),
       st.integers(0, 2**32 - 1))
def test_coverage_equals_a_cell_centre_count(w, h, ox, oy, x0, dx, y0, dy, seed):
    res = 0.25
    grid = np.random.default_rng(seed).choice(np.array([-1, 0, 100], np.int8), size=(h, w))
    aoi = (x0, x0 + dx, y0, y0 + dy)
    cov = map_coverage(grid, res, (ox, oy), aoi)
    # brute force over a generous cell range around the AOI
    total = known = 0
    for iy in range(-40, 60):
        for ix in range(-40, 60):
            cx, cy = ox + (ix + 0.5) * res, oy + (iy + 0.5) * res
            if aoi[0] - 1e-7 <= cx <= aoi[1] + 1e-7 and aoi[2] - 1e-7 <= cy <= aoi[3] + 1e-7:
                total += 1
                known += 0 <= ix < w and 0 <= iy < h and grid[iy, ix] >= 0
    assert cov.aoi_cells == total and cov.unknown_cells == total - known
