from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.config import Config, apply_patch
from pipeline.messages import Frame, Joints, SkinResult
from pipeline.skeleton import SkeletonNode
from pipeline.skin.depth import back_project, in_image
from pipeline.skin.hypotheses import BandGrid, GoesOn, Hypothesis, attached_points
from pipeline.skin.node import J, SkinNode, _goes_behind, _Search, palm_centre
from pipeline.sources.scenes import SyntheticScene


def _run(cfg: Config, frame: Frame, with_skeleton: bool = True):
    joints = SkeletonNode().process(cfg, frame) if with_skeleton else None
    return SkinNode().process(cfg, frame, joints)


@pytest.mark.parametrize("space", ["ycbcr", "hsv", "normrg"])
@pytest.mark.parametrize("index", [0, 45, 75, 110])
def test_object_is_the_palm_centre_within_2cm(scene_vga: SyntheticScene, space: str, index: int) -> None:
    cfg = apply_patch(Config(), {"skin": {"color_space": space}})
    frame = scene_vga.render(index)
    res = _run(cfg, frame)
    assert res.object_m is not None, res.reason
    assert np.linalg.norm(np.array(res.object_m) - frame.hand_gt_m) < 0.02
    assert res.face_removed_points > 0


def test_qvga_works_too(scene_qvga: SyntheticScene) -> None:
    frame = scene_qvga.render(75)
    res = _run(apply_patch(Config(), {"skin": {"stride": 1}}), frame)
    assert res.object_m is not None
    assert np.linalg.norm(np.array(res.object_m) - frame.hand_gt_m) < 0.025


def test_palm_centre_lies_behind_the_visible_surface() -> None:
    p = palm_centre(np.array([0.0, 0.0, 1.0]), 0.03)
    assert np.allclose(p, [0, 0, 1.03])
    q = palm_centre(np.array([0.3, 0.4, 1.2]), 0.026)
    assert np.linalg.norm(q) == pytest.approx(1.3 + 0.026)


def test_face_is_removed_even_when_it_is_nearest_the_robot(reach_frame: Frame) -> None:
    # Put the robot right in front of the face: without face removal the face wins.
    face = reach_frame.face_gt_m
    robot = [float(face[0]), float(face[1]), float(face[2]) - 0.3]
    near_face = apply_patch(Config(), {"robot": {"position_m": robot}})
    # ... and without the other evidence against it: the head finder, and the skeleton's arms.
    no_removal = apply_patch(near_face, {"face": {"remove_near_head": False, "head": {"enabled": False}},
                                         "hand": {"acquire_frames": 1, "arm_gate_m": 5.0}})
    wrong = _run(no_removal, reach_frame)
    at_face = [c for c in wrong.candidates if np.linalg.norm(np.array(c.position_m) - face) < 0.12]
    assert at_face and all(c.reason in (None, "new and unconfirmed") for c in at_face)
    right = _run(near_face, reach_frame)
    assert right.object_m is not None and np.linalg.norm(np.array(right.object_m) - face) > 0.3


def test_last_head_is_used_when_the_skeleton_is_lost(scene_vga: SyntheticScene) -> None:
    face = scene_vga.render(0).face_gt_m
    cfg = apply_patch(Config(), {"robot": {"position_m": [float(face[0]), float(face[1]), float(face[2]) - 0.3]}})
    node, skel = SkinNode(), SkeletonNode()
    f0 = scene_vga.render(0)
    node.process(cfg, f0, skel.process(cfg, f0))
    lost = dataclasses.replace(scene_vga.render(3), skeleton_m=None)
    res = node.process(cfg, lost, skel.process(cfg, lost))
    assert res.object_m is not None and np.linalg.norm(np.array(res.object_m) - face) > 0.3


def test_empty_depth_band_gives_a_reason(reach_frame: Frame) -> None:
    cfg = apply_patch(Config(), {"skin": {"depth": {"near_m": 6.0, "far_m": 7.0}}})
    node = SkinNode()
    res = node.process(cfg, reach_frame, None)
    assert res.object_m is None and "no depth reading in range" in (res.reason or "")
    assert node.waiting_reason == res.reason


