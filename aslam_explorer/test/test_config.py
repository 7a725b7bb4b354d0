"""Explorer parameters (config.py) and their validation; AOI coverage on its own map."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_common.params import ParameterError, from_values, spec_map, specs
from aslam_explorer.config import NODES, ExplorerConfig, ExplorerNodeConfig
from aslam_explorer.core.coverage import map_coverage


def test_every_parameter_has_a_description_and_the_old_defaults():
    table = {s.name: s for cls in NODES['explorer'] for s in specs(cls)}
    # + map_to_odom_silence_s, map_silence_travel_m, base_silence_s; + the scan guard's 9,
    # laser_mount and base_frame; + the five SLAM-lost (relocalise) settings
    assert len(table) == 67
    assert all(s.description for s in table.values())
    for name, value in {'max_iterations': 50, 'strategy': 'paper', 'segment_m': 6.0,
                        'aoi': (0.0, 0.0, 0.0, 0.0), 'autostart': False, 'max_speed_mps': 0.0,
                        'tick_period_s': 0.1, 'path_frame': 'odom'}.items():
        assert table[name].default == value
    runtime = {name for name, s in table.items() if s.runtime}
    assert runtime == {'strategy', 'max_iterations', 'silence_limit_s', 'startup_timeout_s',
                       'return_home', 'max_speed_mps'}


def test_defaults_validate_and_values_convert():
    node = from_values(ExplorerNodeConfig, {})
    assert node.area is None and node.autostart is False
    assert from_values(ExplorerConfig, {}) == ExplorerConfig()
    node = from_values(ExplorerNodeConfig, {'aoi': [0, 30, -1.25, 1.25]})
    assert node.area == (0.0, 30.0, -1.25, 1.25)
    cfg = from_values(ExplorerConfig, {'max_iterations': 13, 'arrival_tolerance_m': 1})
    assert cfg.max_iterations == 13 and cfg.arrival_tolerance_m == 1.0


@pytest.mark.parametrize('values, name', [
    ({'aoi': [1.0, 0.0, 0.0, 1.0]}, 'aoi'), ({'aoi': [1.0, 2.0]}, 'aoi'),
    ({'max_iterations': 2.5}, 'max_iterations'), ({'return_home': 'yes'}, 'return_home'),
    ({'tick_period_s': 0.0}, 'tick_period_s'), ({'strategy': ''}, 'strategy'),
    ({'strategy': 'bogus'}, 'strategy'),
    ({'arrival_timeout_min_s': 50.0, 'arrival_timeout_max_s': 10.0}, 'arrival_timeout_max_s'),
    ({'max_speed_mps': -0.1}, 'max_speed_mps'),
    ({'save_free_thresh': 0.7}, 'save_free_thresh'), ({'path_frame': 'base'}, 'path_frame')])
def test_bad_values_name_the_parameter(values, name):
    cls = ExplorerConfig if name in spec_map(ExplorerConfig) else ExplorerNodeConfig
    with pytest.raises(ParameterError, match=name):
        from_values(cls, values)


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
