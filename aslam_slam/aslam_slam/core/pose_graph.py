"""SE(2) pose graph: nodes are keyframe poses, edges relative-pose measurements.

Optimised by Gauss–Newton on the sparse normal equations (Grisetti et al., "A tutorial on
graph-based SLAM", 2010), with the first node fixed. Robust kernels converge badly when a
true loop closes a large drift (its first error is huge), so wrong closures are handled
after the fact instead: ``prune_loops`` drops loop edges that stay inconsistent with the
rest of the graph after optimisation (χ² above a gate), and the graph is re-optimised.
"""

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix, csc_matrix
from scipy.sparse.linalg import splu, spsolve

from aslam_common import se2


@dataclass
class Edge:
    """A relative measurement z = pose_i⁻¹ ⊕ pose_j with its 3 × 3 information."""

    i: int
    j: int
    z: tuple
    information: np.ndarray
    loop: bool = False
    robust: bool = False    # may be an outlier: down-weighted by the DCS kernel if enabled


def matmul3(x, y):
    """Return the (E, 3, 3) products x[e] @ y[e], summed in j order as einsum does.

    np.einsum('eij,ejk->eik') gives the same floats (the step, and so every pose, is
    unchanged to the bit) at 2–5× the cost on these small stacks: here each of the 9
    entries is one pass over contiguous (E,) rows.
    """
    n = len(x)
    xr = np.ascontiguousarray(x.reshape(n, 9).T)            # (9, E): row 3i + j = x[:, i, j]
    yr = np.ascontiguousarray(y.reshape(n, 9).T)
    out = np.empty((9, n))
    for i in range(3):
        for k in range(3):
            out[3 * i + k] = xr[3 * i] * yr[k] + xr[3 * i + 1] * yr[3 + k] \
                + xr[3 * i + 2] * yr[6 + k]
    # C order, as einsum's: the g einsum sums a strided view in another order (not to the bit)
    return np.ascontiguousarray(out.T).reshape(n, 3, 3)


def _block_pattern(ei, ej, fixed):
    """Return (rows, cols, g_i at, g_j at): where each 3 × 3 block of H and g goes.

    The blocks come in the order h_ii, h_ij, h_ijᵀ, h_jj, then the fixed node's diagonal.
    """
    r3 = np.arange(3)
    rows, cols = [], []
    for bi, bj in ((ei, ei), (ei, ej), (ej, ei), (ej, ej)):
        rows.append((3 * bi[:, None, None] + r3[None, :, None]).repeat(3, 2).ravel())
        cols.append((3 * bj[:, None, None] + r3[None, None, :]).repeat(3, 1).ravel())
    rows.append(3 * fixed + r3)
    cols.append(3 * fixed + r3)
    return (np.concatenate(rows), np.concatenate(cols), (3 * ei[:, None] + r3).ravel(),
            (3 * ej[:, None] + r3).ravel())


class NormalPattern:
    """The CSC matrix coo_matrix((vals, (rows, cols))).tocsc() gives, built straight from vals.

    scipy sorts each column's entries (the same permutation whatever the values: its sort
    compares indices only) and sums duplicates left to right; that order is found once,
    with entry numbers as values, and replayed on every iteration's values: the same
    floats, without the conversion and sort.
    """

    def __init__(self, rows, cols, size):
        rows, cols = np.asarray(rows), np.asarray(cols)
        self.size = size
        index = np.int32 if max(len(rows), size) < 2 ** 31 - 1 else np.int64
        by_col = np.argsort(cols, kind='stable')            # coo_tocsr: appearance order
        indptr = np.zeros(size + 1, dtype=index)
        np.cumsum(np.bincount(cols, minlength=size), out=indptr[1:])
        m = csc_matrix((by_col.astype(float), rows[by_col].astype(index), indptr),
                       shape=(size, size))
        m.sort_indices()                                     # scipy's own sort
        entry = m.data.astype(np.int64)
        idx = m.indices
        col = np.repeat(np.arange(size), np.diff(m.indptr))
        first = np.ones(len(idx), bool)
        first[1:] = (idx[1:] != idx[:-1]) | (col[1:] != col[:-1])
        group = np.cumsum(first) - 1                         # output slot of each entry
        starts = np.flatnonzero(first)
        self.indices = idx[first].astype(index)
        self.indptr = np.zeros(size + 1, dtype=index)
        np.cumsum(np.bincount(col[first], minlength=size), out=self.indptr[1:])
        self.first = entry[starts]
        rank = np.arange(len(idx)) - starts[group]           # place in its slot's sum
        by_rank = np.argsort(rank, kind='stable')
        ends = np.cumsum(np.bincount(rank)) if len(rank) else np.zeros(1, np.int64)
        self.rest = []                                       # (slots, entries) per rank
        for a, b in zip(ends[:-1], ends[1:]):
            sel = by_rank[a:b]
            self.rest.append((group[sel], entry[sel]))

    def matrix(self, vals):
        """Return the CSC matrix of these entry values (duplicates summed in scipy's order)."""
        data = vals[self.first]
        for slots, entries in self.rest:
            data[slots] += vals[entries]
        h = csc_matrix((data, self.indices, self.indptr), shape=(self.size, self.size))
        h.has_canonical_format = True
        return h