def test_no_skin_and_size_limits_give_reasons(reach_frame: Frame) -> None:
    res = _run(apply_patch(Config(), {"skin": {"ycbcr": {"cr": [250, 255]}}}), reach_frame)
    assert res.object_m is None and "no ycbcr skin pixels" in (res.reason or "")
    res = _run(apply_patch(Config(), {"skin": {"cluster": {"min_points": 5000, "max_points": 6000}}}), reach_frame)
    assert res.object_m is None and "no skin cluster" in (res.reason or "")
    assert "surface" not in (res.reason or "")  # the count alone, by default
    res = _run(apply_patch(Config(), {"skin": {"cluster": {"min_points": 5000, "max_points": 6000,
                                                           "min_points_depth_m": 3.0}}}), reach_frame)
    assert res.object_m is None and "or as much surface as 5000 at 3 m, beyond it" in (res.reason or "")


def test_depth_holes_do_not_move_the_estimate(reach_frame: Frame) -> None:
    cfg = Config()
    rng = np.random.default_rng(0)
    depth = reach_frame.depth_mm.copy()
    depth[rng.random(depth.shape) < 0.3] = 0  # 30 % of readings missing
    holed = dataclasses.replace(reach_frame, depth_mm=depth)
    a, b = _run(cfg, reach_frame), _run(cfg, holed)
    assert a.object_m is not None and b.object_m is not None
    assert np.linalg.norm(np.array(a.object_m) - np.array(b.object_m)) < 0.01


def test_a_head_found_by_shape_alone_never_erases_a_healthy_skeletons_hand(reach_frame: Frame) -> None:
    # A look-alike "head" (a box's grain, a round fist seen from above) tracked by shape right where
    # the hand is: with a healthy skeleton putting its hand there, the hand wins.
    cfg = apply_patch(Config(), {"robot": {"position_m": [float(x) for x in reach_frame.hand_gt_m]}})

    def with_false_head(frame: Frame, skeleton: bool):
        node = SkinNode()
        for k in range(2):  # seen twice: a shape head is removed from then on
            node.heads.update(frame.hand_gt_m + np.array([0.03, 0.0, 0.0]), frame.stamp_s - 0.01 * k, "shape")
        joints = SkeletonNode().process(cfg, frame) if skeleton else None
        return node.process(cfg, frame, joints)

    res = with_false_head(reach_frame, True)
    assert res.object_m is not None and np.linalg.norm(np.array(res.object_m) - reach_frame.hand_gt_m) < 0.03
    # Without the skeleton nothing vouches for the hand: the head track removes what lies at it.
    bare = dataclasses.replace(reach_frame, skeleton_m=None)
    res = with_false_head(bare, False)
    assert res.object_m is None or np.linalg.norm(np.array(res.object_m) - reach_frame.hand_gt_m) > 0.1


def test_a_head_looked_at_and_not_seen_ages_even_with_no_skin_in_view(scene_vga: SyntheticScene) -> None:
    # The skeleton placed the head, then the person left: every later search finds no skin at all.
    # The head must still age and expire (a head kept by its clock alone would erase a hand there).
    cfg = Config()
    node, skel = SkinNode(), SkeletonNode()
    f0 = scene_vga.render(0)
    node.process(cfg, f0, skel.process(cfg, f0))
    assert node.heads.current(f0.stamp_s, cfg.face.head_max_age_s)
    empty = np.zeros_like(f0.depth_mm)
    for k in range(1, 45):
        f = dataclasses.replace(f0, seq=k, stamp_s=f0.stamp_s + k / 30, depth_mm=empty, skeleton_m=None)
        node.process(cfg, f, None)
    assert node.heads.current(f0.stamp_s + 44 / 30, cfg.face.head_max_age_s) == []


