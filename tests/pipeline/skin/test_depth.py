from __future__ import annotations

import numpy as np

from pipeline.skin.depth import back_project, depth_candidates


def test_band_excludes_zero_readings_and_honours_stride() -> None:
    d = np.zeros((6, 8), np.uint16)
    d[1, 2] = 1000
    d[2, 4] = 1500
    d[4, 6] = 3000
    d[0, 0] = 0
    u, v, z = depth_candidates(d, 0.0, 2.0)
    assert sorted(zip(u.tolist(), v.tolist(), strict=True)) == [(2, 1), (4, 2)]
    assert np.allclose(sorted(z), [1.0, 1.5])
    u, v, _ = depth_candidates(d, 0.5, 4.0, stride=2)
    assert sorted(zip(u.tolist(), v.tolist(), strict=True)) == [(4, 2), (6, 4)]  # odd rows/cols not sampled


def test_back_projection_inverts_the_pinhole() -> None:
    K = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])
    p = np.array([[0.2, -0.1, 1.5]])
    u = K[0, 0] * p[:, 0] / p[:, 2] + K[0, 2]
    v = K[1, 1] * p[:, 1] / p[:, 2] + K[1, 2]
    out = back_project(u, v, p[:, 2].astype(np.float32), K)
    assert np.allclose(out, p, atol=1e-5)
