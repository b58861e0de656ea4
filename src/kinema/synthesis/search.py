"""Exact nearest-neighbour search over feature rows: a KD-tree (scipy's cKDTree), and brute force to check it.

The tree answers exactly (``eps=0``): the nearest valid row in Euclidean distance, as the brute
force does; where two rows are exactly as near, either may come back (the tree decides, the same
way every time). Both can leave out a span of rows (``exclude``): motion matching's search never
returns the frames around the one playing (:class:`.controller.Settings`' ``ignore_surrounding``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

LEAF_SIZE = 16


class FeatureIndex:
    """The rows ``rows`` of ``features (N, D)`` in a KD-tree; answers give rows of ``features``."""

    def __init__(self, features: np.ndarray, rows: np.ndarray) -> None:
        self.rows = np.asarray(rows, dtype=np.int64)
        self.features = np.asarray(features, dtype=np.float64)
        self.tree = cKDTree(self.features[self.rows], leafsize=LEAF_SIZE, balanced_tree=True, compact_nodes=True)

    def nearest(self, query: np.ndarray, exclude: tuple[int, int] | None = None) -> tuple[int, float]:
        """The nearest row to one query ``(D,)`` and its distance; with ``exclude = (a, b)``, the nearest
        outside rows ``a`` to ``b - 1`` (``(-1, inf)`` when every row is inside).

        The tree's first answer is usually outside; when it is not, the ``b - a + 1`` nearest hold
        one that is, since at most ``b - a`` of them lie inside.
        """
        q = np.asarray(query, dtype=np.float64)
        distance, k = self.tree.query(q, k=1)
        row = int(self.rows[k])
        if exclude is None or not exclude[0] <= row < exclude[1]:
            return row, float(distance)
        a, b = exclude
        many = min(b - a + 1, len(self.rows))
        distances, ks = self.tree.query(q, k=many)
        found = self.rows[np.atleast_1d(ks)]
        outside = np.flatnonzero((found < a) | (found >= b))
        if not len(outside):
            return -1, float("inf")
        first = int(outside[0])
        return int(found[first]), float(np.atleast_1d(distances)[first])

    def nearest_many(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The nearest rows ``(Q,)`` to queries ``(Q, D)`` and their distances ``(Q,)``."""
        distance, k = self.tree.query(np.asarray(queries, dtype=np.float64), k=1)
        return self.rows[k], distance


def brute_force(
    features: np.ndarray,
    rows: np.ndarray,
    queries: np.ndarray,
    block: int = 512,
    exclude: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The nearest of ``rows`` to each query ``(Q, D)`` from every distance (the first of equals).

    Squared distances come from ``|q|^2 - 2 q.c + |c|^2`` (one matrix product per block of
    queries); the distance returned is recomputed exactly for the row chosen. ``exclude (Q, 2)``
    leaves out rows ``a`` to ``b - 1`` for each query (row -1 and distance inf where none is left).
    """
    rows = np.asarray(rows, dtype=np.int64)
    cand = np.asarray(features, dtype=np.float64)[rows]
    queries = np.atleast_2d(np.asarray(queries, dtype=np.float64))
    norms = np.einsum("nd,nd->n", cand, cand)
    best = np.empty(len(queries), dtype=np.int64)
    none = np.zeros(len(queries), dtype=bool)
    for a in range(0, len(queries), block):  # blocks of queries keep the distance table small
        q = queries[a : a + block]
        d2 = norms[None] - 2.0 * q @ cand.T + np.einsum("qd,qd->q", q, q)[:, None]
        if exclude is not None:
            lo, hi = np.asarray(exclude[a : a + block]).T
            d2[(rows[None] >= lo[:, None]) & (rows[None] < hi[:, None])] = np.inf
        best[a : a + block] = d2.argmin(axis=1)
        none[a : a + block] = np.isinf(d2.min(axis=1))
    dist = np.sqrt(((queries - cand[best]) ** 2).sum(axis=1))
    return np.where(none, -1, rows[best]), np.where(none, np.inf, dist)