def test_the_followed_open_hand_stays_followed_when_the_border_cuts_it() -> None:
    # Random-suite episode 103 (suite seed 0): an open hand, 14-15 cm long, reaching along the left
    # image border with the skeleton lost from the start. Touching the border it was "cut, and
    # already 14 cm long" (more than a hand may show when cut), so the other hand took over for 42
    # frames. No longer than it was seen whole, where it is predicted, it is that hand.
    from pipeline.sources.episodes import Episode
    from tests.pipeline.scenes import errors_cm, run

    ep = Episode(0, 103)
    assert ep.skeleton_mode == "lost_start" and ep.conditions["hand_shape"] == "open"
    errs, n = errors_cm(run(ep, 60))
    assert n >= 55
    assert int((errs[20:] <= 10).sum()) >= 36, np.round(errs[20:], 1)


def test_a_far_open_hand_keeps_its_palm_centre_from_frame_to_frame() -> None:
    # Random-suite episode 22 (suite seed 0): an open hand hanging 2.2-2.35 m away, where one frame's
    # thickness straddles what tells an open hand from a fist. Decided frame by frame, the palm
    # centre flipped between the open hand's and the fist's estimate (1.6 and 5.7 cm off in turn,
    # frames 7-17); weighed by thickness pooled over the followed hand's last frames, it stays put.
    from pipeline.sources.episodes import Episode
    from tests.pipeline.scenes import errors_cm, run

    ep = Episode(0, 22)
    assert ep.conditions["hand_shape"] == "open" and ep.conditions["distance"] == "far"
    errs, n = errors_cm(run(ep, 29))
    assert n == 29 and np.isfinite(errs[3:]).all()
    assert float(errs[3:].max()) < 3.5, np.round(errs, 1)
    assert float(np.abs(np.diff(errs[3:])).max()) < 1.5, np.round(errs, 1)


def test_a_followed_hand_going_out_over_the_border_is_not_swapped_for_the_other_one() -> None:
    # Suite seed 3, episode 34: both hands reach out to the right; the followed one goes over the image
    # border and shows less than a hand's size from frame 49 on. Before, the other hand (20 cm away,
    # inside the gate grown by the miss) took its place for 34 frames.
    from pipeline.sources.episodes import HAND
    from pipeline.suite import run_episode

    s = run_episode(3, 34, 60, Config().model_dump(mode="json"))
    assert s.visible[45:60].all()  # the followed hand still shows (a few dozen pixels and more)
    assert not (np.asarray(s.landed) == HAND).any()  # never on the other hand
    assert np.nanmax(np.asarray(s.err_cm)[:50]) < 6.0  # and on this one while it is followed


def test_what_the_border_cuts_beside_the_followed_fist_does_not_replace_it() -> None:
    # Suite seed 1, episode 23: a fist at the image border with a cut-off sliver beside it. The
    # sliver stands for the followed hand only when nothing else does: the fist stays followed.
    from pipeline.suite import run_episode

    s = run_episode(1, 23, 38, Config().model_dump(mode="json"))
    err = np.asarray(s.err_cm)[28:38]
    assert np.isfinite(err).all() and float(err.max()) < 3.0


def test_a_skeleton_hand_with_no_skin_at_it_is_not_held_for_the_hand() -> None:
    # Suite seed 4, episode 29: the tracker puts a hand on the elbow; the hand goes onto the chest
    # out of sight (frame 26 on, not a pixel of it shows) and nothing nearer hides it. The skeleton's
    # other hand joint still agreed with the last skin hand, so for the half second the selector
    # holds a skeleton hand it was published in 9 of those frames. No skin point lies within a palm
    # of that joint: it is not seen, and not published.
    from pipeline.suite import run_episode

    s = run_episode(4, 29, 45, Config().model_dump(mode="json"))
    assert s.hidden[26:].all() and s.visible[:25].all()
    assert not s.have[27:].any()  # (frame 26: what the skin branch followed the frame before)
    assert s.have[:25].all() and float(np.nanmax(np.asarray(s.err_cm)[:25])) < 3.0


