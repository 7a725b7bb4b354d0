"""k-means++ clustering (K, fewer candidates, seeding) and the paper's weight rule."""

import numpy as np

from aslam_frontier.core.clustering import cluster_candidates
from aslam_frontier.core.weights import cluster_weights, in_aoi


def blobs(seed=0):
    rng = np.random.default_rng(seed)
    centres = np.array([[0, 0], [10, 0], [0, 10], [10, 10], [5, 5], [20, 0], [0, 20]], float)
    return np.concatenate([c + rng.normal(0, 0.3, (30, 2)) for c in centres])


def test_seven_clusters_by_default_and_seeded():
    xy = blobs()
    labels, centres = cluster_candidates(xy)
    assert len(centres) == 7 and set(labels) == set(range(7))
    again, _ = cluster_candidates(xy)
    assert np.array_equal(labels, again)
    # the seven separated blobs are recovered: every blob lies in one cluster
    assert all(len(set(labels[i * 30:(i + 1) * 30])) == 1 for i in range(7))


def test_fewer_candidates_than_k():
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 5.0]])
    labels, centres = cluster_candidates(xy, k=7)
    assert sorted(labels) == [0, 1, 2] and len(centres) == 3
    assert np.allclose(cluster_weights(xy, labels, (0.0, 3.0)),
                       1.0 / np.sqrt(np.hypot(xy[:, 0], xy[:, 1] - 3.0)))


def test_no_candidates():
    labels, centres = cluster_candidates(np.zeros((0, 2)))
    assert labels.shape == (0,) and centres.shape == (0, 2)
    assert cluster_weights(np.zeros((0, 2)), labels, (0, 0)).shape == (0,)


def test_weight_is_cluster_size_over_sqrt_distance():
    xy = np.array([[4.0, 0.0], [4.0, 1.0], [4.0, 2.0], [0.0, 9.0]])
    labels = np.array([0, 0, 0, 1])
    w = cluster_weights(xy, labels, (0.0, 0.0))
    expected = np.array([3 / np.sqrt(4.0), 3 / np.sqrt(np.hypot(4, 1)),
                         3 / np.sqrt(np.hypot(4, 2)), 1 / np.sqrt(9.0)])
    assert np.allclose(w, expected)


def test_area_of_interest_zeroes_weights_outside():
    xy = np.array([[1.0, 1.0], [3.0, 1.0], [1.0, 3.0], [2.0, 2.0]])
    aoi = (0.0, 2.0, 0.0, 2.0)  # inclusive bounds
    assert in_aoi(xy, aoi).tolist() == [True, False, False, True]
    w = cluster_weights(xy, np.zeros(4, int), (0.0, 0.0), aoi)
    assert (w[[1, 2]] == 0).all() and (w[[0, 3]] > 0).all()
    assert in_aoi(xy, None).all()
