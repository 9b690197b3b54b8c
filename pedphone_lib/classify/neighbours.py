"""K-nearest pose neighbours over the train split (section IV-D), on a k-d tree.

The tree indexes the 23-d pose features of the train pedestrians under the Euclidean
metric; a query returns, for every query pedestrian, the row indices (into the indexed
set) of its ``K`` closest train pedestrians, nearest first.

A handful of queries (one pedestrian per video frame) is answered by an exact scan of
the indexed rows instead: at ~1,200 rows x 23 dims the scan costs a few microseconds,
less than the per-call input checks of the tree, and returns the same neighbours.
"""
from __future__ import annotations

import warnings

import numpy as np
from sklearn.neighbors import KDTree

from .features import N_FEATURES


class PoseNeighbours:
    """A k-d tree over pose features (sklearn ``KDTree``).

    ``fit(X)`` with X (n, 23); ``query(Q, K)`` -> (distances (N, K), indices (N, K)).
    ``K`` larger than the indexed set is clamped to its size (a warning says so), so the
    neighbourhood is then the whole indexed set.
    """

    def __init__(self, leaf_size: int = 30, scan_below: int = 8):
        self.leaf_size = int(leaf_size)
        self.scan_below = int(scan_below)

    def fit(self, X) -> "PoseNeighbours":
        X = np.ascontiguousarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != N_FEATURES:
            raise ValueError(f"PoseNeighbours.fit: features must be (n, {N_FEATURES}), got {X.shape}")
        if len(X) == 0:
            raise ValueError("PoseNeighbours.fit: no train pedestrians to index")
        if not np.isfinite(X).all():
            raise ValueError(f"PoseNeighbours.fit: row {np.flatnonzero(~np.isfinite(X).all(1))[0]} "
                             "of the features is not finite")
        self.n_ = len(X)
        self.X_ = X
        self.sq_ = np.einsum("nd,nd->n", X, X)
        self.tree_ = KDTree(X, leaf_size=self.leaf_size)
        return self

    def effective_k(self, K: int) -> int:
        K = int(K)
        if K < 1:
            raise ValueError(f"K must be >= 1, got {K}")
        if K > self.n_:
            warnings.warn(f"K = {K} exceeds the {self.n_} indexed train pedestrians; "
                          f"using K = {self.n_}", stacklevel=3)
            return self.n_
        return K

    def query(self, Q, K: int) -> tuple[np.ndarray, np.ndarray]:
        """Distances and indices (N, K') of the K' = min(K, n) nearest indexed rows."""
        Q = np.ascontiguousarray(Q, dtype=np.float64)
        if Q.ndim == 1:
            Q = Q[None]
        if Q.ndim != 2 or Q.shape[1] != N_FEATURES:
            raise ValueError(f"PoseNeighbours.query: features must be (N, {N_FEATURES}), got {Q.shape}")
        if not np.isfinite(Q).all():
            raise ValueError(f"PoseNeighbours.query: row {np.flatnonzero(~np.isfinite(Q).all(1))[0]} "
                             "of the query features is not finite")
        K = self.effective_k(K)
        # (getattr/hasattr: a classifier pickled before the scan existed has only the tree)
        if len(Q) <= getattr(self, "scan_below", 0) and hasattr(self, "X_"):
            return self._scan(Q, K)
        dist, idx = self.tree_.query(Q, k=K, return_distance=True, sort_results=True)
        return dist, idx.astype(np.int64)

    def _scan(self, Q: np.ndarray, K: int) -> tuple[np.ndarray, np.ndarray]:
        """Exact K nearest rows by one distance computation per query (ties: lower row first)."""
        d2 = self.sq_[None] - 2.0 * (Q @ self.X_.T)
        dist = np.empty((len(Q), K))
        idx = np.empty((len(Q), K), np.int64)
        for q in range(len(Q)):
            part = np.argpartition(d2[q], K - 1)[:K] if K < self.n_ else np.arange(self.n_)
            # exact distances of the candidates (the expansion above loses digits near 0)
            diff = self.X_[part] - Q[q]
            dk = np.sqrt(np.einsum("kd,kd->k", diff, diff))
            order = np.lexsort((part, dk))
            dist[q], idx[q] = dk[order], part[order]
        return dist, idx