def test_the_body_span_outlives_the_skeleton_for_dropping_skin_behind_the_person() -> None:
    # Suite seed 4, episode 59: a person crouching, seen from above, rests a hand beside the body 35 cm
    # behind their face; the skeleton is lost at frame 40. Skin farther than the person is dropped:
    # with the skeleton, "the person" reaches down to the hips; without it, the face alone was left
    # (+ 30 cm), the hand was dropped with what lies behind and the other hand followed 50 cm off.
    # The head's track keeps the span its skeleton last showed.
    from pipeline.suite import run_episode

    s = run_episode(4, 59, 60, Config().model_dump(mode="json"))
    assert s.visible.all()
    err = np.asarray(s.err_cm)
    assert s.have[:40].all() and float(np.nanmax(err[:40])) < 3.0
    after = err[42:60]
    assert np.isfinite(after).sum() >= 16 and float(np.nanmax(after)) < 5.0


def test_the_shape_rules_take_off_the_depth_noise_this_sensor_has() -> None:
    # auto: measured on the sensor's own images (a noise-free one: none to take off); a number: that.
    from pipeline.sources.episodes import Episode

    frames = [Episode(1, 4, noise_scale=0.0).render(i)[0] for i in range(3)]
    node = SkinNode()
    for f in frames:
        node.process(Config(), f)
    assert node._noise < 0.05
    fixed = apply_patch(Config(), {"skin": {"depth_noise": 1.0}})
    node = SkinNode()
    node.process(fixed, frames[0])
    assert node._noise == 1.0
    with pytest.raises(ValueError):
        apply_patch(Config(), {"skin": {"depth_noise": -0.5}})
    with pytest.raises(ValueError):
        apply_patch(Config(), {"skin": {"depth_noise": "kinect"}})


def test_the_followed_hands_colour_is_learnt_from_its_strong_frames_and_unlike_ones_are_weak() -> None:
    from pipeline.skin.head import chroma
    from pipeline.skin.hypotheses import UNLIKE_DETAIL, Hypothesis
    from pipeline.skin.node import HAND_RG_KEEP_S, HAND_RG_SETTLE, HandColour, _unlike

    rng = np.random.default_rng(3)

    def pixels(rgb: tuple[int, int, int], n: int = 200, shade: float = 0.3) -> np.ndarray:
        # One albedo under shading: brightness varies, chromaticity does not.
        k = 1.0 - shade * rng.random((n, 1))
        return np.clip(np.array(rgb, float) * k + rng.normal(0, 2, (n, 3)), 0, 255).astype(np.uint8)

    dark_skin, tan_shirt = pixels((120, 80, 60)), pixels((190, 160, 125))
    assert np.linalg.norm(chroma(dark_skin) - chroma(pixels((120, 80, 60), shade=0.7))) < 0.01

    def hyp(px: np.ndarray, confirmed: bool = True) -> Hypothesis:
        h = Hypothesis(np.arange(3), np.zeros(3), 1.0, np.zeros(3), 0.0, 0.0, (0, 0, 1, 1), False, False, 0)
        h.rg_fn, h.confirmed, h.embedded_fn = (lambda: chroma(px)), confirmed, (lambda: None)
        return h

    node = SkinNode()
    stamp = 1.0

    class _F:  # the learning step reads only the frame's stamp
        stamp_s = stamp

    node._learn_hand_colour(_F(), hyp(dark_skin, confirmed=False))  # type: ignore[arg-type]
    assert node._hand_rg is None  # an unconfirmed candidate teaches nothing
    # One odd first frame does not stand for the hand: until HAND_RG_SETTLE frames in a row agree,
    # the colour judges nothing and a sample far off starts it afresh.
    node._learn_hand_colour(_F(), hyp(tan_shirt))  # type: ignore[arg-type]
    assert node._hand_rg is not None and not node._hand_rg.settled
    for _ in range(HAND_RG_SETTLE):
        node._learn_hand_colour(_F(), hyp(dark_skin))  # type: ignore[arg-type]
    known = node._hand_rg
    assert known is not None and known.settled and np.linalg.norm(known.rg - chroma(dark_skin)) < 0.005
    shirt, hand = hyp(tan_shirt), hyp(pixels((120, 80, 60)))
    shirt.unlike_fn = lambda: _unlike(shirt.rg_fn, known)  # type: ignore[arg-type]
    hand.unlike_fn = lambda: _unlike(hand.rg_fn, known)  # type: ignore[arg-type]
    assert shirt.embedded and shirt.detail == UNLIKE_DETAIL
    assert not hand.embedded
    # A sensor or a light whose colour moves more widens the limit by that spread.
    wide = HandColour(known.rg, 0.02**2, known.stamp_s, known.frames)
    assert not _unlike(shirt.rg_fn, wide)  # type: ignore[arg-type]
    # A weak frame (here: unlike) never moves the memory, nor does a followed hand more than half the
    # limit off (taken up on other evidence: the memory must not drift from one thing to the next).
    node._learn_hand_colour(_F(), shirt)  # type: ignore[arg-type]
    assert node._hand_rg is known
    off = hyp(pixels((120, 87, 60)))
    assert 0.5 * known.limit() < np.linalg.norm(off.rg_fn() - known.rg) < known.limit()  # type: ignore[misc]
    node._learn_hand_colour(_F(), off)  # type: ignore[arg-type]
    assert node._hand_rg is known
    node._learn_hand_colour(_F(), hand)  # type: ignore[arg-type]
    assert node._hand_rg is not known  # the same hand again: learnt
    # It is forgotten HAND_RG_KEEP_S after the last strong frame: the next thing followed starts it anew.
    _F.stamp_s = stamp + HAND_RG_KEEP_S + 0.1
    node._learn_hand_colour(_F(), hyp(tan_shirt))  # type: ignore[arg-type]
    assert node._hand_rg is not None and np.allclose(node._hand_rg.rg, chroma(tan_shirt))


