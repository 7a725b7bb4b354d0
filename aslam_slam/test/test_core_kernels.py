"""The SLAM core's compiled kernels against the numpy / KISS-ICP / scipy references they replace.

Random inputs (with points sharing cells, duplicates and queries outside the map) and real
ones (MIT CSAIL's local map and scans after 150 scans with odometry): the same values, bit
for bit where the kernel does the same float operations.
"""

import numpy as np
import pytest

from aslam_slam.core import block_search, correlative, refine
from aslam_slam.core.degeneracy import scan_normals
from aslam_slam.core.slam import Slam, SlamConfig


@pytest.fixture(scope='module')
def csail():
    """Return MIT CSAIL's local map after 150 scans and [(ranges, angles, registered pose)]."""
    from aslam_slam.datasets import carmen
    from aslam_testing import SHARED
    rec = carmen.read(SHARED / 'data' / 'logs' / 'mit-csail.clf')
    slam = Slam(SlamConfig())
    scans = []
    for kind, item in rec.events():
        if kind == 'odom':
            slam.add_odometry(item.stamp_s, item.pose, item.twist)
            continue
        result = slam.process_scan(item.stamp_s, item.ranges_m, item.angles_rad,
                                   rec.laser_mount)
        if result is not None:
            scans.append((np.asarray(item.ranges_m), np.asarray(item.angles_rad),
                          slam.registration.pose))
        if len(scans) >= 150:
            break
    return slam.registration.local_map_points(), scans


