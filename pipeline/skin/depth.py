"""Depth segmentation: the first and cheapest cut, so colour work only sees the depth band."""

from __future__ import annotations

import numpy as np

from pipeline.geometry import median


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


# A skeleton hand is hidden when the depth image shows nothing of it and something in front of it:
# around its image, within a hand's length (HIDDEN_HALF_M) at its depth, less than a fingertip's
# area (SEEN_AREA_M2, 4 cm^2) lies at its depth (within HAND_DEPTH_M), and most of that window
# (HIDDEN_FRACTION) is a surface more than HIDDEN_MARGIN_M nearer (fingers pointing at the camera
# reach about 11 cm ahead of the palm centre, so a hand's own fingers never hide it): a hand behind
# the back, behind a box. A fingertip peeking out beside the torso is a hand in sight.
HIDDEN_MARGIN_M = 0.12
HIDDEN_FRACTION = 0.5
HIDDEN_HALF_M = 0.10
HAND_DEPTH_M = 0.08
SEEN_AREA_M2 = 4e-4


PALM_HALF_M = 0.04  # ``covered_at``: a palm's half width
COVER_NEARER_M = 0.05  # ... a surface this much nearer than the point covers it


def _window(depth_mm: np.ndarray, K: np.ndarray, p_m: np.ndarray, half_m: float) -> tuple[np.ndarray, int] | None:
    """The depth window ``half_m`` either way (at the point's depth) round where ``p_m`` (in front of
    the camera) projects, clipped to the image, and its half width in pixels; None: wholly outside."""
    z = float(p_m[2])
    h, w = depth_mm.shape
    u = K[0, 0] * float(p_m[0]) / z + K[0, 2]
    v = K[1, 1] * float(p_m[1]) / z + K[1, 2]
    r = max(1, round(half_m * float(K[0, 0]) / z))
    u0, u1 = max(0, int(np.floor(u)) - r), min(w, int(np.floor(u)) + r + 1)
    v0, v1 = max(0, int(np.floor(v)) - r), min(h, int(np.floor(v)) + r + 1)
    if u0 >= u1 or v0 >= v1:
        return None
    return depth_mm[v0:v1, u0:u1], r


def covered_at(depth_mm: np.ndarray, K: np.ndarray, p_m: np.ndarray) -> bool:
    """Does a nearer surface cover the palm-sized patch where ``p_m`` (a predicted palm centre,
    camera frame) projects: most of its pixels with depth (a quarter at least) more than
    ``COVER_NEARER_M`` in front of it? Unlike ``hidden_at`` (a skeleton joint, a hand's length of
    uncertainty round it), this asks where a tracked palm is predicted to the centimetre."""
    z = float(p_m[2])
    got = _window(depth_mm, K, p_m, PALM_HALF_M) if z > 0.1 else None
    if got is None:
        return False
    win, r = got
    valid = win[win > 0]
    if valid.size < 0.25 * (2 * r + 1) ** 2:
        return False
    return bool(np.count_nonzero(valid < (z - COVER_NEARER_M) * 1000.0) >= HIDDEN_FRACTION * valid.size)


def project(K: np.ndarray, p_m: np.ndarray) -> tuple[float, float] | None:
    """Where the point ``p_m`` (camera frame) falls on the image, (u, v) in pixels; None for a point
    at or behind the camera (10 cm or nearer)."""
    z = float(p_m[2])
    if z <= 0.1:
        return None
    return (float(K[0, 0]) * float(p_m[0]) / z + float(K[0, 2]),
            float(K[1, 1]) * float(p_m[1]) / z + float(K[1, 2]))


def in_image(K: np.ndarray, shape: tuple[int, int], p_m: np.ndarray) -> bool:
    """Does the point ``p_m`` (camera frame) project inside an image of ``shape`` (rows, columns)?"""
    px = project(K, p_m)
    return px is not None and 0.0 <= px[0] < shape[1] and 0.0 <= px[1] < shape[0]


