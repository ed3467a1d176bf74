"""Depth segmentation: the first and cheapest cut, so colour work only sees the depth band."""

from __future__ import annotations

import numpy as np


def depth_candidates(
    depth_mm: np.ndarray, near_m: float, far_m: float, stride: int = 1,
    roi: tuple[int, int, int, int] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixels (sampled every ``stride``) whose depth reading lies in [near_m, far_m].

    ``roi`` (u0, v0, u1, v1, end-exclusive) restricts the search to a rectangle. Returns
    (u, v, z_m): column and row in the full image, depth in metres. A zero reading (no depth) is
    never a candidate, whatever the range. The sampling grid is the same with or without ``roi``.
    """
    if depth_mm.ndim != 2:
        raise ValueError(f"depth must be (H,W), got shape {depth_mm.shape}")
    u_off = v_off = 0
    if roi is not None:
        u0, v0, u1, v1 = roi
        # Start on the full frame's sampling grid, so a region samples the same pixels.
        u_off, v_off = -(-u0 // stride) * stride, -(-v0 // stride) * stride
        depth_mm = depth_mm[v_off:v1, u_off:u1]
    sub = depth_mm[::stride, ::stride] if stride > 1 else depth_mm
    lo = max(int(np.ceil(near_m * 1000.0)), 1)
    hi = int(np.floor(far_m * 1000.0))
    mask = (sub >= lo) & (sub <= hi)
    # Flat indices, then rows and columns: the same row-major order as np.nonzero, at less cost.
    flat = np.flatnonzero(mask)
    iy, ix = np.divmod(flat, sub.shape[1])
    z_m = np.take(sub.ravel(), flat).astype(np.float32)  # a view when contiguous, else one copy
    z_m *= np.float32(0.001)
    if stride > 1:
        iy *= stride
        ix *= stride
    if u_off or v_off:
        ix += u_off
        iy += v_off
    return ix, iy, z_m


def back_project(u: np.ndarray, v: np.ndarray, z_m: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pixels with depth to 3D points (M,3) float32 in the camera optical frame."""
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    x = (u.astype(np.float32) - np.float32(cx)) * z_m / np.float32(fx)
    y = (v.astype(np.float32) - np.float32(cy)) * z_m / np.float32(fy)
    return np.stack([x, y, z_m], axis=1)


def pixels_at(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``image[v, u]`` for an (H, W, C) image: a take on its flat view, several times cheaper than
    fancy indexing on two axes for the tens of thousands of depth-band pixels of a frame."""
    if not image.flags.c_contiguous:
        return image[v, u]
    flat = image.reshape(-1, image.shape[2]) if image.ndim == 3 else image.reshape(-1)
    return np.take(flat, v * image.shape[1] + u, axis=0)