def random_clouds():
    rng = np.random.default_rng(7)
    for n in (1, 2, 50, 3000, 20000):
        pts = np.round(rng.uniform(-15.0, 25.0, (n, 2)), 3)     # many points share cells
        yield np.concatenate((pts, pts[:n // 10], pts[:n // 10] + 1e-7))   # duplicates
    yield np.array([[0.05, 0.1], [0.0999999, 0.1], [-0.05, -0.0], [-1e-12, 0.0]])  # edges


def assert_same_index(points):
    new, ref = refine.MapIndex(points), refine.MapIndexReference(points)
    assert len(new) == len(ref)
    assert sorted(map(tuple, new.points)) == sorted(map(tuple, ref.points))
    return new, ref


def assert_same_queries(new, ref, queries, bound):
    d_new, i_new = new.query(queries, bound)
    d_ref, i_ref = ref.query(queries, bound)
    hit = np.isfinite(d_ref)
    assert np.array_equal(np.isfinite(d_new), hit)
    assert np.array_equal(d_new, d_ref)
    assert np.array_equal(i_new[~hit], i_ref[~hit])           # len(index) for a miss
    assert np.array_equal(new.points[i_new[hit]], ref.points[i_ref[hit]])
    return int(hit.sum())


@pytest.mark.parametrize('points', list(random_clouds()), ids=lambda p: f'{len(p)} points')
def test_map_index_keeps_kiss_icps_points_and_finds_scipys_nearest(points):
    new, ref = assert_same_index(points)
    rng = np.random.default_rng(len(points))
    lo, hi = points.min(axis=0) - 1.0, points.max(axis=0) + 1.0
    queries = np.concatenate((rng.uniform(lo, hi, (2000, 2)), points[:200] + 0.01,
                              [[1e6, 1e6], [-1e6, 0.0]]))
    for bound in (0.05, 0.3, 1.0):
        assert_same_queries(new, ref, queries, bound)


def test_map_index_on_a_real_local_map(csail):
    local_map, scans = csail
    assert len(local_map) > 5000
    new, ref = assert_same_index(local_map)
    from aslam_common import se2
    hits = 0
    for ranges, angles, pose in scans[::10]:
        ok = np.isfinite(ranges) & (ranges < 40.0)
        body = np.column_stack((ranges[ok] * np.cos(angles[ok]), ranges[ok] * np.sin(angles[ok])))
        hits += assert_same_queries(new, ref, se2.transform_points(pose, body), 0.3)
    assert hits > 1000                 # most scan points find a map point


def test_point_to_line_same_with_either_index(csail):
    local_map, scans = csail
    new, ref = refine.MapIndex(local_map), refine.MapIndexReference(local_map)
    rng = np.random.default_rng(3)
    moved = 0
    for ranges, angles, pose in scans[-40:]:
        ok = np.isfinite(ranges) & (ranges < 40.0)
        body = np.column_stack((ranges[ok] * np.cos(angles[ok]), ranges[ok] * np.sin(angles[ok])))
        idx, normals = scan_normals(body)
        start = tuple(np.asarray(pose) + rng.normal(0.0, (0.05, 0.05, 0.01)))
        a = refine.point_to_line(new, body[idx], normals, start)
        b = refine.point_to_line(ref, body[idx], normals, start)
        assert a.pose == b.pose and a.iterations == b.iterations
        assert a.inlier_fraction == b.inlier_fraction
        assert np.array_equal(a.information, b.information)
        moved += np.hypot(a.pose[0] - start[0], a.pose[1] - start[1]) > 0.01
    assert moved > 10                  # the refinement did something on these scans


def test_empty_map_index_misses_everything():
    index = refine.MapIndex(np.zeros((0, 2)))
    d, _ = index.query(np.zeros((3, 2)), 0.3)
    assert len(index) == 0 and np.isinf(d).all()
    assert refine.point_to_line(index, np.zeros((20, 2)), np.zeros((20, 2)),
                                (1.0, 2.0, 0.5)).pose == (1.0, 2.0, 0.5)


def reference_fine(points, resolution=0.05, sigma=0.08, margin=2.0):
    """Return the fine field LikelihoodField built before its kernel: the numpy dilation."""
    lo = points.min(axis=0) - margin
    shape = np.ceil((points.max(axis=0) + margin - lo) / resolution).astype(int) + 1
    hits = np.zeros((shape[1], shape[0]), np.float32)
    ij = ((points - lo) / resolution).astype(int)
    hits[ij[:, 1], ij[:, 0]] = 1.0
    box = ((int(ij[:, 1].min()), int(ij[:, 1].max()) + 1),
           (int(ij[:, 0].min()), int(ij[:, 0].max()) + 1))
    return correlative.gaussian_dilation(hits, sigma / resolution, support=box, binary=True)


def field_clouds():
    rng = np.random.default_rng(11)
    yield np.array([[0.0, 0.0]])
    yield np.array([[0.0, 0.0], [0.01, 0.0], [0.3, 0.2]])
    for n in (10, 400, 5000):
        yield rng.uniform(-4.0, 6.0, (n, 2))
    t = np.linspace(0.0, 1.0, 3000)[:, None]
    yield np.concatenate((t * (8.0, 0.0), t * (0.0, 5.0), t * (8.0, 5.0)))     # walls


@pytest.mark.parametrize('points', list(field_clouds()), ids=lambda p: f'{len(p)} points')
@pytest.mark.parametrize('margin, sigma', [(2.0, 0.08), (0.0, 0.06), (0.1, 0.2)])
def test_likelihood_field_kernels_equal_the_numpy_passes(points, margin, sigma):
    field = correlative.LikelihoodField(points, 0.05, sigma, margin_m=margin)
    assert np.array_equal(field.fine, reference_fine(points, 0.05, sigma, margin))
    assert np.array_equal(field.coarse, field.coarse_reference())
    rng = np.random.default_rng(len(points))
    field.set_unknown(rng.random(field.fine.shape) < 0.3, 0.25)    # the other coarse path
    assert np.array_equal(field.coarse, field.coarse_reference())


def test_likelihood_field_kernels_on_real_local_maps(csail):
    local_map, scans = csail
    for _, _, pose in scans[::30]:
        (x0, y0), (x1, y1) = box = ((pose[0] - 12.3, pose[1] - 12.3),
                                    (pose[0] + 12.3, pose[1] + 12.3))   # as the coarse search
        field = correlative.LikelihoodField(local_map, 0.05, 0.08, margin_m=1.8, bounds=box)
        x, y = local_map[:, 0], local_map[:, 1]
        inside = local_map[(x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)]
        assert field.fine.size > 100000 and field.fine.max() == 1.0
        assert np.array_equal(field.fine, reference_fine(inside, 0.05, 0.08, 1.8))
        assert np.array_equal(field.coarse, field.coarse_reference())


@pytest.mark.parametrize('seed', range(6))
@pytest.mark.parametrize('h, w', [(1, 1), (3, 40), (40, 3), (61, 75)])
def test_sparse_hit_field_kernel_equals_the_row_passes(seed, h, w):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 3 * h * w // 2 + 2))            # sparse to dense, duplicates
    iy, ix = rng.integers(0, h, n), rng.integers(0, w, n)
    iy[0], ix[-1] = h - 1, 0                                 # hits on the borders too
    for sigma in (0.6, 1.6, 2.5):
        reach = int(np.ceil(3.0 * sigma))
        weights = correlative._weights(sigma, reach)
        rows, sparse = np.zeros((h, w), np.float32), np.zeros((h, w), np.float32)
        correlative._hit_field_kernel(iy, ix, h, w, weights, np.zeros(h * w, np.float32), rows)
        seen = np.zeros(h * w, np.bool_)
        correlative._hit_field_scatter(iy, ix, h, w, weights, seen, sparse)
        assert np.array_equal(sparse, rows) and rows.max() == 1.0     # bit for bit
        assert not seen.any()                                         # left zeroed
        hits = np.zeros((h, w), np.float32)
        hits[iy, ix] = 1.0
        assert np.array_equal(sparse, correlative.gaussian_dilation(hits, sigma, binary=True))


def test_hit_field_leaves_its_work_array_zeroed():
    rng = np.random.default_rng(5)
    for _ in range(3):
        correlative.LikelihoodField(rng.uniform(0.0, 5.0, (300, 2)))
        first, seen = correlative._scratch(1)
        assert not first.any() and not seen.any()


@pytest.mark.parametrize('n', [1, 7, 8, 9, 120, 128, 129, 300, 1000, 4097])
def test_gather_means_sum_as_numpy_does(n):
    rng = np.random.default_rng(n)
    flat = (rng.random(5000) ** 3).astype(np.float32)      # many magnitudes: order matters
    base = rng.integers(-50, 5050, (6, n))                 # some cells clipped at both ends
    rows = rng.integers(0, 6, 400)
    offs = rng.integers(-100, 100, 400)
    got = block_search.gather_means(flat, base, rows, offs)
    want = block_search.gather_means_reference(flat, base, rows, offs)
    assert got.dtype == want.dtype == np.float32
    assert np.array_equal(got, want)


def test_pairwise_order_is_not_the_plain_order():
    # (the test above would pass with any order if float32 sums were exact)
    rng = np.random.default_rng(1)
    a = (rng.random(1000) ** 3).astype(np.float32)
    plain = np.float32(0.0)
    for v in a:
        plain += v
    assert plain != a.sum() == block_search._pairwise_sum(a, 0, len(a))


def test_matches_on_real_scans_equal_the_numpy_scores(csail, monkeypatch):
    local_map, scans = csail
    field = correlative.LikelihoodField(local_map, 0.05, 0.08, margin_m=2.5)
    rng = np.random.default_rng(2)
    cases = []
    for ranges, angles, pose in scans[::15]:
        ok = np.isfinite(ranges) & (ranges < 40.0)
        body = np.column_stack((ranges[ok] * np.cos(angles[ok]), ranges[ok] * np.sin(angles[ok])))
        guess = tuple(np.asarray(pose) + rng.normal(0.0, (0.2, 0.2, 0.05)))
        for kw in ({'max_levels': 0}, {'alternative_m': 0.4}, {'window_xy_m': 0.3}):
            cases.append((body, guess, kw))
    found = [repr(correlative.match(field, body, guess, **kw)) for body, guess, kw in cases]
    monkeypatch.setattr(correlative, 'gather_means', block_search.gather_means_reference)
    monkeypatch.setattr(block_search, 'gather_means', block_search.gather_means_reference)
    want = [repr(correlative.match(field, body, guess, **kw)) for body, guess, kw in cases]
    assert found == want
    assert len({f.split('score=')[1][:6] for f in found}) > 5      # varied, real matches


def test_fields_built_on_an_arena_equal_fresh_ones(csail):
    local_map, scans = csail
    arena = correlative.FieldArena()
    rng = np.random.default_rng(8)
    for n, (ranges, angles, pose) in enumerate(scans[::10]):
        r = 12.3 - 4.0 * (n % 3)                 # larger and smaller fields in turn
        box = ((pose[0] - r, pose[1] - r), (pose[0] + r, pose[1] + r))
        fresh = correlative.LikelihoodField(local_map, 0.05, 0.08, margin_m=1.8, bounds=box)
        reused = correlative.LikelihoodField(local_map, 0.05, 0.08, margin_m=1.8, bounds=box,
                                             arena=arena)
        assert np.array_equal(reused.fine, fresh.fine)
        assert np.array_equal(reused.coarse, fresh.coarse)
        for a, b in zip(reused.padded(0, 2)[1], fresh.padded(0, 2)[1]):
            assert np.array_equal(a, b)
        ok = np.isfinite(ranges) & (ranges < 10.0)
        body = np.column_stack((ranges[ok] * np.cos(angles[ok]), ranges[ok] * np.sin(angles[ok])))
        guess = tuple(np.asarray(pose) + rng.normal(0.0, (0.2, 0.2, 0.05)))
        assert repr(correlative.match(reused, body, guess, 1.3, 0.7, alternative_m=0.4)) \
            == repr(correlative.match(fresh, body, guess, 1.3, 0.7, alternative_m=0.4))
    assert len(arena._buffers) == 4                # fine, coarse and two bound levels


def test_scans_alone_poses_are_the_same_without_the_arena(monkeypatch):
    from aslam_slam.core import slam as slam_module
    from aslam_slam.datasets import carmen
    from aslam_testing import SHARED
    rec = carmen.read(SHARED / 'data' / 'logs' / 'mit-csail.clf')
    scans = rec.scans[50:130]

    def poses():
        slam = Slam(SlamConfig(use_odometry=False))
        return [slam.process_scan(s.stamp_s, s.ranges_m, s.angles_rad, rec.laser_mount).pose
                for s in scans]
    with_arena = poses()
    monkeypatch.setattr(slam_module, 'FieldArena', lambda: None)
    assert poses() == with_arena
