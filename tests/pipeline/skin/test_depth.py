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


def test_a_point_behind_a_nearer_surface_or_outside_the_image_is_hidden() -> None:
    from pipeline.skin.depth import hidden_at

    K = np.array([[525.0, 0, 320], [0, 525.0, 240], [0, 0, 1]])
    d = np.full((480, 640), 1500, np.uint16)  # a wall (a torso) at 1.5 m
    assert "30 cm nearer" in str(hidden_at(d, K, np.array([0.0, 0.0, 1.8])))  # a hand behind the back
    # A hand's own fingers pointing at the camera lie up to about 11 cm ahead of its centre: not hidden.
    assert hidden_at(d, K, np.array([0.0, 0.0, 1.61])) is None
    assert hidden_at(d, K, np.array([0.0, 0.0, 1.4])) is None  # in front of the wall
    assert hidden_at(d, K, np.array([2.0, 0.0, 1.0])) == "outside the image"
    # Its centre just beyond the border, the hand still shows at its depth inside the image: in sight.
    edge = np.full((480, 640), 3000, np.uint16)
    edge[200:280, :15] = 1000
    assert hidden_at(edge, K, np.array([-0.63, 0.0, 1.0])) is None
    # Fingertips peeking out beside the torso (3 x 3 cm at the hand's depth, 6 cm from its centre): in sight.
    d2 = d.copy()
    ppm = 525.0 / 1.8
    d2[240:240 + round(0.03 * ppm), 320 + round(0.06 * ppm):320 + round(0.09 * ppm)] = 1780
    assert hidden_at(d2, K, np.array([0.0, 0.0, 1.8])) is None
    # Beside the torso, with only far background around it: nothing hides it.
    d3 = d.copy()
    d3[:, 300:] = 3500
    assert hidden_at(d3, K, np.array([0.0, 0.0, 1.8])) is None
    # No depth there: no evidence either way.
    assert hidden_at(np.zeros_like(d), K, np.array([0.0, 0.0, 1.8])) is None


def test_the_depth_noise_is_measured_on_the_image_itself() -> None:
    from pipeline.skin.depth import noise_scale
    from pipeline.sources.episodes import Episode

    # The suite's sensors: 0.7-1.6 x the Kinect-class model, per episode; and a noise-free one.
    for index in (1, 4):
        ep = Episode(1, index)
        f, _ = ep.render(10)
        drawn = ep.renderer.room.depth_noise
        measured = noise_scale(f.depth_mm)
        assert measured is not None and abs(measured - drawn) < 0.15 * drawn
        clean, _ = Episode(1, index, noise_scale=0.0).render(10)
        assert noise_scale(clean.depth_mm) is not None and noise_scale(clean.depth_mm) < 0.05  # type: ignore[operator]
    # A structured-light sensor's noise is correlated over its matching window (9 x 9 pixels): the
    # measurement looks far enough apart to see most of it.
    import cv2

    clean, _ = Episode(2, 1, noise_scale=0.0).render(30)
    z = clean.depth_mm.astype(np.float32) / 1000.0
    blurred = cv2.blur(np.random.default_rng(0).standard_normal(z.shape).astype(np.float32), (9, 9))
    sigma_mm = 1000.0 * (0.0012 + 0.0019 * np.maximum(z - 0.4, 0.0) ** 2)
    noisy = np.where(clean.depth_mm > 0, np.round(clean.depth_mm + blurred / blurred.std() * sigma_mm), 0)
    measured = noise_scale(noisy.astype(np.uint16))
    assert measured is not None and 0.8 < measured < 1.15
    # Edges between surfaces are not noise: a step image with no noise measures none.
    step = np.full((240, 320), 1500, np.uint16)
    step[:, 160:] = 2500
    assert noise_scale(step) == 0.0
    assert noise_scale(np.zeros((240, 320), np.uint16)) is None  # nothing to measure on


def test_a_predicted_palm_is_covered_only_by_a_surface_well_in_front_of_it() -> None:
    from pipeline.skin.depth import covered_at

    K = np.array([[525.0, 0, 320], [0, 525.0, 240], [0, 0, 1]])
    d = np.full((480, 640), 2000, np.uint16)  # the torso at 2.0 m
    assert covered_at(d, K, np.array([0.0, 0.0, 2.2]))  # the hand behind the back, 20 cm behind it
    # The hand's own surface 2-3 cm in front of its palm centre, and a prediction a little off in
    # depth, is no cover: nor is a surface behind it.
    assert not covered_at(d, K, np.array([0.0, 0.0, 2.03]))
    assert not covered_at(d, K, np.array([0.0, 0.0, 1.8]))
    # Only most of the palm-sized patch counts: the torso's edge over a few of its columns is not.
    edge = np.full((480, 640), 3500, np.uint16)
    edge[:, :313] = 2000  # 3 of the 21 px columns round u = 320 at 2.2 m are torso
    assert not covered_at(edge, K, np.array([0.0, 0.0, 2.2]))
    # No depth there, outside the image, or behind the camera: no evidence.
    assert not covered_at(np.zeros_like(d), K, np.array([0.0, 0.0, 2.2]))
    assert not covered_at(d, K, np.array([3.0, 0.0, 1.0]))
    assert not covered_at(d, K, np.array([0.0, 0.0, -1.0]))



def test_in_image_asks_the_projection_not_the_depth() -> None:
    from pipeline.skin.depth import in_image

    K_IN = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])
    assert in_image(K_IN, (480, 640), np.array([0.0, 0.0, 3.0]))
    assert not in_image(K_IN, (480, 640), np.array([0.0, 0.0, 0.05]))  # at or behind the camera
    assert not in_image(K_IN, (480, 640), np.array([0.0, 0.5, 1.0]))  # below the bottom border (v = 502)
    assert in_image(K_IN, (480, 640), np.array([-0.6, -0.45, 1.0]))  # the top left corner (u = 4, v = 3)