def test_a_hand_colour_unlike_every_face_seen_is_not_learnt() -> None:
    """The first thing followed may be a tan box or a shirt: with a face seen, a colour unlike every
    face does not become the hand's (it would keep the hand out); faces never make a candidate weak."""
    from pipeline.skin.head import chroma
    from pipeline.skin.hypotheses import Hypothesis
    from pipeline.skin.node import UNLIKE_FACE_RG, _unlike_every_face

    face, tan_box = np.array([[150, 100, 80]] * 9, np.uint8), np.array([[200, 180, 150]] * 9, np.uint8)
    assert np.linalg.norm(chroma(face) - chroma(tan_box)) > UNLIKE_FACE_RG

    def hyp(px: np.ndarray) -> Hypothesis:
        h = Hypothesis(np.arange(3), np.zeros(3), 1.0, np.zeros(3), 0.0, 0.0, (0, 0, 1, 1), False, False, 0)
        h.rg_fn, h.confirmed, h.embedded_fn = (lambda: chroma(px)), True, (lambda: None)
        return h

    class _F:
        stamp_s = 1.0

    node = SkinNode()
    node._face_rgs = [chroma(face)]
    assert _unlike_every_face(chroma(tan_box), node._face_rgs)
    box = hyp(tan_box)
    node._learn_hand_colour(_F(), box)  # type: ignore[arg-type]
    assert node._hand_rg is None and not box.embedded
    node._learn_hand_colour(_F(), hyp(face))  # type: ignore[arg-type]
    assert node._hand_rg is not None  # a hand like a face seen is learnt