def hidden_at(depth_mm: np.ndarray, K: np.ndarray, p_m: np.ndarray) -> str | None:
    """Why the point ``p_m`` (a hand joint, camera frame) cannot be seen in this depth image, or
    None when it may be: outside the image by more than a hand's length, or hidden behind a nearer
    surface (``HIDDEN_*``; at the border, over the part of the window inside the image). No
    depth there (a hole, out of range) is no evidence either way: None."""
    z = float(p_m[2])
    if z <= 0.1:
        return "behind the camera"
    ppm = float(K[0, 0]) / z  # pixels per metre at the hand's depth
    # The window clipped to the image: a hand at the border, its centre just outside, may show there.
    got = _window(depth_mm, K, p_m, HIDDEN_HALF_M)
    if got is None:
        return "outside the image"
    win = got[0]
    valid = win[win > 0]
    if valid.size < 0.25 * win.size:
        return None
    at_hand = np.count_nonzero(np.abs(valid.astype(np.float32) - z * 1000.0) <= HAND_DEPTH_M * 1000.0)
    if at_hand >= max(1.0, SEEN_AREA_M2 * ppm * ppm):
        return None
    nearer = valid < (z - HIDDEN_MARGIN_M) * 1000.0
    if np.count_nonzero(nearer) < HIDDEN_FRACTION * valid.size:
        return None
    gap = z - float(median(valid[nearer])) / 1000.0
    return f"behind a surface {gap * 100:.0f} cm nearer"


# The sensor's depth noise, measured on the image itself against the Kinect-class model the shape
# rules use (``hypotheses.depth_sigma_m``): on a smooth surface (the room's walls and floor fill most
# of a frame) the second difference along a row, NOISE_LAG_PX apart (wider than a structured-light
# sensor's noise is correlated: noise blurred over 9 x 9 pixels, as block matching does, measures 0.91
# of itself at 8 px and 0.55 at 4; the curvature of a person or a box adds up to 17 % at 8 px on the
# suite's frames), is noise alone: for independent noise its standard deviation is
# sqrt(6) sigma. Every NOISE_ROW_STEP-th row, every other column (0.1 ms a VGA image); a step larger
# than NOISE_EDGE_SIGMAS model sigmas (and NOISE_EDGE_MM) is an edge between surfaces, not noise. A
# robust ratio: the median of |second difference| / (sqrt(6) model sigma), over the median of |N(0, 1)|.
# The Kinect-class depth noise model (standard deviation A + B (z - Z0)^2 metres, Nguyen et al. 2012)
# that the shape rules take off (``hypotheses.depth_sigma_m``) and the measurement is scaled against.
KINECT_SIGMA_A_M = 0.0012
KINECT_SIGMA_B_M = 0.0019
KINECT_SIGMA_Z0_M = 0.4
NOISE_LAG_PX = 8
NOISE_ROW_STEP = 16
NOISE_EDGE_MM = 40.0
NOISE_EDGE_SIGMAS = 12.0
NOISE_MIN_SAMPLES = 500
MAD_NORMAL = 0.6745


def noise_scale(depth_mm: np.ndarray) -> float | None:
    """The depth noise of this image against the Kinect-class model (1: as the model, 0: none),
    or None when too little of the image has depth to tell."""
    rows = depth_mm[::NOISE_ROW_STEP].astype(np.float32)
    lag = NOISE_LAG_PX
    if rows.shape[1] <= 2 * lag:
        return None
    # Every other column: the middle of each triple (its neighbours lag pixels either side).
    a, b, c = rows[:, : -2 * lag:2], rows[:, lag:-lag:2], rows[:, 2 * lag::2]
    ok = (a > 0) & (b > 0) & (c > 0)
    d2 = np.abs(a - 2.0 * b + c)[ok]
    z = b[ok] * np.float32(0.001)
    sigma_mm = np.float32(1000.0) * (np.float32(KINECT_SIGMA_A_M) + np.float32(KINECT_SIGMA_B_M)
                                     * np.maximum(z - np.float32(KINECT_SIGMA_Z0_M), 0) ** 2)
    smooth = d2 < np.maximum(np.float32(NOISE_EDGE_MM), np.float32(NOISE_EDGE_SIGMAS) * sigma_mm)
    if int(np.count_nonzero(smooth)) < NOISE_MIN_SAMPLES:
        return None
    r = d2[smooth] / (np.float32(np.sqrt(6.0)) * sigma_mm[smooth])
    return float(np.median(r)) / MAD_NORMAL
