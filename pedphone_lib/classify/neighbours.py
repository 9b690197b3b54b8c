"""K-nearest pose neighbours over the train split (section IV-D), on a k-d tree.

The tree indexes the 23-d pose features of the train pedestrians under the Euclidean
metric; a query returns, for every query pedestrian, the row indices (into the indexed
set) of its ``K`` closest train pedestrians, nearest first.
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

    def __init__(self, leaf_size: int = 30):
        self.leaf_size = int(leaf_size)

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
        dist, idx = self.tree_.query(Q, k=K, return_distance=True, sort_results=True)
        return dist, idx.astype(np.int64)
