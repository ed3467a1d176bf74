"""The random suite's sensor variants: each degrades a frame as it says, and the truth stays valid."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from pipeline.sensors import SENSORS, degrade
from pipeline.sources.episodes import Episode


@pytest.fixture(scope="module")
def frame():  # type: ignore[no-untyped-def]
    return Episode(0, 3).render(10)[0]


def test_the_episodes_own_sensor_is_left_as_it_is(frame) -> None:  # type: ignore[no-untyped-def]
    assert degrade(frame, "as_rendered", np.random.default_rng(0)) is frame


def test_upscaled_frames_see_the_same_points_where_the_intrinsics_say(frame) -> None:  # type: ignore[no-untyped-def]
    up = degrade(frame, "upscaled", np.random.default_rng(0))
    assert up.rgb.shape == (960, 1280, 3) and up.depth_mm.shape == (960, 1280)
    # A pixel's 3D point (from the original's depth and intrinsics) projects into the upscaled frame
    # at a pixel with the same depth and colour.
    vs, us = np.nonzero(frame.depth_mm[200:280, 280:360])
    v, u = 200 + int(vs[0]), 280 + int(us[0])
    z = frame.depth_mm[v, u] / 1000.0
    p = np.array([(u - frame.K[0, 2]) * z / frame.K[0, 0], (v - frame.K[1, 2]) * z / frame.K[1, 1], z])
    uu, vv = up.K[0, 0] * p[0] / p[2] + up.K[0, 2], up.K[1, 1] * p[1] / p[2] + up.K[1, 2]
    assert (uu, vv) == pytest.approx((2 * u + 0.5, 2 * v + 0.5))
    assert up.depth_mm[int(vv), int(uu)] == frame.depth_mm[v, u]
    assert np.array_equal(up.hand_gt_m, frame.hand_gt_m, equal_nan=True)  # the truth is in metres: unchanged


def test_depth_holes_take_one_reading_in_twenty_and_add_none(frame) -> None:  # type: ignore[no-untyped-def]
    out = degrade(frame, "depth_holes", np.random.default_rng(1)).depth_mm
    had = frame.depth_mm > 0
    lost = had & (out == 0)
    assert 0.04 < lost.sum() / had.sum() < 0.06
    assert np.array_equal(out[had & ~lost], frame.depth_mm[had & ~lost]) and not (out[~had] > 0).any()


def test_depth_noise_grows_with_distance_and_keeps_missing_readings_missing(frame) -> None:  # type: ignore[no-untyped-def]
    out = degrade(frame, "depth_noise", np.random.default_rng(2)).depth_mm.astype(np.float64)
    d = frame.depth_mm.astype(np.float64)
    assert not (out[d == 0] > 0).any()
    for lo, hi in ((1.0, 1.5), (2.5, 3.5)):
        sel = (d >= lo * 1000) & (d < hi * 1000)
        zm = float(np.median(d[sel])) / 1000
        expected = 1.5 + 3.0 * (zm - 0.4) ** 2  # mm, as SENSORS says
        assert float(np.std(out[sel] - d[sel])) == pytest.approx(expected, rel=0.25)


def test_colour_noise_stays_an_image(frame) -> None:  # type: ignore[no-untyped-def]
    out = degrade(frame, "colour_noise", np.random.default_rng(3)).rgb
    assert out.dtype == np.uint8 and out.shape == frame.rgb.shape
    assert 3.0 < float(np.abs(out.astype(np.int16) - frame.rgb).mean()) < 6.0


def test_an_unknown_sensor_is_refused_before_any_work() -> None:
    from pipeline.config import Config
    from pipeline.suite import run_suite

    with pytest.raises(ValueError, match=r"unknown sensor 'kinect2'.*as_rendered"):
        run_suite(1, 0, 3, Config(), sensor="kinect2")
    assert set(SENSORS) == {"as_rendered", "upscaled", "depth_noise", "depth_holes", "colour_noise", "wide", "clean",
                            "joined", "shadows"}


@pytest.mark.parametrize("sensor", ["upscaled", "wide", "joined"])
def test_the_suite_reports_the_sensor_it_ran(sensor: str) -> None:
    from pipeline.config import Config
    from pipeline.suite import markdown, run_suite

    result, scores = run_suite(1, 0, 4, Config(), jobs=1, sensor=sensor)
    assert result["sensor"] == sensor and result["frames"] == 4 and len(scores) == 1
    assert f"sensor {sensor}" in markdown(result).splitlines()[0]
    if sensor == "joined":  # rendered so: the joined forearms cover some of the hands' pixels
        _, plain = run_suite(1, 0, 4, Config(), jobs=1)
        assert not np.array_equal(scores[0].hand_px, plain[0].hand_px)


def test_shadows_fall_left_of_a_nearer_surface_as_wide_as_the_disparity_step() -> None:
    from pipeline.sensors import PROJECTOR_BASELINE_M, shadowed

    fx = 525.0
    depth = np.full((40, 400), 2000, np.uint16)  # a wall at 2 m
    depth[:, 200:260] = 1000  # a board at 1 m in front of it
    out = shadowed(depth, fx)
    width = fx * PROJECTOR_BASELINE_M * (1 / 1.0 - 1 / 2.0)  # 19.7 px of disparity step
    lost = np.flatnonzero(out[20] == 0)
    assert lost.size > 0 and lost.max() == 199  # the band ends at the board's left edge
    assert abs(lost.size - width) <= 1.5 and lost.min() >= 200 - width - 1.5
    assert (out[:, 200:] == depth[:, 200:]).all()  # the board and what lies right of it keep theirs


def test_shadowed_frames_lose_depth_only_beside_steps(frame) -> None:  # type: ignore[no-untyped-def]
    out = degrade(frame, "shadows", np.random.default_rng(4)).depth_mm
    lost = (frame.depth_mm > 0) & (out == 0)
    assert 0 < lost.sum() < 0.2 * (frame.depth_mm > 0).sum()
    assert np.array_equal(out[~lost], frame.depth_mm[~lost]) and out.dtype == frame.depth_mm.dtype


def test_a_wide_lens_renders_the_same_scene_at_its_own_focal_length() -> None:
    from pipeline.sensors import FOCAL_SCALE

    # Suite seed 1 episode 21: drawn for a wider lens it would frame the person otherwise (the draw
    # checks what is in view); the variant must show the same scene.
    a, b = Episode(1, 21), Episode(1, 21, focal_scale=FOCAL_SCALE["wide"])
    assert a.conditions == b.conditions and a.robot_c == b.robot_c
    f, t = a.render(10)
    w, tw = b.render(10)
    assert w.K[0, 0] == pytest.approx(0.75 * f.K[0, 0]) and w.K[1, 1] == pytest.approx(0.75 * f.K[1, 1])
    assert np.array_equal(w.K[:, 2], f.K[:, 2]) and w.rgb.shape == f.rgb.shape
    # The same 3D scene (the truth is in metres), seen smaller: a hand covers about 0.75^2 of its pixels.
    assert np.array_equal(w.skeleton_m, f.skeleton_m, equal_nan=True)
    assert np.allclose(tw.hands, t.hands, equal_nan=True)
    assert 0.4 < tw.hand_px / t.hand_px < 0.75
    # Where the original sees a point, the wide frame sees it where its intrinsics say, at its depth.
    vs, us = np.nonzero(f.depth_mm[200:280, 280:360])
    v, u = 200 + int(vs[0]), 280 + int(us[0])
    z = f.depth_mm[v, u] / 1000.0
    uu = w.K[0, 2] + (u - f.K[0, 2]) * 0.75
    vv = w.K[1, 2] + (v - f.K[1, 2]) * 0.75
    assert abs(int(w.depth_mm[round(vv), round(uu)]) - int(f.depth_mm[v, u])) <= 30 + 20 * z
    assert degrade(w, "wide", np.random.default_rng(0)) is w  # nothing is done to the frame after


def test_the_default_lens_renders_the_frames_as_before() -> None:
    a, _ = Episode(0, 3).render(5)
    b, _ = Episode(0, 3, focal_scale=1.0).render(5)
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth_mm, b.depth_mm) and np.array_equal(a.K, b.K)


def test_a_clean_sensor_renders_the_same_scene_without_noise() -> None:
    from pipeline.sensors import NOISE_SCALE

    a, b = Episode(1, 21), Episode(1, 21, noise_scale=NOISE_SCALE["clean"])
    assert a.conditions == b.conditions and a.robot_c == b.robot_c
    f, t = a.render(10)
    c, tc = b.render(10)
    assert np.allclose(tc.hands, t.hands, equal_nan=True) and tc.hand_px == t.hand_px
    # Noise-free: a row of the back wall is smooth where the default sensor's is not.
    both = (f.depth_mm > 0) & (c.depth_mm > 0)
    d = np.abs(c.depth_mm.astype(np.int32) - f.depth_mm.astype(np.int32))[both]
    assert 0 < float(np.median(d)) < 40
    row = c.depth_mm[40, 100:540].astype(np.float64)
    noisy = f.depth_mm[40, 100:540].astype(np.float64)
    assert np.median(np.abs(np.diff(row, 2))) < 0.5 * np.median(np.abs(np.diff(noisy, 2)))
    assert degrade(c, "clean", np.random.default_rng(0)) is c


def _inside(prim, p: np.ndarray) -> bool:  # type: ignore[no-untyped-def]
    local = prim.rot.T @ (p - prim.centre) / prim.semi
    return float(local @ local) <= 1.0


@pytest.mark.parametrize("sleeves", ["long", "short", "rolled"])
def test_joined_limbs_run_the_forearm_into_the_hand(sleeves: str) -> None:
    import dataclasses

    from pipeline.sources.scenes import _arm_prims

    p = dataclasses.replace(Episode(1, 2).primary.person, sleeves=sleeves, hand="fist")
    sh, el, ha = np.array([0.2, 1.4, 0.0]), np.array([0.25, 1.1, -0.1]), np.array([0.3, 1.0, -0.35])
    fore = (ha - el) / np.linalg.norm(ha - el)
    for joined in (False, True):
        prims = _arm_prims(dataclasses.replace(p, joined_limbs=joined), sh, el, ha, 0, "left", "")
        forearm, hand = prims[-2], prims[-1]
        assert hand.tag == "hand:0:left" and not forearm.tag.startswith("hand")
        # Half-way between where the hand ellipsoid ends and its centre, on the forearm's axis, the
        # wrist: inside both with joined wrists; with the suite's ellipsoids, inside the hand only
        # (the forearm's tapered end stops short of it: a waist with background beside it).
        wrist = ha - 0.5 * hand.semi[2] * fore
        assert _inside(hand, wrist)
        assert _inside(forearm, wrist) == joined
        # Where the hand ellipsoid ends, the joined forearm is a wrist, not a point: 2 cm or more thick.
        end = ha - hand.semi[2] * fore
        side = np.cross(fore, [0.0, 0.0, 1.0])
        side /= np.linalg.norm(side)
        assert _inside(forearm, end + 0.01 * side) == joined
        # The elbow, off the joint across the forearm: inside the arm when joined; beside the suite's
        # two tapered ends when not (a waist 3-3.5 cm thick; with a rolled sleeve the roll is fat, 6.5 cm).
        across = el + (0.04 if sleeves == "rolled" else 0.025) * side
        assert any(_inside(q, across) for q in prims[:-1]) == joined


def test_joined_limbs_render_the_same_scene_otherwise() -> None:
    from pipeline.sources.scenes import J

    a, b = Episode(1, 2), Episode(1, 2, joined_limbs=True)
    assert a.conditions == b.conditions and a.robot_c == b.robot_c
    f, t = a.render(40)
    j, tj = b.render(40)
    assert np.allclose(tj.hands, t.hands, equal_nan=True)
    assert np.array_equal(j.skeleton_m, f.skeleton_m, equal_nan=True)
    # What changes is the arms (the light's shading elsewhere may move by a few grey levels: the
    # arm's shadow): within 6 cm, at their depth, of a shoulder-elbow-hand line on the image.
    changed = (np.abs(j.rgb.astype(np.int16) - f.rgb).max(axis=2) > 8) | (
        np.abs(j.depth_mm.astype(np.int32) - f.depth_mm) > 10)
    assert changed.sum() > 50
    K = f.K
    jt = np.array([b.renderer.to_camera(x) for x in b.primary.skeleton(40 / b.fps, b.robot_w)])
    uv = np.c_[K[0, 0] * jt[:, 0] / jt[:, 2] + K[0, 2], K[1, 1] * jt[:, 1] / jt[:, 2] + K[1, 2]]
    vs, us = np.nonzero(changed)
    q = np.c_[us, vs].astype(np.float64)
    near = np.zeros(vs.size, dtype=bool)
    for side in ("left", "right"):
        chain = [J[f"{side}_shoulder"], J[f"{side}_elbow"], J[f"{side}_hand"]]
        for p0, p1 in itertools.pairwise(chain):
            a0, a1 = uv[p0], uv[p1]
            w = np.clip(((q - a0) @ (a1 - a0)) / float((a1 - a0) @ (a1 - a0)), 0, 1)
            d = np.linalg.norm(q - (a0 + w[:, None] * (a1 - a0)), axis=1)
            near |= d < K[0, 0] * 0.06 / jt[p0, 2]
    assert near.mean() > 0.95
    assert degrade(j, "joined", np.random.default_rng(0)) is j