class PoseGraph:
    """Keyframe poses (x, y, yaw) and the edges between them."""

    def __init__(self, robust_scale=0.0, dcs_phi=0.0):
        self._poses = np.zeros((0, 3))
        self.edges = []
        self.robust_scale = robust_scale    # > 0: Cauchy weight on loop edges (χ units)
        self.dcs_phi = dcs_phi              # > 0: dynamic covariance scaling on robust edges
        self._arrays = None                 # edge arrays, rebuilt when the edges change
        self._arrays_key = None
        self._normal = None                 # (edge arrays, n, fixed, symmetric, patterns)

    def __len__(self):
        return len(self._poses)

    @property
    def poses(self):
        return self._poses

    def add_node(self, pose):
        """Append a node; return its index."""
        self._poses = np.vstack((self._poses, np.asarray(pose, dtype=float).reshape(1, 3)))
        return len(self._poses) - 1

    def set_pose(self, i, pose):
        self._poses[i] = pose

    def add_edge(self, i, j, z, information, loop=False, robust=False):
        self.edges.append(Edge(int(i), int(j), tuple(z), np.asarray(information, float), loop,
                               robust))

    @property
    def loop_count(self):
        return sum(1 for e in self.edges if e.loop)

    def _edge_arrays(self):
        """Return the edges as arrays (i, j, z, information, loop, robust), kept up to date.

        Edges are mostly appended (a keyframe, a closure): then only the new ones are
        converted; any other change (an edge removed) rebuilds them all.
        """
        key = (len(self.edges), id(self.edges[-1]) if self.edges else None,
               id(self.edges[0]) if self.edges else None)
        if self._arrays_key == key:
            return self._arrays
        old = self._arrays_key
        start = 0
        if old is not None and 0 < old[0] <= len(self.edges) and old[2] == key[2] \
                and id(self.edges[old[0] - 1]) == old[1]:
            start = old[0]                   # the first old[0] edges are the ones converted
        new = self.edges[start:]
        parts = (np.array([e.i for e in new], dtype=int).reshape(-1),
                 np.array([e.j for e in new], dtype=int).reshape(-1),
                 np.array([e.z for e in new], dtype=float).reshape(-1, 3),
                 np.array([e.information for e in new], dtype=float).reshape(-1, 3, 3),
                 np.array([e.loop for e in new], dtype=bool).reshape(-1),
                 np.array([e.robust for e in new], dtype=bool).reshape(-1))
        if start:
            parts = tuple(np.concatenate((a, b)) for a, b in zip(self._arrays, parts))
        self._arrays, self._arrays_key = parts, key
        return self._arrays

    def _linearise(self, poses):
        """Return errors (E, 3), Jacobians A, B (E, 3, 3), information (E, 3, 3), loop mask."""
        ei, ej, z, omega, loop, _ = self._edge_arrays()
        xi, xj = poses[ei], poses[ej]
        ci, si = np.cos(xi[:, 2]), np.sin(xi[:, 2])
        cz, sz = np.cos(z[:, 2]), np.sin(z[:, 2])
        dx, dy = xj[:, 0] - xi[:, 0], xj[:, 1] - xi[:, 1]
        # Position of j in i's frame, then compared with z in z's frame.
        lx, ly = ci * dx + si * dy, -si * dx + ci * dy
        ex = cz * (lx - z[:, 0]) + sz * (ly - z[:, 1])
        ey = -sz * (lx - z[:, 0]) + cz * (ly - z[:, 1])
        eth = se2.wrap_angle(xj[:, 2] - xi[:, 2] - z[:, 2])
        err = np.column_stack((ex, ey, eth))
        # R_zᵀ R_iᵀ and R_zᵀ dR_iᵀ/dθ (t_j − t_i).
        c, s = cz * ci - sz * si, cz * si + sz * ci                # cos/sin(θ_i + θ_z)
        rt = np.zeros((len(ei), 2, 2))
        rt[:, 0, 0], rt[:, 0, 1], rt[:, 1, 0], rt[:, 1, 1] = c, s, -s, c
        dlx, dly = -si * dx + ci * dy, -ci * dx - si * dy           # dR_iᵀ/dθ (t_j − t_i)
        a = np.zeros((len(ei), 3, 3))
        b = np.zeros((len(ei), 3, 3))
        a[:, :2, :2] = -rt
        a[:, 0, 2] = cz * dlx + sz * dly
        a[:, 1, 2] = -sz * dlx + cz * dly
        a[:, 2, 2] = -1.0
        b[:, :2, :2] = rt
        b[:, 2, 2] = 1.0
        return ei, ej, err, a, b, omega, loop

    def chi2(self, poses=None):
        """Return the total weighted squared error of all edges."""
        if not self.edges:
            return 0.0
        _, _, err, _, _, omega, _ = self._linearise(self._poses if poses is None else poses)
        return float(np.einsum('ei,eij,ej->', err, omega, err))

    def optimize(self, iterations=10, tolerance=1e-4, fixed=0, symmetric=False):
        """Run Gauss–Newton in place; return the number of iterations done.

        symmetric: factorise the (symmetric positive definite) normal equations with a
        minimum-degree ordering of HᵀH and no pivoting, ~25 % faster than the general LU
        (the same step up to rounding; the online front end keeps the LU it was tuned with).
        H is then assembled from a pattern kept while the edges stay (NormalPattern: the
        same matrix, without a conversion per iteration). (Factorising H pre-permuted by the
        ordering, which skips it, is ~40 % faster but rounds differently: on Intel scans
        alone at coarse_ambiguity_gap 0.045 the pass's undamped last stages grew that into
        5.6 mm and a 0.3 mm worse ATE.)
        """
        n = len(self._poses)
        if n < 2 or not self.edges:
            return 0
        poses = self._poses.copy()
        done = 0
        pattern = None
        for it in range(1, iterations + 1):
            done = it
            ei, ej, err, a, b, omega, loop = self._linearise(poses)
            chi = np.sqrt(np.maximum(np.einsum('ei,eij,ej->e', err, omega, err), 0.0))
            weight = np.ones(len(err))
            c = self.robust_scale
            if c > 0.0:
                weight[loop] = 1.0 / (1.0 + (chi[loop] / c) ** 2)   # Cauchy
            if self.dcs_phi > 0.0:
                # Agarwal et al. 2013: scale s = min(1, 2Φ / (Φ + χ²)), information × s².
                robust = self._edge_arrays()[5]
                s = np.minimum(1.0, 2.0 * self.dcs_phi / (self.dcs_phi + chi[robust] ** 2))
                weight[robust] *= s * s
            w_omega = omega * weight[:, None, None]
            at_o = matmul3(a.transpose(0, 2, 1), w_omega)
            bt_o = matmul3(b.transpose(0, 2, 1), w_omega)
            h_ii = matmul3(at_o, a)
            h_ij = matmul3(at_o, b)
            h_jj = matmul3(bt_o, b)
            g_i = np.einsum('eij,ej->ei', at_o, err)
            g_j = np.einsum('eij,ej->ei', bt_o, err)
            if pattern is None:         # the edges stay: so do the blocks' rows and columns
                pattern = self._normal_pattern(ei, ej, n, fixed, symmetric)
            gi_at, gj_at, normal = pattern
            vals = np.concatenate((h_ii.ravel(), h_ij.ravel(), h_ij.transpose(0, 2, 1).ravel(),
                                   h_jj.ravel(), np.full(3, 1e9)))
            g = np.zeros(3 * n)
            np.add.at(g, gi_at, g_i.ravel())
            np.add.at(g, gj_at, g_j.ravel())
            # (the 1e9 diagonal fixes one node by a stiff prior: the pattern stays the same)
            if symmetric:
                step = splu(normal.matrix(vals), permc_spec='MMD_AT_PLUS_A',
                            diag_pivot_thresh=0.0, options={'SymmetricMode': True}).solve(-g)
            else:
                h = coo_matrix((vals, normal), shape=(3 * n, 3 * n)).tocsc()
                step = spsolve(h, -g)
            if not np.all(np.isfinite(step)):
                break
            poses += step.reshape(n, 3)
            poses[:, 2] = se2.wrap_angle(poses[:, 2])
            if np.abs(step).max() < tolerance:
                break
        self._poses = poses
        return done

    def _normal_pattern(self, ei, ej, n, fixed, symmetric):
        """Return (g_i at, g_j at, NormalPattern or COO (rows, cols)) for the current edges.

        Kept while the edges, node count and fixed node stay (the global pass optimises one
        graph at seven kernel widths, ~20 iterations each).
        """
        arrays = self._edge_arrays()
        kept = self._normal
        if kept is not None and kept[0] is arrays and kept[1:4] == (n, fixed, symmetric):
            return kept[4]
        rows, cols, gi_at, gj_at = _block_pattern(ei, ej, fixed)
        # (a pattern costs two or three conversions to build: the online front end's
        # optimisations, two iterations each, convert as before)
        normal = NormalPattern(rows, cols, 3 * n) if symmetric else (rows, cols)
        pattern = (gi_at, gj_at, normal)
        self._normal = (arrays, n, fixed, symmetric, pattern)
        return pattern

    def edge_chi2(self):
        """Return the χ² of every edge at the current poses."""
        if not self.edges:
            return np.zeros(0)
        _, _, err, _, _, omega, _ = self._linearise(self._poses)
        return np.einsum('ei,eij,ej->e', err, omega, err)

    def prune_loops(self, max_chi2, iterations=10):
        """Drop the worst loop edge while any exceeds max_chi2, re-optimising each time.

        Returns the list of removed edges.
        """
        removed = []
        while True:
            chi2 = self.edge_chi2()
            loops = [k for k, e in enumerate(self.edges) if e.loop]
            if not loops:
                return removed
            worst = max(loops, key=lambda k: chi2[k])
            if chi2[worst] <= max_chi2:
                return removed
            removed.append(self.edges.pop(worst))
            self._arrays_key = None
            self.optimize(iterations)
