"""k-means++ clustering of candidate cells (scikit-learn), as in the paper (K = 7).

k-means on a few thousand 2-D points is ~2 ms on one thread; scikit-learn's OpenMP threads
make it 50-100x slower on a small shared machine (spinning workers), so it runs on one thread.
"""

import warnings

import numpy as np
from sklearn.cluster import KMeans
from sklearn.exceptions import ConvergenceWarning
from threadpoolctl import ThreadpoolController

_threads = None


def _one_thread():
    global _threads
    if _threads is None:
        _threads = ThreadpoolController()
    return _threads.limit(limits=1, user_api='openmp')


def cluster_candidates(xy, k=7, seed=0):
    """Return (labels (N,), centres (K', 2)) of k-means++ on candidate positions xy (N, 2) [m].

    Fewer candidates than k: K' = N (each candidate its own cluster). Seeded: same input, same
    clusters.
    """
    xy = np.asarray(xy, float).reshape(-1, 2)
    n = len(xy)
    if n == 0:
        return np.zeros(0, np.int64), np.zeros((0, 2))
    k = min(int(k), n)
    if k == n:
        return np.arange(n), xy.copy()
    with warnings.catch_warnings(), _one_thread():
        warnings.simplefilter('ignore', ConvergenceWarning)
        model = KMeans(n_clusters=k, init='k-means++', n_init=1, random_state=seed).fit(xy)
    return model.labels_.astype(np.int64), model.cluster_centers_
