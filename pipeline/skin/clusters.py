"""Euclidean clustering of skin points (PCL's EuclideanClusterExtraction, vectorised).

Points are first merged into voxels (``voxel_m``), so the kd-tree holds a few hundred voxel
centroids instead of thousands of points; two voxels are connected when their centroids are
within ``tolerance_m``, and clusters are the connected components. Sizes count original points.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.sparse import csr_matrix
from scipy.spatial import cKDTree

KEY_BITS = 21  # per axis in ``voxel_keys``
_OFF = 1 << (KEY_BITS - 1)


@dataclass(frozen=True)
class Clusters:
    labels: np.ndarray  # (M,) cluster id per point, -1 where dropped (too small or too large)
    sizes: np.ndarray  # (C,) points in each kept cluster, ids 0..C-1
    # The voxel graph behind them, for shape analysis (geodesic distances within a cluster):
    voxel_of_point: np.ndarray | None = None  # (M,) voxel index of each point
    centroids: np.ndarray | None = None  # (V,3) voxel centroids
    voxel_points: np.ndarray | None = None  # (V,) points per voxel
    voxel_label: np.ndarray | None = None  # (V,) cluster id per voxel, -1 where dropped
    pairs: np.ndarray | None = None  # (E,2) voxel pairs within the tolerance (the graph's edges)

    @property
    def count(self) -> int:
        return int(self.sizes.size)

    @cached_property
    def graph(self) -> csr_matrix:
        """The kept clusters' voxel graph, both directions at once (for ``dijkstra(directed=True)``),
        weighted by the centroids' distances: built once per frame for every cluster's geodesic
        searches (a graph per cluster cost more than the searches on a skin-coloured shirt)."""
        assert self.voxel_label is not None and self.pairs is not None and self.centroids is not None
        n = self.voxel_label.shape[0]
        e = self.pairs
        e = e[self.voxel_label[e[:, 0]] >= 0] if e.size else e.reshape(0, 2)  # edges never cross clusters
        a, b = e[:, 0], e[:, 1]
        wts = np.linalg.norm(self.centroids[a] - self.centroids[b], axis=1) + 1e-6
        return csr_matrix((np.concatenate([wts, wts]), (np.concatenate([a, b]), np.concatenate([b, a]))),
                          shape=(n, n))


def voxel_keys(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """One int64 key per point for its voxel (21 bits per axis: +-10 km at 1 cm)."""
    k = np.floor(points / voxel_m).astype(np.int64) + _OFF
    return (k[:, 0] << (2 * KEY_BITS)) | (k[:, 1] << KEY_BITS) | k[:, 2]


def components(n: int, pairs: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected components of an undirected graph on nodes 0..n-1 given as (E,2) edges: the
    same labels as scipy's ``connected_components`` (numbered in order of each component's lowest
    node), by hooking roots to the lower root and pointer jumping. For the few hundred voxels of
    a frame this is a few vectorised passes, where scipy's sparse-matrix set-up alone costs more."""
    parent = np.arange(n)
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        while True:
            ri, rj = parent[i], parent[j]
            differ = ri != rj
            if not differ.any():
                break
            # Hook every root to the lowest root it is joined to (pointers only ever go down, so no
            # cycles), then jump pointers until every node points at its root.
            np.minimum.at(parent, np.maximum(ri[differ], rj[differ]), np.minimum(ri[differ], rj[differ]))
            while True:
                up = parent[parent]
                if np.array_equal(up, parent):
                    break
                parent = up
    # Roots point at themselves; numbered in index order (as np.unique would, without its sort).
    is_root = parent == np.arange(n)
    number = np.cumsum(is_root) - 1
    return int(is_root.sum()), number[parent]


def euclidean_clusters(points: np.ndarray, voxel_m: float, tolerance_m: float, min_points: int,
                       max_points: int, min_points_depth_m: float = 0.0) -> Clusters:
    """Cluster (M,3) points (camera frame, sampled on a pixel grid); keep clusters of
    min_points..max_points, largest first. With ``min_points_depth_m`` (> 0), ``min_points`` is also
    a surface: a cluster farther than that depth is kept when it covers as much surface as
    ``min_points`` samples there. A pixel's footprint grows with the square of its depth, so a fixed
    count asks a hand 2.5 m away for nearly three times the skin it asks at 1.5 m (a hand partly
    hidden far off was no cluster at all); each point is weighed (z / min_points_depth_m)^2, and a
    cluster whose weights add up to ``min_points`` is kept too. Nearer than that depth the count
    alone decides, as before."""
    m = points.shape[0]
    if m == 0:
        return Clusters(np.full(0, -1, dtype=np.int64), np.zeros(0, dtype=np.int64))
    _, inverse, counts = np.unique(voxel_keys(points, voxel_m), return_inverse=True, return_counts=True)
    n = counts.size
    sums = np.stack([np.bincount(inverse, weights=points[:, i], minlength=n) for i in range(3)], axis=1)
    centroids = sums / counts[:, None]
    pairs = cKDTree(centroids).query_pairs(tolerance_m, output_type="ndarray")
    ncomp, vox_label = components(n, pairs)
    point_label = vox_label[inverse]
    sizes = np.bincount(point_label, minlength=ncomp)
    big = sizes >= min_points
    if min_points_depth_m > 0.0:
        z2 = np.square(points[:, 2], dtype=np.float64)
        big |= np.bincount(point_label, weights=z2, minlength=ncomp) >= min_points * min_points_depth_m ** 2
    keep = np.flatnonzero(big & (sizes <= max_points))
    keep = keep[np.argsort(-sizes[keep], kind="stable")]
    remap = np.full(ncomp, -1, dtype=np.int64)
    remap[keep] = np.arange(keep.size)
    return Clusters(remap[point_label], sizes[keep], inverse, centroids, counts, remap[vox_label], pairs)
