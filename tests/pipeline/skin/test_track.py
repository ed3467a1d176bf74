import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

from pipeline.config import Config
from pipeline.skin.track import HandTrack, search_region


def _textbook(z0: np.ndarray, sigma: float) -> KalmanFilter:
    """The same filter set up the way filterpy's documentation does it (state x, vx, y, vy, z, vz)."""
    kf = KalmanFilter(dim_x=6, dim_z=3)
    kf.x = np.zeros((6, 1))
    kf.x[[0, 2, 4], 0] = z0
    kf.P = np.diag([sigma**2, 1.0, sigma**2, 1.0, sigma**2, 1.0])
    kf.H = np.zeros((3, 6))
    kf.H[[0, 1, 2], [0, 2, 4]] = 1.0
    return kf


def test_the_track_is_filterpys_constant_velocity_filter_to_the_bit() -> None:
    """The transition and noise matrices are written in place each frame (cheaper than np.eye and
    np.kron): the filter must still be the textbook one, number for number."""
    cfg = Config().track
    rng = np.random.default_rng(5)
    z0 = np.array([0.1, -0.2, 1.2])
    track = HandTrack()
    track.update(0.0, tuple(z0), cfg)
    ref = _textbook(z0, cfg.measurement_noise_m)
    t = 0.0
    for _ in range(40):
        prev, t = t, t + float(rng.uniform(0.02, 0.06))
        dt = t - prev  # as the track sees it (from the stamps)
        pos, cov = track.predict(t, cfg)  # type: ignore[misc]
        ref.F = np.eye(6)
        for i in (0, 2, 4):
            ref.F[i, i + 1] = dt
        ref.Q = Q_discrete_white_noise(dim=2, dt=dt, var=cfg.accel_noise**2, block_size=3)
        ref.predict()
        assert np.array_equal(pos, ref.x[[0, 2, 4], 0])
        assert np.array_equal(cov, ref.P[np.ix_([0, 2, 4], [0, 2, 4])])
        z = ref.x[[0, 2, 4], 0] + rng.normal(0.0, 0.005, 3)
        track.update(t, tuple(z), cfg)
        sigma = cfg.measurement_noise_m * max(1.0, (z[2] / 1.5) ** 2)
        ref.update(z.reshape(3, 1), R=np.eye(3) * sigma**2)
        assert np.array_equal(track.position(), ref.x[[0, 2, 4], 0])
        assert np.array_equal(track.velocity(), ref.x[[1, 3, 5], 0])


def test_a_jump_starts_a_new_track_and_a_lost_one_ends() -> None:
    cfg = Config().track
    track = HandTrack()
    track.update(0.0, (0.0, 0.0, 1.0), cfg)
    track.predict(0.033, cfg)
    track.update(0.033, (0.6, 0.0, 1.0), cfg)  # 60 cm away: another hand, not a 18 m/s jump
    assert np.allclose(track.position(), (0.6, 0.0, 1.0)) and np.allclose(track.velocity(), 0.0)
    assert track.predict(0.033 + cfg.lost_after_s + 0.1, cfg) is None and not track.active


def test_the_search_region_grows_with_the_prediction_uncertainty() -> None:
    cfg = Config().track
    K = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])
    p = np.array([0.0, 0.0, 1.5])
    small = search_region(p, np.eye(3) * 1e-6, K, (480, 640), cfg)
    big = search_region(p, np.eye(3) * 1e-2, K, (480, 640), cfg)
    assert small is not None and big is not None
    assert (small[2] - small[0]) < (big[2] - big[0])
    assert search_region(np.array([0.0, 0.0, 0.05]), np.eye(3), K, (480, 640), cfg) is None