def test_a_hand_let_go_as_clothing_keeps_its_colour_only_where_a_face_seen_has_it() -> None:
    """A followed hand let go as patchy (clothing) leaves its colour behind: it is no hand's. A face
    seen now with that colour says it is this person's skin: kept, so that another person's hand a
    shade off stays unlike it. No face, or only a face a shade off (another person's), forgets it."""
    from pipeline.skin.head import chroma
    from pipeline.skin.hypotheses import Hypothesis
    from pipeline.skin.node import HAND_RG_SETTLE, HandColour, _unlike

    skin, other = np.array([[150, 100, 80]] * 9, np.uint8), np.array([[165, 100, 75]] * 9, np.uint8)
    patchy = Hypothesis(np.arange(3), np.zeros(3), 1.0, np.zeros(3), 0.0, 0.0, (0, 0, 1, 1), False, False, 0)
    patchy.reason = "patchy"
    memory = HandColour(chroma(skin), 0.0, 1.0, HAND_RG_SETTLE)
    assert _unlike(lambda: chroma(other), memory)  # the other person's skin is a shade off this hand's

    def left(faces: list[np.ndarray], hyps: list[Hypothesis]) -> HandColour | None:
        node = SkinNode()
        node._hand_rg, node._face_rgs = memory, faces
        node._forget_clothing_colour(hyps)
        return node._hand_rg

    assert left([chroma(skin)], [patchy]) is memory
    assert left([chroma(other), chroma(skin)], [patchy]) is memory
    assert left([], [patchy]) is None
    assert left([chroma(other)], [patchy]) is None
    assert left([], []) is memory  # nothing let go: nothing forgotten


def test_a_face_off_the_skin_locus_switches_the_locus_off() -> None:
    """A face seen off the locus says this light or this camera puts skin off it: the locus then makes
    no candidate weak. Faces on it, or none seen, leave it judging."""
    from pipeline.skin.node import _locus_judges

    assert _locus_judges([])
    assert _locus_judges([np.array([0.42, 0.32])])  # a face of medium tone under a neutral light
    assert not _locus_judges([np.array([0.42, 0.32]), np.array([0.30, 0.40])])  # one under a green cast


def test_a_face_seen_from_the_side_with_no_skeleton_is_never_the_hand() -> None:
    # Random-suite episode 111 (suite seed 0): a crouching person turning to walk out of view, the
    # skeleton lost from the start. Seen from the side, the head is as wide as the shoulders below it
    # are 1.5 times (the head finder asks for 1.6: no head is found), and the face is a 16 x 12 cm
    # blob of skin, a candidate like a hand. Once the track rule let the first strong candidate be
    # taken up, it was the face for 5 frames; as wide as a face and not flat, it is weaker evidence.
    from pipeline.sources.episodes import FACE, Episode
    from pipeline.suite import landed_on
    from tests.pipeline.scenes import run

    ep = Episode(0, 111)
    assert ep.skeleton_mode == "lost_start" and ep.conditions["pose"] == "crouching"
    on_face = [landed_on(np.array(res.object_m), t.points, t.classes, True) == FACE
               for _, t, res in run(ep, 90) if res.object_m is not None]
    assert not any(on_face)


K_VGA = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])


def _search_with_skin_at_the_right_border() -> tuple[Frame, _Search]:
    # A wall 1 m away, and skin (a wrist, a sleeve) along the right border of the image at its depth.
    frame = Frame(0, 0.0, np.zeros((480, 640, 3), np.uint8), np.full((480, 640), 1000, np.uint16), K_VGA)
    v = np.arange(0, 480, 2)
    raw = back_project(np.full(v.shape, 638), v, np.full(v.shape, 1.0), K_VGA)
    return frame, _Search(SkinResult(0, 0.0, None), raw_skin=raw)


def _joints(left: tuple[float, float, float], right: tuple[float, float, float]) -> Joints:
    p = np.full((15, 3), np.nan)
    p[J["left_hand"]], p[J["right_hand"]] = left, right
    return Joints(0, 0.0, p)


def test_a_skeleton_hand_beyond_the_image_border_is_not_seen() -> None:
    frame, s = _search_with_skin_at_the_right_border()
    inside = (0.58, 0.0, 1.0)  # 3 px inside the border, skin beside it: may be seen
    beyond = (0.66, 0.0, 1.0)  # its palm centre 27 px (5 cm) beyond: what shows there is not it
    assert in_image(K_VGA, (480, 640), np.array(inside)) and not in_image(K_VGA, (480, 640), np.array(beyond))
    hidden = SkinNode._hidden_hands(Config(), frame, _joints(inside, beyond), s)
    assert hidden == (beyond,)


