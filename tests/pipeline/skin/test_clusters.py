from __future__ import annotations

import numpy as np

from pipeline.skin.clusters import euclidean_clusters


def _blob(centre: tuple[float, float, float], n: int, spread: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (np.asarray(centre) + rng.uniform(-spread, spread, (n, 3))).astype(np.float32)


def test_separate_blobs_become_separate_clusters_largest_first() -> None:
    pts = np.concatenate([_blob((0, 0, 1), 200, 0.03, 0), _blob((0.3, 0, 1), 400, 0.03, 1)])
    cl = euclidean_clusters(pts, 0.01, 0.03, 10, 10_000)
    assert cl.count == 2
    assert cl.sizes.tolist() == [400, 200]
    assert (cl.labels[:200] == 1).all() and (cl.labels[200:] == 0).all()


def test_tolerance_decides_whether_blobs_join() -> None:
    pts = np.concatenate([_blob((0, 0, 1), 300, 0.02, 0), _blob((0.07, 0, 1), 300, 0.02, 1)])  # 3 cm gap
    assert euclidean_clusters(pts, 0.01, 0.02, 10, 10_000).count == 2
    assert euclidean_clusters(pts, 0.01, 0.06, 10, 10_000).count == 1


def test_size_limits_drop_noise_and_giants() -> None:
    pts = np.concatenate([_blob((0, 0, 1), 500, 0.03, 0), _blob((1, 0, 1), 5, 0.001, 1),
                          _blob((2, 0, 1), 3000, 0.05, 2)])
    cl = euclidean_clusters(pts, 0.01, 0.03, 20, 1000)
    assert cl.count == 1 and cl.sizes.tolist() == [500]
    assert (cl.labels[500:] == -1).all()


def test_empty_cloud() -> None:
    cl = euclidean_clusters(np.zeros((0, 3), np.float32), 0.01, 0.03, 1, 10)
    assert cl.count == 0 and cl.labels.shape == (0,)


def _patch(z: float, cols: int, rows: int, f_px: float = 525.0, stride: int = 2) -> np.ndarray:
    """A fronto-parallel patch of skin sampled as the depth band samples it: every ``stride`` pixels."""
    step = z * stride / f_px
    u, v = np.meshgrid(np.arange(cols) * step, np.arange(rows) * step)
    return np.stack([u.ravel(), v.ravel(), np.full(u.size, z)], axis=1).astype(np.float32)


def test_a_far_cluster_is_kept_for_its_surface_not_its_count() -> None:
    # 20 samples: fewer than min_points (30). 2.5 m away they cover as much surface as 55 samples at
    # 1.5 m, so they are a cluster; 1 m away, as much as 9: noise, as with the count alone.
    far, near = _patch(2.5, 5, 4), _patch(1.0, 5, 4)
    assert euclidean_clusters(far, 0.015, 0.03, 30, 10_000, min_points_depth_m=1.5).count == 1
    assert euclidean_clusters(far, 0.015, 0.03, 30, 10_000).count == 0  # the count alone
    assert euclidean_clusters(near, 0.015, 0.03, 30, 10_000, min_points_depth_m=1.5).count == 0
    # Nearer than that depth the count alone decides: 30 samples at 1 m are kept either way.
    assert euclidean_clusters(_patch(1.0, 6, 5), 0.015, 0.03, 30, 10_000, min_points_depth_m=1.5).count == 1
    # 11 samples 2.5 m away cover as much as 31 at 1.5 m; 10 as much as 28: the limit is the surface.
    assert euclidean_clusters(_patch(2.5, 11, 1), 0.015, 0.03, 30, 10_000, min_points_depth_m=1.5).count == 1
    assert euclidean_clusters(_patch(2.5, 10, 1), 0.015, 0.03, 30, 10_000, min_points_depth_m=1.5).count == 0
