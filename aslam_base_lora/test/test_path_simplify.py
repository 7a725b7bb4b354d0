"""Douglas-Peucker path thinning before the radio."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np

from aslam_base_lora.core.path_simplify import _point_segment_distance, simplify_path


def test_grid_staircase_collapses_to_corners():
    line = [(0.05 * i, 0.0) for i in range(41)] + [(2.0, 0.05 * j) for j in range(1, 21)]
    out = simplify_path(line, 0.02)
    assert out.tolist() == [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]]


def test_zero_tolerance_keeps_all_but_duplicates():
    pts = [(0, 0), (0, 0), (1, 0.001), (2, 0)]
    assert len(simplify_path(pts, 0.0)) == 3


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=2, max_size=40),
       st.floats(0.001, 0.5))
def test_every_dropped_point_is_within_tolerance(pts, tol):
    out = simplify_path(pts, tol)
    src = simplify_path(pts, 0.0)
    assert np.allclose(out[0], src[0]) and np.allclose(out[-1], src[-1])
    dists = np.full(len(src), np.inf)
    for a, b in zip(out, out[1:]):
        dists = np.minimum(dists, _point_segment_distance(src, a, b))
    assert np.all(dists <= tol + 1e-9) or len(out) == 1