def test_a_palm_beside_its_own_fingers_does_not_go_on_behind_them() -> None:
    # A palm (region 0, 20 x 20 px at 1.55 m) whose left edge lies beside its own fingers (region 1,
    # 8 px wide, 10 cm nearer): not joined, it is a thing going on behind a nearer surface; with the
    # fingers' region joined to it (``fingers_in_front``), the two are one hand, which does not.
    cu, cv = np.meshgrid(np.arange(100, 120), np.arange(50, 70))
    fu, fv = np.meshgrid(np.arange(92, 100), np.arange(50, 70))
    u = np.concatenate([cu.ravel(), fu.ravel()])
    v = np.concatenate([cv.ravel(), fv.ravel()])
    z = np.concatenate([np.full(cu.size, 1.55), np.full(fu.size, 1.45)]).astype(np.float32)
    labels = np.concatenate([np.zeros(cu.size, np.int32), np.ones(fu.size, np.int32)])
    grid = BandGrid.of(u, v, z, np.ones(u.size, dtype=bool), (480, 640), 1)

    def continues(idx: np.ndarray) -> GoesOn:
        same, hidden, off, outline = attached_points(u[idx], v[idx], z[idx], grid)
        return GoesOn(hidden, same, off, outline, hidden)

    palm = Hypothesis(np.arange(cu.size), np.array([0.0, 0.0, 1.575]), 1.55, np.array([0.08, 0.06, 0.02]), 0.01,
                      0.02, (100, 50, 119, 69), False, False, 0)
    assert _goes_behind(continues, palm, labels)
    palm.joined = (1,)
    assert not _goes_behind(continues, palm, labels)


def _ball_between(index: int, seed: int, att: bool) -> tuple[list, np.ndarray]:
    """A person resting their hands, the skeleton lost from the start, and a ball of their own skin
    colour on a stand halfway between them and the robot; the ball's centre (camera frame)."""
    from pipeline.sources.episodes import J as BODY
    from pipeline.sources.episodes import Thing
    from pipeline.sources.render import box, ellipsoid
    from tests.pipeline.scenes import episode, run

    ep = episode(index, seed, skeleton="lost_start", motion="rest", pose="standing")
    torso = ep.primary.skeleton(0.0, ep.robot_w)[BODY["torso"]]
    lateral = np.cross(ep.robot_w - torso, [0.0, 0.0, 1.0])
    c = torso + 0.5 * (ep.robot_w - torso) + 0.2 * lateral / np.linalg.norm(lateral)
    c[2] = 1.0
    ball = ellipsoid(c, np.eye(3), np.full(3, 0.06), np.asarray(ep.primary.person.skin_rgb, float), "object")
    stand = box(np.array([c[0], c[1], 0.47]), np.array([0.04, 0.04, 0.47]), np.array([120.0, 120.0, 125.0]))
    ep.things = [Thing("tan_plastic", "between", [ball, stand])]
    return run(ep, 30, patch={"hand": {"attached": att}}), ep.renderer.to_camera(c[None])[0]


def test_with_no_skeleton_a_ball_standing_apart_is_not_taken_for_the_hand() -> None:
    # Suite seed 3 episode 63: a skin-coloured ball on a stand between the person and the robot,
    # hand-sized, round, nearer the robot than the hands: with no skeleton it passed every shape rule
    # and was followed in 89 of 90 frames. Once the floor is taken off it stands on no surface as wide
    # as a body.
    from tests.pipeline.scenes import errors_cm

    for att in (True, False):
        res, ball = _ball_between(3, 5, att)
        on_ball = sum(r.object_m is not None and float(np.linalg.norm(np.array(r.object_m) - ball)) < 0.08
                      for _, _, r in res)
        if att:
            assert on_ball == 0
            err, n = errors_cm(res)
            assert n >= 25 and np.count_nonzero(err <= 5) >= 0.8 * n  # the hand is followed instead
        else:
            assert on_ball >= 25  # without the rule, the ball is the hand (the test can fail)
