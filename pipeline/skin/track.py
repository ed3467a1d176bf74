"""Constant-velocity Kalman filter (filterpy) on the skin hand, and the search region it predicts.

The state is (x, vx, y, vy, z, vz) in the camera frame. The prediction for the next frame, with
its covariance, sizes a rectangle around the hand's projection: ``roi_margin_m`` (a hand and a
bit) plus ``roi_sigmas`` predicted standard deviations, converted to pixels at the hand's depth.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter

from pipeline.config import TrackConfig

POS = [0, 2, 4]
_VEL = slice(1, 6, 2)
_POS = slice(0, 6, 2)
# Where dt goes in the transition matrix, and each axis's 2x2 block of the process noise: written
# in place of ``np.eye``/``np.kron`` each frame (the same numbers, a fifth of the cost).
_F_DT = (np.array(POS), np.array(POS) + 1)
_Q_BLOCK = tuple(np.ix_([i, i + 1], [i, i + 1]) for i in POS)
RESET_JUMP_M = 0.4  # a measurement this far from the prediction starts a new track (another hand)


def _measurement_sigma(cfg: TrackConfig, z_m: float) -> float:
    return cfg.measurement_noise_m * max(1.0, (z_m / 1.5) ** 2)


class HandTrack:
    """One hand track. ``predict(t)`` before searching a frame, ``update(t, z)`` after it."""

    def __init__(self) -> None:
        self.kf: KalmanFilter | None = None
        self.last_t: float | None = None
        self.last_seen_t: float | None = None

    @property
    def active(self) -> bool:
        return self.kf is not None

    def reset(self) -> None:
        self.kf = None
        self.last_t = self.last_seen_t = None

    def _start(self, t: float, z: np.ndarray, cfg: TrackConfig) -> None:
        kf = KalmanFilter(dim_x=6, dim_z=3)
        kf.x = np.zeros((6, 1))
        kf.x[POS, 0] = z
        sigma = _measurement_sigma(cfg, float(z[2]))
        kf.P = np.diag([sigma**2, 1.0, sigma**2, 1.0, sigma**2, 1.0])
        kf.H = np.zeros((3, 6))
        kf.H[[0, 1, 2], POS] = 1.0
        self.kf = kf
        self.last_t = self.last_seen_t = t

    def predict(self, t: float, cfg: TrackConfig) -> tuple[np.ndarray, np.ndarray] | None:
        """Advance to time ``t``; the predicted position and its 3x3 covariance, or None (no track)."""
        if self.kf is None or self.last_t is None:
            return None
        if self.last_seen_t is not None and t - self.last_seen_t > cfg.lost_after_s:
            self.reset()
            return None
        dt = max(t - self.last_t, 1e-4)
        f = np.eye(6)
        f[_F_DT] = dt
        self.kf.F = f
        # filterpy's Q_discrete_white_noise(dim=2, block_size=3), the same numbers without its
        # generic block_diag (a third of this node's bookkeeping at 30 Hz).
        q = np.array([[0.25 * dt**4, 0.5 * dt**3], [0.5 * dt**3, dt**2]]) * cfg.accel_noise**2
        big = np.zeros((6, 6))
        for block in _Q_BLOCK:
            big[block] = q
        self.kf.Q = big
        self.kf.predict()
        self.last_t = t
        return self.position(), self.covariance()

    def update(self, t: float, z: tuple[float, float, float], cfg: TrackConfig) -> None:
        zz = np.asarray(z, dtype=np.float64)
        if self.kf is None or np.linalg.norm(zz - self.position()) > RESET_JUMP_M:
            self._start(t, zz, cfg)
            return
        sigma = _measurement_sigma(cfg, float(zz[2]))
        self.kf.update(zz.reshape(3, 1), R=np.eye(3) * sigma**2)
        self.last_seen_t = t

    def position(self) -> np.ndarray:
        assert self.kf is not None
        return self.kf.x[_POS, 0].astype(np.float64)

    def velocity(self) -> np.ndarray:
        assert self.kf is not None
        return self.kf.x[_VEL, 0].astype(np.float64)

    def covariance(self) -> np.ndarray:
        assert self.kf is not None
        return self.kf.P[_POS, _POS].astype(np.float64)


def search_region(pos: np.ndarray, cov: np.ndarray, K: np.ndarray, shape: tuple[int, int],
                  cfg: TrackConfig) -> tuple[int, int, int, int] | None:
    """Pixel rectangle (u0, v0, u1, v1), end-exclusive, around ``pos``; None if it leaves the image."""
    z = float(pos[2])
    if z <= 0.1:
        return None
    sigma = float(np.sqrt(max(np.linalg.eigvalsh(cov).max(), 0.0)))
    r_m = cfg.roi_margin_m + cfg.roi_sigmas * sigma
    r_px = K[0, 0] * r_m / max(z - r_m, 0.1)
    u = K[0, 0] * pos[0] / z + K[0, 2]
    v = K[1, 1] * pos[1] / z + K[1, 2]
    h, w = shape
    u0, u1 = max(int(u - r_px), 0), min(int(u + r_px) + 1, w)
    v0, v1 = max(int(v - r_px), 0), min(int(v + r_px) + 1, h)
    if u0 >= u1 or v0 >= v1:
        return None
    return u0, v0, u1, v1
