"""Faster exact parts (field, percentile, pose-graph products and matrix, candidates)."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_slam.core import correlative
from aslam_slam.core.correlative import LikelihoodField, gaussian_dilation
from aslam_slam.core.loop_closure import nearest_spread
from aslam_slam.core.pose_graph import NormalPattern, matmul3


def _sparse_image(seed, shape, n_hits, edge):
    """Return a binary hit image, hits anywhere (edge: some on its border)."""
    rng = np.random.default_rng(seed)
    img = np.zeros(shape, np.float32)
    iy = rng.integers(0, shape[0], n_hits)
    ix = rng.integers(0, shape[1], n_hits)
    img[iy, ix] = 1.0
    if edge:
        img[0, rng.integers(0, shape[1])] = img[rng.integers(0, shape[0]), -1] = 1.0
    return img


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), h=st.integers(1, 70), w=st.integers(1, 70),
       n_hits=st.integers(0, 30), sigma=st.sampled_from([0.6, 1.0, 1.2, 1.6, 2.0]),
       edge=st.booleans())
def test_cropped_dilation_equals_the_whole_image_passes(seed, h, w, n_hits, sigma, edge):
    img = _sparse_image(seed, (h, w), n_hits, edge)
    reach = int(math.ceil(3.0 * sigma))
    whole = correlative._dilate(img, sigma, reach)
    out = gaussian_dilation(img, sigma)
    assert out.dtype == np.float32 and out.shape == img.shape
    assert np.array_equal(out, whole)            # bit for bit
    iy, ix = np.nonzero(img)
    if len(iy):                                   # the hits' box given: the same again
        box = ((iy.min(), iy.max() + 1), (ix.min(), ix.max() + 1))
        assert np.array_equal(gaussian_dilation(img, sigma, support=box), whole)


def test_cropped_dilation_of_grey_values_equals_the_whole_image_passes():
    rng = np.random.default_rng(3)
    img = np.zeros((80, 90), np.float32)
    img[20:40, 30:35] = rng.uniform(0.0, 1.0, (20, 5)).astype(np.float32)
    assert np.array_equal(gaussian_dilation(img, 1.6), correlative._dilate(img, 1.6, 5))
    assert not gaussian_dilation(np.zeros((5, 7), np.float32), 1.6).any()


def _plain_dilation(image, sigma_cells, reach):
    """Return the two max-product passes as written first: a product per shift and side."""
    weights = np.exp(-0.5 * (np.arange(1, reach + 1) / sigma_cells) ** 2).astype(np.float32)
    out = image.astype(np.float32, copy=True)
    for axis in (0, 1):
        src = out.copy() if axis else image.astype(np.float32)
        n = src.shape[axis]
        for d, w in zip(range(1, min(reach, n - 1) + 1), weights):
            lo = [slice(None)] * 2
            hi = [slice(None)] * 2
            lo[axis], hi[axis] = slice(0, n - d), slice(d, n)
            np.maximum(out[tuple(lo)], w * src[tuple(hi)], out=out[tuple(lo)])
            np.maximum(out[tuple(hi)], w * src[tuple(lo)], out=out[tuple(hi)])
    return out


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), h=st.integers(1, 40), w=st.integers(1, 40),
       sigma=st.sampled_from([0.6, 1.0, 1.6, 2.0]), grey=st.booleans())
def test_dilation_with_one_product_per_shift_equals_the_plain_passes(seed, h, w, sigma, grey):
    rng = np.random.default_rng(seed)
    img = _sparse_image(seed, (h, w), 20, True)
    if grey:
        img *= rng.uniform(0.0, 1.0, img.shape).astype(np.float32)
    reach = int(math.ceil(3.0 * sigma))
    out = correlative._dilate(img, sigma, reach)
    assert np.array_equal(out, _plain_dilation(img, sigma, reach))      # bit for bit
    assert (out >= img).all() and out.max() == img.max()


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), h=st.integers(1, 60), w=st.integers(1, 60),
       n_hits=st.integers(0, 60), sigma=st.sampled_from([0.6, 1.0, 1.2, 1.6, 2.0]),
       edge=st.booleans())
def test_binary_dilation_equals_the_plain_passes(seed, h, w, n_hits, sigma, edge):
    img = _sparse_image(seed, (h, w), n_hits, edge)
    reach = int(math.ceil(3.0 * sigma))
    want = _plain_dilation(img, sigma, reach)
    assert np.array_equal(correlative._dilate(img, sigma, reach, binary=True), want)
    out = gaussian_dilation(img, sigma, binary=True)
    assert out.dtype == np.float32 and np.array_equal(out, want)     # bit for bit


def test_the_binary_first_pass_is_the_nearest_hits_weight():
    img = np.zeros((9, 3), np.float32)
    img[2, 0] = img[7, 0] = img[4, 2] = 1.0
    w = np.float32([0.8, 0.5, 0.1])
    out = correlative._first_pass_binary(img, w)
    assert out[:, 0].tolist() == pytest.approx([0.5, 0.8, 1.0, 0.8, 0.5, 0.5, 0.8, 1.0, 0.8])
    assert out[:, 1].tolist() == [0.0] * 9
    assert out[:, 2].tolist() == pytest.approx([0.0, 0.1, 0.5, 0.8, 1.0, 0.8, 0.5, 0.1, 0.0])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), h=st.integers(1, 30), w=st.integers(1, 30),
       k=st.integers(1, 9), axis=st.integers(0, 1))
def test_window_max_is_the_plain_sliding_maximum(seed, h, w, k, axis):
    a = np.random.default_rng(seed).random((h + k - 1, w + k - 1)).astype(np.float32)
    got = correlative._window_max(a, k, axis)
    n = a.shape[axis]
    want = np.stack([np.take(a, range(j, j + k), axis=axis).max(axis=axis)
                     for j in range(n - k + 1)], axis=axis)
    assert np.array_equal(got, want)


def _block_max(fine, k):
    """Return coarse[i, j] = max(fine[i:i+k, j:j+k]), cell by cell."""
    h, w = fine.shape
    return np.array([[fine[i:i + k, j:j + k].max() for j in range(w)] for i in range(h)],
                    np.float32)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 40), block=st.integers(1, 5),
       unknown=st.booleans())
def test_coarse_level_is_the_block_max_of_the_fine_field(seed, n, block, unknown):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1.0, 1.0, (n, 2))
    field = LikelihoodField(pts, 0.05, 0.08, margin_m=0.3, block=block)
    if unknown:                                   # a dense fine field: no crop at all
        mask = rng.random(field.fine.shape) < 0.3
        field.set_unknown(mask.astype(np.float32), 0.2)
    assert np.array_equal(field.coarse, _block_max(field.fine, block))


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 400), seed=st.integers(0, 10_000), scale=st.sampled_from([1.0, 30.0]),
       repeats=st.booleans())
def test_percentile_90_is_numpys_to_the_bit(n, seed, scale, repeats):
    rng = np.random.default_rng(seed)
    v = rng.uniform(0.0, scale, n)
    if repeats:
        v = np.round(v, 1)                        # equal neighbours around the 90th
    assert correlative.percentile_90(v) == float(np.percentile(v, 90))


@settings(max_examples=20, deadline=None)
@given(n=st.integers(1, 50), seed=st.integers(0, 10_000))
def test_matmul3_is_einsums_product_to_the_bit(n, seed):
    rng = np.random.default_rng(seed)
    x, y = rng.normal(0.0, 10.0, (2, n, 3, 3))
    assert np.array_equal(matmul3(x, y), np.einsum('eij,ejk->eik', x, y))
    assert matmul3(x, y).flags.c_contiguous      # einsum over a strided copy sums otherwise
    assert np.array_equal(matmul3(x.transpose(0, 2, 1), y), np.einsum('eki,ekj->eij', x, y))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 30), m=st.integers(1, 300),
       repeat=st.booleans())
def test_normal_pattern_builds_the_csc_matrix_coo_tocsc_builds_to_the_bit(seed, n, m, repeat):
    from scipy.sparse import coo_matrix
    rng = np.random.default_rng(seed)
    rows, cols = rng.integers(0, n, m), rng.integers(0, n, m)
    if repeat:                                    # many duplicates, summed in scipy's order
        rows, cols = np.tile(rows, 3), np.tile(cols, 3)
    pattern = NormalPattern(rows, cols, n)
    for _ in range(3):
        vals = rng.normal(0.0, 1.0, len(rows)) * 10.0 ** rng.integers(-8, 8, len(rows))
        vals[rng.random(len(rows)) < 0.1] = -0.0
        want = coo_matrix((vals, (rows, cols)), shape=(n, n)).tocsc()
        got = pattern.matrix(vals)
        assert np.array_equal(got.indptr, want.indptr)
        assert np.array_equal(got.indices, want.indices)
        assert np.array_equal(got.data.view(np.int64), want.data.view(np.int64))   # ±0 too


def test_loop_verify_with_a_kept_submap_index_equals_a_fresh_one():
    from aslam_common import se2
    from aslam_slam.core.loop_closure import LoopClosureConfig, SubmapIndex, verify
    rng = np.random.default_rng(2)
    t = np.linspace(0.0, 1.0, 200)
    walls = np.concatenate([np.column_stack((8 * t - 4, np.full(200, -3.0))),
                            np.column_stack((np.full(200, 4.0), 6 * t - 3)),
                            np.column_stack((8 * t - 4, np.full(200, 3.0))),
                            np.column_stack((np.full(200, -4.0), 3 * t))])
    config = LoopClosureConfig()
    field = LikelihoodField(walls, 0.05, 0.06, margin_m=2.5)
    index = SubmapIndex(walls)
    for k in range(3):                            # the kept index serves every call
        true = (0.2 * k, -0.1, 0.05)
        scan = se2.transform_points(se2.inverse(true), walls[rng.choice(len(walls), 150)])
        kept = verify(walls, field, scan, (0.0, 0.0, 0.0), 0.5, 0.1, config, index)
        fresh = verify(walls, field, scan, (0.0, 0.0, 0.0), 0.5, 0.1, config)
        assert kept == fresh and kept[2] > 0.9
    assert index._voxels is not None and index._tree is not None


def _plain_nearest_spread(poses, travel, j, old, radius_m, min_travel_m, max_candidates):
    """Return nearest_spread's picks as first written: numpy scalars in the loop."""
    if len(old) == 0:
        return []
    d = np.hypot(*(poses[old, :2] - poses[j, :2]).T)
    near = old[d <= radius_m][np.argsort(d[d <= radius_m])]
    picked = []
    for i in near:
        if all(abs(travel[i] - travel[p]) > min_travel_m / 2 for p in picked):
            picked.append(int(i))
        if len(picked) >= max_candidates:
            break
    return picked


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 300), radius=st.floats(0.5, 20.0),
       min_travel=st.floats(0.0, 30.0), max_candidates=st.integers(1, 15))
def test_spread_candidates_equal_the_plain_loop(seed, n, radius, min_travel, max_candidates):
    rng = np.random.default_rng(seed)
    poses = np.column_stack((rng.uniform(-10, 10, (n, 2)), rng.uniform(-3, 3, n)))
    travel = np.cumsum(rng.uniform(0.0, 1.0, n))
    travel[rng.integers(0, n, n // 5)] = travel[0]        # some equal path lengths
    j = int(rng.integers(1, n))
    old = np.nonzero(travel[j] - travel[:j] >= min_travel / 3)[0]
    want = _plain_nearest_spread(poses, travel, j, old, radius, min_travel, max_candidates)
    got = nearest_spread(poses, list(travel), j, old, radius, min_travel, max_candidates)
    assert got == want and all(type(i) is int for i in got)
    assert got == nearest_spread(poses, travel, j, old, radius, min_travel, max_candidates)
