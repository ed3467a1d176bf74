"""Hand hypotheses: merged regions split at their tips, flat things rejected, shapes scored."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from functools import partial

import numpy as np
import pytest

from pipeline.config import Config, HandConfig
from pipeline.skin.clusters import euclidean_clusters
from pipeline.skin.hypotheses import (
    FINGERS_DETAIL,
    OCCLUDED_DETAIL,
    OPEN_AT_M,
    OPEN_FLAT_M,
    OPEN_RAMP_M,
    OPEN_WINDOW,
    PATCHY_DETAIL,
    SLIVER_M,
    BandGrid,
    GoesOn,
    Hypothesis,
    OpenOrFist,
    attached_points,
    depth_sigma_m,
    fingers_in_front,
    fist_weight,
    goes_behind,
    hypotheses,
    image_across_m,
    is_box,
    is_flat,
    leads_into,
    open_palm_surface,
    principal,
    shape_score,
    skeleton_splits,
    skin_cover,
)
from tests.pipeline.scenes import DARK_SKIN, LIGHT_SKIN, border_box, episode, errors_cm, run

CFG = HandConfig()


def _arm_and_hand(continues_at_shoulder: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Visible half-surfaces of a 35 cm forearm (radius 4 cm) along +x ending in a fist at x = 0.4 m,
    1.5 m from the camera, sampled like the depth band; and where the arm goes on (its far end)."""
    rng = np.random.default_rng(0)
    x = rng.uniform(0.0, 0.35, 3000)
    a = rng.uniform(-np.pi / 2, np.pi / 2, 3000)
    arm = np.stack([x, 0.04 * np.sin(a), 1.5 - 0.04 * np.cos(a)], axis=1)
    th, ph = rng.uniform(-np.pi / 2, np.pi / 2, (2, 1500))
    hand = np.stack([0.4 + 0.05 * np.sin(th) * np.cos(ph), 0.042 * np.sin(ph), 1.5 - 0.035 * np.cos(th) * np.cos(ph)],
                    axis=1)
    pts = np.concatenate([arm, hand]).astype(np.float32)
    u = (525 * pts[:, 0] / pts[:, 2] + 320).astype(np.int64)
    v = (525 * pts[:, 1] / pts[:, 2] + 240).astype(np.int64)
    continues = (pts[:, 0] < 0.02) if continues_at_shoulder else np.zeros(len(pts), bool)
    return pts, u, v, continues


def test_weaker_evidence_says_why_first_test_first() -> None:
    def cand(cover: float, behind: bool) -> Hypothesis:
        h = Hypothesis(np.arange(10), np.array([0.0, 0.0, 1.0]), 1.0, np.array([0.1, 0.07, 0.03]), 0.01, 0.02,
                       (0, 0, 10, 10), False, False, 1)
        h.cover_fn, h.behind_fn = (lambda: cover), (lambda: behind)
        return h

    assert cand(1.0, False).weakness is None and not cand(1.0, False).embedded
    both = cand(0.3, True)  # patchy and going on behind a nearer surface: patchy is asked first
    assert both.weakness == PATCHY_DETAIL and both.embedded and both.detail == PATCHY_DETAIL
    assert cand(1.0, True).weakness == OCCLUDED_DETAIL
    told = cand(1.0, False)
    told.embedded = True  # set so from outside: weak, with no test to name
    assert told.embedded and told.weakness is None


def test_a_hand_joined_to_its_forearm_is_found_at_the_free_end() -> None:
    pts, u, v, continues = _arm_and_hand()
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    assert cl.count == 1  # one skin region: the colour test cannot tell the forearm from the hand
    hyps = hypotheses(pts, u, v, cl, lambda i: continues[i], (480, 640), CFG, 0.0)
    good = [h for h in hyps if h.reason is None]
    assert len(good) == 1 and good[0].extremity
    assert abs(good[0].position[0] - 0.37) < 0.06  # the fist's end, not the cut at the shoulder
    assert all(h.position[0] > 0.2 for h in hyps)  # the sleeve end is no candidate at all


def test_a_tip_records_how_wide_its_region_is_behind_it() -> None:
    """The identity step tells a region's ends apart by it (``identity.end_verdicts``): behind the
    fist lies the forearm, 8 cm across; a whole candidate is no tip and has none."""
    pts, u, v, continues = _arm_and_hand()
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    tips = [h for h in hypotheses(pts, u, v, cl, lambda i: continues[i], (480, 640), CFG, 0.0) if h.extremity]
    fist = min(tips, key=lambda h: abs(h.position[0] - 0.37))
    assert fist.width_behind_m is not None and 0.05 <= fist.width_behind_m <= 0.10
    hand = pts[pts[:, 0] > 0.35]
    whole = hypotheses(hand, u[pts[:, 0] > 0.35], v[pts[:, 0] > 0.35],
                       euclidean_clusters(hand, 0.015, 0.03, 30, 100_000), lambda i: np.zeros(len(i), bool),
                       (480, 640), CFG, 0.0)
    assert whole and all(h.width_behind_m is None for h in whole)


def test_a_hand_is_found_among_the_tips_of_a_region_with_five_more() -> None:
    """A person joined into one region by a skin-coloured shirt, with an object touching them: five
    limbs or corners stick out from the middle farther than the forearm with the fist does (found
    first), and the fist is still a candidate (``MAX_TIPS``)."""
    rng = np.random.default_rng(1)
    parts = [np.stack([rng.uniform(-0.12, 0.12, 4000), rng.uniform(-0.12, 0.12, 4000), np.full(4000, 1.5)], 1)]
    for ang, length in ((0.0, 0.55), (0.9, 0.5), (1.9, 0.52), (3.0, 0.5), (4.1, 0.53)):
        t = rng.uniform(0.0, length, 2500)
        w = rng.uniform(-0.035, 0.035, 2500)
        d, n = np.array([np.cos(ang), np.sin(ang)]), np.array([-np.sin(ang), np.cos(ang)])
        xy = t[:, None] * d + w[:, None] * n
        parts.append(np.stack([xy[:, 0], xy[:, 1], np.full(2500, 1.5)], 1))
    ang = 5.2
    d, n = np.array([np.cos(ang), np.sin(ang)]), np.array([-np.sin(ang), np.cos(ang)])
    t, w = rng.uniform(0.0, 0.3, 1500), rng.uniform(-0.035, 0.035, 1500)
    xy = t[:, None] * d + w[:, None] * n
    parts.append(np.stack([xy[:, 0], xy[:, 1], np.full(1500, 1.5)], 1))
    th, ph = rng.uniform(-np.pi / 2, np.pi / 2, (2, 1500))
    fist_c = 0.36 * d
    parts.append(np.stack([fist_c[0] + 0.05 * np.sin(th) * np.cos(ph), fist_c[1] + 0.042 * np.sin(ph),
                           1.5 - 0.035 * np.cos(th) * np.cos(ph)], 1))
    pts = np.concatenate(parts).astype(np.float32)
    pts[:, 2] += rng.normal(0, 0.001, len(pts)).astype(np.float32)
    u = (525 * pts[:, 0] / pts[:, 2] + 320).astype(np.int64)
    v = (525 * pts[:, 1] / pts[:, 2] + 240).astype(np.int64)
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    assert cl.count == 1
    hyps = hypotheses(pts, u, v, cl, lambda i: np.zeros(i.size, bool), (480, 640), CFG, 0.0)
    assert min(float(np.linalg.norm(h.position[:2] - fist_c)) for h in hyps) < 0.06


def _goes_on(pts: np.ndarray, touching: np.ndarray, offset_uv: tuple[float, float]) -> GoesOn:
    """The shoulder end goes on (a cut); the points ``touching`` meet a same-depth non-skin surface
    that lies towards ``offset_uv`` on the image."""
    off = np.zeros((len(pts), 2), np.float32)
    off[touching] = offset_uv
    return GoesOn(pts[:, 0] < 0.02, touching, off)


def _free_hands(pts: np.ndarray, u: np.ndarray, v: np.ndarray, g: GoesOn) -> list:
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    hyps = hypotheses(pts, u, v, cl, lambda i: GoesOn(g.edge[i], g.attached[i], g.offset[i]), (480, 640), CFG, 0.0)
    return [h for h in hyps if h.reason is None]


def test_a_fist_touching_the_thigh_from_the_side_is_still_a_free_end() -> None:
    # A fist hanging beside the hip: the trousers touch it from the side (+v on the image, across
    # the arm), not beyond its end (+u, along the arm): it is still the hand.
    pts, u, v, _ = _arm_and_hand()
    side = (pts[:, 0] > 0.33) & (pts[:, 1] > 0.0)
    good = _free_hands(pts, u, v, _goes_on(pts, side, (0.0, 2.0)))
    assert len(good) == 1 and abs(good[0].position[0] - 0.37) < 0.06
    # The same contact beyond the end (a sleeve going on past the skin): no free end there.
    assert not _free_hands(pts, u, v, _goes_on(pts, pts[:, 0] > 0.40, (2.0, 0.0)))


def test_a_flat_board_is_flat_at_any_size_above_a_palm() -> None:
    rng = np.random.default_rng(1)
    for w in (0.14, 0.3, 0.6):
        board = np.stack([rng.uniform(0, w, 2000), rng.uniform(0, w, 2000),
                          1.8 + rng.normal(0, 0.006, 2000)], axis=1)  # sensor noise at 1.8 m
        size, _, sd = principal(board)
        assert is_flat(size, sd, 1.8, CFG), w
    fist = np.stack([rng.normal(0, 0.02, 2000), rng.normal(0, 0.018, 2000), 1.8 + rng.normal(0, 0.015, 2000)], axis=1)
    size, _, sd = principal(fist)
    assert not is_flat(size, sd, 1.8, CFG)


def test_shape_score_prefers_a_palm_to_a_torso() -> None:
    pts, u, v, continues = _arm_and_hand(continues_at_shoulder=False)
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    loose = HandConfig(max_size_m=1.0, max_width_m=1.0)
    whole = hypotheses(pts, u, v, cl, lambda i: continues[i], (480, 640), loose, 0.0)[0]
    tip = next(h for h in hypotheses(pts, u, v, cl, lambda i: continues[i], (480, 640), CFG, 0.0) if h.reason is None)
    assert shape_score(tip, CFG) > 0.9 > shape_score(whole, CFG)


@pytest.mark.parametrize(("shirt", "skin"), [("beige", LIGHT_SKIN), ("red", DARK_SKIN)])
def test_hand_of_a_skin_coloured_shirt_is_found_without_a_skeleton(shirt: str, skin: np.ndarray) -> None:
    # The hidden set's clothing failures: hand, sleeve and torso one skin region, 0 % available before.
    ep = episode(1, shirt=shirt, sleeves="long", skin=skin, motion="reach", skeleton="lost_start")
    err, n = errors_cm(run(ep, 45))
    assert n >= 40
    assert np.isfinite(err).mean() >= 0.9 and np.nanmedian(err) < 3.0


def test_bare_forearms_give_the_hand_not_the_elbow() -> None:
    ep = episode(0, shirt="navy", sleeves="short", skin=DARK_SKIN, motion="reach", skeleton="lost_start")
    err, n = errors_cm(run(ep, 45))
    assert n >= 40
    # Where hand and forearm are one region and no tip stands out, nothing is published (a frame in 9).
    assert np.isfinite(err).mean() >= 0.85 and np.nanmax(err) < 5.0


def test_a_wooden_box_cut_by_the_border_is_never_the_hand() -> None:
    ep = episode(0, shirt="navy", sleeves="long", motion="rest", skeleton="ok")
    box = border_box(ep)
    ep.things = [box]
    centre = ep.renderer.to_camera(box.prims[0].centre)
    res = run(ep, 30)
    assert any(c.reason is not None and np.linalg.norm(np.array(c.position_m) - centre) < 0.4
               for _, _, r in res for c in r.candidates)  # it was seen, and rejected
    for _, _, r in res:
        assert r.object_m is None or np.linalg.norm(np.array(r.object_m) - centre) > 0.4


def test_every_candidate_says_why_it_is_not_the_hand() -> None:
    ep = episode(2, shirt="beige", sleeves="long", skin=LIGHT_SKIN, motion="reach")
    res = run(ep, 10)
    reasons = {c.reason for _, _, r in res for c in r.candidates if c.status == "rejected"}
    allowed = {"face", "flat", "too big", "too small", "not on an arm", "on the forearm", "new and unconfirmed"}
    assert reasons and reasons <= allowed
    assert all(0.0 <= c.score <= 1.0 for _, _, r in res for c in r.candidates)
    assert Config().hand.max_size_m < 0.25  # a whole skin region longer than a hand is split, never kept


def test_a_bare_forearm_whose_hand_is_behind_the_back_is_not_the_hand() -> None:
    """Rolled sleeves, the hand goes behind the back: what is left in view is a hand-sized stub of
    forearm. A healthy skeleton says it lies behind the wrist: no position while the hand is hidden."""
    ep = episode(4, seed=0, shirt="grey", sleeves="rolled", skin=LIGHT_SKIN, motion="behind_back")
    res = run(ep, 70)
    hidden = [r for f, t, r in res if t.hand_px == 0]
    assert len(hidden) > 10
    assert sum(r.object_m is not None for r in hidden) <= 1
    assert any(c.reason == "on the forearm" for r in hidden for c in r.candidates)


def test_the_forearm_test_spares_the_hand_and_a_collapsed_arm() -> None:
    from pipeline.skin.node import Arms

    sh, el, ha = np.array([0.2, -0.3, 1.5]), np.array([0.25, 0.0, 1.5]), np.array([0.25, 0.32, 1.45])
    arms = Arms([(sh, el, ha), (-sh, -el, -ha)], [ha, -ha])
    assert arms.on_forearm(el + 0.4 * (ha - el)) == pytest.approx(0.4)  # mid-forearm
    assert arms.on_forearm(ha + np.array([0.0, 0.02, 0.0])) is None  # the hand itself
    assert arms.on_forearm(el + 0.4 * (ha - el) + np.array([0.1, 0.0, 0.0])) is None  # beside the forearm
    collapsed = Arms([(sh, el, el + 0.01)], [])
    assert collapsed.on_forearm(el + np.array([0.0, 0.1, 0.0])) is None  # the tracker put the hand on the elbow


def test_a_piece_of_a_long_forearm_near_its_elbow_is_on_the_forearm_not_off_the_arms() -> None:
    """Near the elbow of a 32 cm forearm a piece of it lies farther than the arm gate (18 cm) from the
    hand joint; it is still that arm's forearm (a verdict that stays where it was given, since it moves
    with its hand), not "not on an arm" (a verdict that follows what moves). Off both arms it is."""
    from pipeline.skin.node import Arms, arm_verdict

    gate = HandConfig().arm_gate_m
    sh, el, ha = np.array([0.2, -0.3, 1.5]), np.array([0.25, 0.0, 1.5]), np.array([0.25, 0.32, 1.45])
    arms = Arms([(sh, el, ha), (-sh, -el, -ha)], [ha, -ha])
    near_elbow = el + 0.3 * (ha - el) + np.array([0.02, 0.0, 0.0])
    assert arms.distance(near_elbow) > gate
    got = arm_verdict(arms, near_elbow, arms.distance(near_elbow), gate)
    assert got is not None and got[0] == "on the forearm"
    away = np.array([0.7, 0.3, 1.2])
    got = arm_verdict(arms, away, arms.distance(away), gate)
    assert got is not None and got[0] == "not on an arm"
    at_hand = ha + np.array([0.0, 0.03, 0.0])
    assert arm_verdict(arms, at_hand, arms.distance(at_hand), gate) is None  # the hand itself


def _limb(length_m: float, n: int = 2000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The visible half of a limb (radius 4 cm) along +x from x = 0, 1.5 m away; image u, v."""
    rng = np.random.default_rng(2)
    x = rng.uniform(0.0, length_m, n)
    a = rng.uniform(-np.pi / 2, np.pi / 2, n)
    pts = np.stack([x, 0.04 * np.sin(a), 1.5 - 0.04 * np.cos(a)], axis=1).astype(np.float32)
    u = (525 * pts[:, 0] / pts[:, 2] + 320).astype(np.int64)
    return pts, u, (525 * pts[:, 1] / pts[:, 2] + 240).astype(np.int64)


def test_a_limb_hidden_at_one_end_is_as_long_as_seen_and_more() -> None:
    # An upper arm whose elbow goes behind a box: 17 cm seen is more than a hand can show when cut.
    pts, u, v = _limb(0.17)
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    hidden = GoesOn.of(pts[:, 0] < 0.015)

    def judged(g: GoesOn) -> list:
        return hypotheses(pts, u, v, cl, lambda i: GoesOn(g.edge[i], g.attached[i], g.offset[i]), (480, 640), CFG, 0.0)

    [arm] = judged(hidden)
    assert arm.reason == "too big" and "hidden at one end" in (arm.detail or "") and arm.cut
    [free] = judged(GoesOn.of(np.zeros(len(pts), bool)))  # the same, free at both ends: hand-sized
    assert free.reason is None
    pts, u, v = _limb(0.10)  # a fist's length behind the same box edge stays a hand
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    [fist] = hypotheses(pts, u, v, cl, lambda i: GoesOn.of(pts[i, 0] < 0.015), (480, 640), CFG, 0.0)
    assert fist.reason is None


def test_a_surface_hides_what_lies_behind_it_but_not_its_own_far_side() -> None:
    # A palm tilted steeply away from the camera: its far rim lies 6 cm behind its near part, which is
    # no occluder of it; a box 20 cm nearer beside it is.
    vv, uu = np.mgrid[100:140:2, 100:140:2]
    u, v = uu.ravel(), vv.ravel()
    z = (1.5 + 0.015 * (u - 100)).astype(np.float32)  # 6 cm between grid cells two apart
    same, hidden, _, outline = attached_points(u, v, z, BandGrid.of(u, v, z, np.ones(u.size, bool), (480, 640), 2))
    assert not hidden.any() and not same.any()
    assert outline[(u == 100) | (v == 100)].all() and not outline[(u == 120) & (v == 120)].any()
    bu, bv = np.concatenate([u, np.full(20, 142)]), np.concatenate([v, np.arange(100, 140, 2)])
    bz = np.concatenate([z, np.full(20, 1.3, np.float32)])
    _, hidden, _, _ = attached_points(u, v, z, BandGrid.of(bu, bv, bz, np.ones(bu.size, bool), (480, 640), 2))
    assert hidden[u >= 138].all() and not hidden[u < 136].any()


def test_a_hand_merged_into_a_longer_region_is_split_where_a_healthy_skeleton_puts_it() -> None:
    # A 45 cm skin-coloured sleeve and hand, going on at both ends (the shoulder, the thigh beside the
    # fingers): no free end, so no candidate; the skeleton's hand joint says where along it the hand is.
    pts, u, v = _limb(0.45, 4000)
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    ends = GoesOn.of((pts[:, 0] < 0.02) | (pts[:, 0] > 0.43))
    hyps = hypotheses(pts, u, v, cl, lambda i: GoesOn(ends.edge[i], ends.attached[i], ends.offset[i]), (480, 640),
                      CFG, 0.0)
    assert not [h for h in hyps if h.reason is None]
    joint = np.array([0.39, 0.0, 1.52])
    [split] = skeleton_splits(hyps, pts, u, v, cl, [joint], (480, 640), CFG, 0.0)
    assert split.reason is None and np.linalg.norm(split.position[:2] - joint[:2]) < 0.03
    assert split.size[0] <= CFG.length_m + 0.01
    # A joint away from any skin (the hand hidden behind the back) splits nothing.
    assert skeleton_splits(hyps, pts, u, v, cl, [np.array([0.2, 0.3, 1.5])], (480, 640), CFG, 0.0) == []


def test_a_hand_seen_end_on_in_pieces_too_small_to_keep_is_taken_where_a_healthy_skeleton_puts_it() -> None:
    # A hand pointing at the camera: its surface runs along the line of sight, so the cluster step
    # breaks it into pieces each below the cluster minimum and drops them all.
    rng = np.random.default_rng(1)
    pieces = [np.stack([rng.normal(-0.26, 0.012, 25), rng.normal(0.49, 0.012, 25), np.full(25, z)], axis=1)
              for z in (1.87, 1.95, 2.03)]
    pts = np.concatenate(pieces).astype(np.float32)
    u = (525 * pts[:, 0] / pts[:, 2] + 320).astype(np.int64)
    v = (525 * pts[:, 1] / pts[:, 2] + 240).astype(np.int64)
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    assert cl.count == 0  # every piece is too small
    joint = np.array([-0.26, 0.49, 1.97])
    [hand] = skeleton_splits([], pts, u, v, cl, [joint], (480, 640), CFG, 0.0)
    assert hand.reason is None and np.linalg.norm(hand.position - joint) < 0.05
    assert hand.region >= cl.count  # a region of its own, not one of the kept clusters
    # Control: without the skeleton's hand there, the pieces stay dropped.
    assert skeleton_splits([], pts, u, v, cl, [joint + np.array([0.3, 0.0, 0.0])], (480, 640), CFG, 0.0) == []


def test_a_hand_mostly_hidden_is_what_is_seen_of_it_where_a_healthy_skeleton_puts_it() -> None:
    # Fingers over the top edge of a box (or past the robot's arm): 5 x 1.5 cm of skin, too little
    # for a whole hand, so rejected on its own; where a healthy skeleton puts a hand, it is that hand.
    rng = np.random.default_rng(2)
    pts = np.stack([rng.uniform(0.33, 0.38, 300), rng.uniform(-0.13, -0.115, 300),
                    1.15 + rng.normal(0, 0.002, 300)], axis=1).astype(np.float32)
    u = (525 * pts[:, 0] / pts[:, 2] + 320).astype(np.int64)
    v = (525 * pts[:, 1] / pts[:, 2] + 240).astype(np.int64)
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    hyps = hypotheses(pts, u, v, cl, lambda i: np.zeros(i.size, bool), (480, 640), CFG, 0.0)
    assert [h.reason for h in hyps] == ["too small"]
    joint = np.array([0.36, -0.10, 1.16])
    robot = np.array([0.5, 0.3, 0.7])  # beside the camera, in front of the person
    shoulders = [np.array([0.2, -0.35, 1.4]), np.array([-0.2, -0.35, 1.4])]

    def split(j: np.ndarray, sh: list[np.ndarray]) -> list:
        return skeleton_splits(hyps, pts, u, v, cl, [j], (480, 640), CFG, 0.0, robot_m=robot, shoulders=sh)

    [hand] = split(joint, shoulders)
    assert hand.reason is None and "partly hidden" in (hand.detail or "")
    assert np.linalg.norm(hand.position - joint) < 0.05
    # Controls: no skeleton hand there (it is elsewhere, or the skeleton is not healthy), or the
    # sliver lies beyond the shoulders as seen from the robot (a wrist going behind the back).
    assert split(joint + np.array([0.0, 0.3, 0.0]), shoulders) == []
    [behind] = split(joint, [np.array([0.4, 0.1, 0.85]), np.array([0.1, 0.1, 0.85])])
    assert behind.reason == "too small"


def test_an_open_hand_at_the_end_of_a_forearm_is_placed_at_its_palm_not_its_middle() -> None:
    # A bare forearm along +x ending in a flat open hand (palm centred at x = 0.40, fingers out to
    # x = 0.53), seen face-on 1.5 m away: half of what is seen of the hand is fingers.
    rng = np.random.default_rng(3)
    x = rng.uniform(0.0, 0.37, 3000)
    a = rng.uniform(-np.pi / 2, np.pi / 2, 3000)
    arm = np.stack([x, 0.036 * np.sin(a), 1.5 - 0.036 * np.cos(a)], axis=1)
    hx = rng.uniform(0.35, 0.53, 2500)
    half_w = np.where(hx < 0.45, 0.043, 0.039) * np.sqrt(np.clip(1 - ((hx - np.where(hx < 0.45, 0.40, 0.485))
                                                                      / np.where(hx < 0.45, 0.052, 0.045)) ** 2, 0, 1))
    hand = np.stack([hx, rng.uniform(-1, 1, hx.size) * half_w, np.full(hx.size, 1.468)], axis=1)
    pts = np.concatenate([arm, hand]).astype(np.float32)
    u = (525 * pts[:, 0] / pts[:, 2] + 320).astype(np.int64)
    v = (525 * pts[:, 1] / pts[:, 2] + 240).astype(np.int64)
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    assert cl.count == 1
    hyps = hypotheses(pts, u, v, cl, lambda i: pts[i, 0] < 0.02, (480, 640), CFG, 0.0)
    [open_hand] = [h for h in hyps if h.reason is None]
    assert open_hand.thickness_m < OPEN_FLAT_M
    assert abs(open_hand.position[0] - 0.40) < 0.025  # the palm centre; the middle of what is seen is ~0.46
    # The same place seen as a fist (round, thick): its own middle, unchanged.
    pts_f, uf, vf, cont = _arm_and_hand()
    clf = euclidean_clusters(pts_f, 0.015, 0.03, 30, 100_000)
    [fist] = [h for h in hypotheses(pts_f, uf, vf, clf, lambda i: cont[i], (480, 640), CFG, 0.0) if h.reason is None]
    assert fist.thickness_m >= OPEN_FLAT_M
    sel = pts_f[fist.idx]
    assert np.allclose(fist.position, np.median(sel, axis=0), atol=1e-6)
    assert fist_weight(fist.thickness_m) == 1.0


def test_a_thickness_between_an_open_hand_and_a_fist_weighs_both_estimates() -> None:
    assert fist_weight(0.0) == 0.0 and fist_weight(OPEN_AT_M - OPEN_RAMP_M) == 0.0
    assert fist_weight(OPEN_AT_M) == 0.5
    assert fist_weight(OPEN_AT_M + OPEN_RAMP_M) == 1.0 and fist_weight(0.02) == 1.0
    w = [fist_weight(t) for t in np.linspace(0.0, 0.012, 25)]
    assert all(b >= a for a, b in itertools.pairwise(w))
    # The open hand's palm: a quarter of the way from the wrist end of a 16 cm strip (its body
    # towards -x), whichever way round its points come.
    p = np.stack([np.linspace(0.0, 0.16, 50), np.zeros(50), np.full(50, 1.5)], axis=1)
    for q in (p, p[::-1]):
        out = open_palm_surface(q, np.array([-0.3, 0.0, 1.5]))
        assert out is not None and abs(out[0] - 0.04) < 0.005
    assert open_palm_surface(p[:2], np.array([-0.3, 0.0, 1.5])) is None


def _tip(z_m: float, thickness_m: float) -> Hypothesis:
    """A hand candidate at the end of a forearm, with its open-hand and fist palm estimates 4 cm apart."""
    return Hypothesis(np.arange(10), np.zeros(3), z_m, np.array([0.16, 0.08, 0.01]), thickness_m, 0.02, (0, 0, 9, 9),
                      False, True, 0, open_position=np.array([0.0, 0.0, z_m]),
                      fist_position=np.array([0.0, 0.04, z_m]), excess_var_m2=thickness_m**2)


def test_the_followed_hands_open_or_fist_weight_pools_its_last_frames() -> None:
    # One frame's thickness straddles the middle of the ramp (4.5, 7.5, 4.5 mm ...): frame by frame
    # the palm centre would move 3 cm back and forth; pooled, it stays within 8 mm.
    shape = OpenOrFist()
    thick = [OPEN_AT_M + (-0.75 if i % 2 == 0 else 0.75) * OPEN_RAMP_M for i in range(12)]
    alone = [fist_weight(t) * 0.04 for t in thick]
    placed = [shape.place(i / 30, 7, _tip(2.2, t))[1] for i, t in enumerate(thick)]
    assert max(alone) - min(alone) > 0.025
    assert max(placed[OPEN_WINDOW:]) - min(placed[OPEN_WINDOW:]) < 0.008
    # A fist (thick in every frame) stays a fist; a hand that closes (clearly thick) is one at once.
    assert all(shape.place(1 + i / 30, 8, _tip(2.2, 0.012))[1] == 0.04 for i in range(5))
    closing = [shape.place(2 + i / 30, 9, _tip(2.2, 0.0 if i < 6 else 0.02))[1] for i in range(6 + OPEN_WINDOW)]
    assert closing[:6] == [0.0] * 6 and closing[6:] == [0.04] * OPEN_WINDOW
    # Another track starts afresh; frames older than the window's time do not count.
    assert shape.place(3.0, 10, _tip(2.2, 0.012))[1] == 0.04
    shape.place(4.0, 11, _tip(2.2, 0.0))
    assert shape.place(5.0, 11, _tip(2.2, 0.012))[1] == 0.04
    # Not an extremity (no two estimates): its own position stands.
    whole = _tip(1.5, 0.0)
    whole.open_position = None
    whole.position = np.array([1.0, 2.0, 3.0])
    assert shape.place(7.0, 13, whole).tolist() == [1.0, 2.0, 3.0]


def test_pooling_the_thickness_steadies_the_palm_centre_where_the_depth_is_noisy() -> None:
    # An open hand 2 mm thick, 2.2 m away, sampled with the sensor's noise (300 points a frame, as
    # the depth band gives a hand there): one frame's weight wanders, the pooled one much less.
    rng = np.random.default_rng(5)
    z = 2.2
    sigma = depth_sigma_m(z)
    shape, alone, pooled = OpenOrFist(), [], []
    for i in range(300):
        n = 300
        p = np.stack([rng.uniform(0, 0.16, n), rng.uniform(0, 0.08, n),
                      z + rng.normal(0, 0.002, n) + rng.normal(0, sigma, n)], axis=1)
        sd = principal(p)[2]
        var = float(sd[2] ** 2 - sigma**2)
        h = _tip(z, 0.0)
        h.excess_var_m2 = var
        alone.append(fist_weight(float(np.sqrt(max(var, 0.0)))))
        pooled.append(shape.place(i / 30, 1, h)[1] / 0.04)
    assert np.std(pooled) < 0.6 * np.std(alone)
    assert np.mean(pooled) < 0.35  # mostly the open estimate


def test_a_patch_whose_outline_is_a_surface_at_its_depth_is_embedded() -> None:
    n = 40
    outline = np.zeros(n, bool)
    outline[:20] = True
    attached = np.zeros(n, bool)
    g = GoesOn(np.zeros(n, bool), attached, np.zeros((n, 2), np.float32), outline)
    assert not g.embedded(np.arange(n))  # a hand in the air: nothing at its depth around it
    attached[:6] = True  # ... whose wrist goes into a sleeve: a quarter of its outline
    assert not g.embedded(np.arange(n))
    attached[:16] = True  # a shade fold of a shirt: the shirt all round it
    assert g.embedded(np.arange(n))


def test_an_elbow_whose_forearm_goes_behind_the_torso_goes_behind_and_a_fist_before_the_chest_does_not() -> None:
    # A 10 cm blob of skin 2.2 m away with a torso beside it: 20 cm nearer (the elbow of an arm bent
    # behind the back of a person leaning towards the camera), or 20 cm farther (a fist held in front
    # of the chest). The torso is skin too (a skin-coloured shirt: the same region), and still counts.
    vv, uu = np.mgrid[200:224:2, 200:224:2]
    u, v = uu.ravel(), vv.ravel()
    z = np.full(u.size, 2.2, np.float32)
    tu, tv = np.mgrid[224:260:2, 190:240:2]
    for torso_z, expected in ((2.0, True), (2.4, False)):
        bu, bv = np.concatenate([u, tu.ravel()]), np.concatenate([v, tv.ravel()])
        bz = np.concatenate([z, np.full(tu.size, torso_z, np.float32)])
        grid = BandGrid.of(bu, bv, bz, np.ones(bu.size, bool), (480, 640), 2)
        same, hidden, off, outline = attached_points(u, v, z, grid)
        g = GoesOn(hidden, same, off, outline, hidden)
        assert goes_behind(g) == expected
        assert 0.2 < hidden[outline].mean() < 0.4 if expected else not hidden.any()
    # Asked with no occlusion known, nothing goes behind.
    assert not goes_behind(GoesOn.of(np.zeros(8, bool)))


def test_the_top_of_a_box_seen_at_a_grazing_angle_is_a_sliver_and_a_hand_edge_on_is_not() -> None:
    """The camera at the height of a box's top, 1.7 m away: its top face shows as two rows of pixels
    whose far row lies 4 cm behind the near one (a surface 25 x 4 cm in 3D: every size limit passed). On the image it is
    0.7 cm across: a sliver. An open hand seen edge-on, 2.5 cm thick, is not."""
    K = 525.0
    u = np.repeat(np.arange(358, 406, 2), 2)
    v = np.tile([354, 356], 24)
    z = np.where(v == 354, 1.74, 1.70)
    top = np.stack([(u - 320) * z / K, (v - 240) * z / K, z], axis=1)
    assert image_across_m(top) < SLIVER_M
    hyp = hypotheses(top.astype(np.float32), u, v, euclidean_clusters(top.astype(np.float32), 0.01, 0.05, 10, 5000),
                     lambda idx: np.zeros(idx.size, bool), (480, 640), CFG, 0.0)
    assert [h.reason for h in hyp] == ["too small"] and "sliver" in (hyp[0].detail or "")
    rng = np.random.default_rng(2)  # the hand edge-on: 18 cm long, 2.5 cm thick across the image, 9 cm deep
    edge = np.stack([rng.uniform(-0.09, 0.09, 400), rng.uniform(-0.0125, 0.0125, 400),
                     1.7 + rng.uniform(-0.045, 0.045, 400)], axis=1)
    assert image_across_m(edge) > 2 * SLIVER_M


def test_a_patch_of_clothing_that_passes_the_colour_test_in_parts_is_patchy() -> None:
    """A fist-sized blob on a shirt at 1.2 m whose lit folds alone pass the colour test: the surface
    at its depth in its box is half skin at most (below ``COVER_MIN``). A fist in the air, the wall far
    behind its box's corners, is skin all over; so is one whose wrist goes into a sleeve across a
    corner of its box (a sleeve takes its share, the hand the rest)."""
    from pipeline.skin.hypotheses import COVER_MIN

    vv, uu = np.mgrid[180:280:2, 280:380:2]
    u, v = uu.ravel(), vv.ravel()
    blob = (u - 330) ** 2 + (v - 230) ** 2 <= 28**2
    # The shirt: one surface at 1.2 m; its lit folds (every other 8-pixel band) pass the colour test.
    z = np.full(u.size, 1.2, np.float32)
    skin = blob & ((v // 8) % 2 == 0)
    assert skin_cover(u[skin], v[skin], z[skin], u, v, z, skin) < COVER_MIN
    # The fist in the air: the band holds the wall at 3 m around it, all skin on the fist.
    z2 = np.where(blob, np.float32(1.2), np.float32(3.0))
    assert skin_cover(u[blob], v[blob], z2[blob], u, v, z2, blob) > 0.95
    # ... its wrist into a sleeve at its depth across the lower right corner of its box.
    sleeve = ~blob & (u + v > 330 + 230 + 30)
    z3 = np.where(blob | sleeve, np.float32(1.2), np.float32(3.0))
    assert COVER_MIN < skin_cover(u[blob], v[blob], z3[blob], u, v, z3, blob) < 0.95


# The Monk Skin Tone Scale (Ellis Monk, Google, 2022; CC BY 4.0: skintone.google), its ten tones
# in sRGB: a set of skin colours from outside this project, lightest to darkest.
MONK_TONES = ("f6ede4", "f3e7db", "f7ead0", "eadaba", "d7bd96", "a07e56", "825c43", "604134", "3a312a", "292420")


def test_skin_of_every_tone_lies_on_the_skin_locus_and_a_red_shirts_folds_do_not() -> None:
    """Every Monk tone, under a neutral light and one 25 % warmer or cooler, lies within half the margin
    of the skin locus; a red or dark red shirt, which the pixel colour test passes where shaded,
    lies beyond it under the neutral and the cooler light. Off it, a candidate is weaker evidence."""
    from pipeline.skin.head import chroma
    from pipeline.skin.hypotheses import LOCUS_DETAIL, LOCUS_MARGIN, beyond_locus, off_locus

    lights = (np.array([1.0, 1.0, 1.0]), np.array([1.25, 1.0, 0.75]), np.array([0.75, 1.0, 1.25]))

    def lit(rgb: np.ndarray, light: np.ndarray) -> np.ndarray:
        # Shaded from full light to a third of it: brightness varies, chromaticity does not.
        shade = np.linspace(0.35, 1.0, 50)[:, None]
        return np.clip(rgb * light * shade, 0, 255).astype(np.uint8)

    for tone in MONK_TONES:
        rgb = np.array([int(tone[i:i + 2], 16) for i in (0, 2, 4)], float)
        for light in lights:
            assert off_locus(chroma(lit(rgb, light))) < 0.5 * LOCUS_MARGIN, (tone, light)
    # Under the warmer light a red shirt lies near the band's far tip (r 0.72-0.76, where it is 0.01
    # wide), 0.026-0.029 below it: within the margin, not judged.
    for shirt in ((172, 36, 42), (112, 30, 34)):
        for light in (lights[0], lights[2]):
            assert off_locus(chroma(lit(np.array(shirt, float), light))) > LOCUS_MARGIN, (shirt, light)
    fold = lit(np.array([172.0, 36.0, 42.0]), lights[2])
    h = Hypothesis(np.arange(3), np.zeros(3), 1.0, np.zeros(3), 0.0, 0.0, (0, 0, 1, 1), False, False, 0)
    h.rg_fn = lambda: chroma(fold)
    h.locus_fn = lambda: beyond_locus(chroma(fold))
    assert h.embedded and h.detail == LOCUS_DETAIL


def test_pixels_failing_the_colour_test_on_a_fist_are_no_surface_it_goes_on_into() -> None:
    """A fist in the air at 0.85 m whose colour lies near a range limit: sensor noise makes one pixel
    in ten fail the colour test, scattered over it and its rim. Those are speckle on the skin, not a
    same-depth surface: its outline is not attached. The control: a sleeve (a solid band of non-skin
    at its depth) along one side is."""
    rng = np.random.default_rng(7)
    vv, uu = np.mgrid[200:260:2, 300:360:2]
    u, v = uu.ravel(), vv.ravel()
    inside = (u - 330) ** 2 + (v - 230) ** 2 <= 28**2
    fail = inside & (rng.random(u.size) < 0.1)
    bu, bv, bz = u[inside], v[inside], np.full(int(inside.sum()), 0.85, np.float32)
    skin = ~fail[inside]
    wv, wu = np.mgrid[180:280:2, 280:380:2]  # the wall far behind, all round
    wall = (wu - 330) ** 2 + (wv - 230) ** 2 > 28**2
    bu = np.concatenate([bu, wu[wall]])
    bv = np.concatenate([bv, wv[wall]])
    bz = np.concatenate([bz, np.full(int(wall.sum()), 3.2, np.float32)])
    skin = np.concatenate([skin, np.zeros(int(wall.sum()), bool)])
    fu, fv, fz = bu[skin & (bz < 1)], bv[skin & (bz < 1)], bz[skin & (bz < 1)]
    same, _, _, outline = attached_points(fu, fv, fz, BandGrid.of(bu, bv, bz, skin, (480, 640), 2))
    assert float(same[outline].mean()) < 0.1
    sleeve = (bu >= 350) & (bz > 3)  # the wall behind the right side is a sleeve at the fist's depth now
    bz2 = np.where(sleeve, np.float32(0.86), bz)
    same, _, _, outline = attached_points(fu, fv, fz, BandGrid.of(bu, bv, bz2, skin, (480, 640), 2))
    assert same[outline & (fu >= 352)].mean() > 0.8 and not same[outline & (fu <= 310)].any()


def test_a_band_grid_over_the_search_region_answers_as_the_whole_frames() -> None:
    """The grid is built over the searched rectangle only (nothing else is band): every answer for
    a region in it is the same as from a grid over the whole image, also at the rectangle's edge."""
    rng = np.random.default_rng(11)
    roi = (101, 37, 263, 211)  # odd corners: off the sampling grid
    vv, uu = np.mgrid[38:211:2, 102:263:2]
    bu, bv = uu.ravel(), vv.ravel()
    bz = rng.uniform(0.6, 1.4, bu.size).astype(np.float32)
    skin = rng.random(bu.size) < 0.6
    for sel in ((bu < 140) & (bv < 80), (bu > 200) & (bv > 150), skin):
        sel = sel & skin
        whole = attached_points(bu[sel], bv[sel], bz[sel], BandGrid.of(bu, bv, bz, skin, (480, 640), 2))
        local = attached_points(bu[sel], bv[sel], bz[sel], BandGrid.of(bu, bv, bz, skin, (480, 640), 2, roi))
        assert all(np.array_equal(a, b) for a, b in zip(whole, local, strict=True))


def test_a_box_seen_at_its_corner_is_two_planes_and_a_fist_is_not() -> None:
    # A 15 cm skin-coloured box turned 45 degrees: two faces, thick as a whole (the flat test cannot
    # see it), but every point on one of two planes. A fist and a curved palm are not.
    rng = np.random.default_rng(3)
    n = 1500
    s, h = rng.uniform(0.0, 0.106, n), rng.uniform(-0.075, 0.075, n)
    left = rng.random(n) < 0.5
    box = np.stack([np.where(left, -s, s), h, 1.4 + s], axis=1) + rng.normal(0, 0.002, (n, 3))
    size, _, sd = principal(box)
    assert size[1] >= 0.12 and not is_flat(size, sd, 1.4, CFG)
    assert is_box(box, 1.4)
    th, ph = rng.uniform(-np.pi / 2, np.pi / 2, (2, n))
    fist = np.stack([0.06 * np.sin(th) * np.cos(ph), 0.065 * np.sin(ph), 1.4 - 0.04 * np.cos(th) * np.cos(ph)], axis=1)
    assert not is_box(fist + rng.normal(0, 0.002, (n, 3)), 1.4)
    # ... and the whole chain: the box is "flat" (a box face), whatever its thickness.
    u = (525 * box[:, 0] / box[:, 2] + 320).astype(np.int64)
    v = (525 * box[:, 1] / box[:, 2] + 240).astype(np.int64)
    cl = euclidean_clusters(box.astype(np.float32), 0.015, 0.03, 30, 100_000)
    [hyp] = hypotheses(box.astype(np.float32), u, v, cl, lambda i: np.zeros(i.size, bool), (480, 640), CFG, 0.0)
    assert hyp.reason == "flat" and "box" in (hyp.detail or "")


def _box_from_above(rng: np.random.Generator, n: int = 3000) -> np.ndarray:
    """A 24 cm skin-coloured (wooden) box 1.3 m away, turned 45 degrees and seen from above: three
    faces (the top and two sides), every point on one of three planes."""
    a = 0.24
    face = rng.integers(0, 3, n)
    s, t = rng.uniform(0.0, a, n), rng.uniform(0.0, a, n)
    c, r2 = np.array([0.0, 0.2, 1.3]), np.sqrt(0.5)
    ex, ez = np.array([r2, 0.0, r2]), np.array([-r2, 0.0, r2])  # its two horizontal edges
    ey = np.array([0.0, 1.0, 0.0])  # image down
    corner = c - 0.5 * a * ey
    top = corner + s[:, None] * ex + t[:, None] * ez
    side1 = corner + s[:, None] * ex + t[:, None] * ey
    side2 = corner + s[:, None] * ez + t[:, None] * ey
    p = np.where((face == 0)[:, None], top, np.where((face == 1)[:, None], side1, side2))
    return (p + rng.normal(0, 0.002, p.shape)).astype(np.float32)


def _project(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return (525 * p[:, 0] / p[:, 2] + 320).astype(np.int64), (525 * p[:, 1] / p[:, 2] + 240).astype(np.int64)


def test_a_hand_hidden_behind_a_box_is_not_the_box_where_the_skeleton_puts_it() -> None:
    # Random-suite episode 1 (suite seed 4): a healthy skeleton still puts the hidden hand behind a
    # wooden box; the box's skin-coloured faces near the joint were split off as "the hand" and took
    # over from the visible one (32 frames on the box). The region is a box and the piece lies on its
    # faces: it is flat, not a hand.
    rng = np.random.default_rng(5)
    box = _box_from_above(rng)
    u, v = _project(box)
    cl = euclidean_clusters(box, 0.015, 0.03, 30, 100_000)
    assert cl.count == 1
    joint = np.array([0.0, 0.2, 1.36])  # behind the box's middle
    [split] = skeleton_splits([], box, u, v, cl, [joint], (480, 640), CFG, 0.0)
    assert split.reason == "flat" and "box" in (split.detail or "")


def test_a_box_joined_by_the_forearm_that_reaches_over_it_is_still_a_box() -> None:
    # Suite seed 4, episode 1 again, the hand resting behind the box: the forearm reaching over its far
    # edge joins the box in one skin region (a third of it), so no set of faces holds nearly all of
    # the region, and a plane across box and arm came before the third face. Faces at right angles
    # that hold most of the region make it a box, and the piece at the joint lies on them.
    rng = np.random.default_rng(5)
    box = _box_from_above(rng)
    n = 1400
    a0, a1 = np.array([0.0, 0.08, 1.47]), np.array([-0.05, -0.12, 1.40])  # from the far top edge, up and out
    t, ang = rng.uniform(0, 1, n), rng.uniform(-np.pi / 2, np.pi / 2, n)
    ax = (a1 - a0) / np.linalg.norm(a1 - a0)
    e1 = np.cross(ax, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(ax, e1)
    e2 = -e2 if e2[2] > 0 else e2  # the half of the forearm that faces the camera
    arm = a0 + t[:, None] * (a1 - a0) + 0.04 * (np.cos(ang)[:, None] * e2 + np.sin(ang)[:, None] * e1)
    pts = np.concatenate([box, (arm + rng.normal(0, 0.002, arm.shape)).astype(np.float32)])
    u, v = _project(pts)
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    assert cl.count == 1
    [split] = skeleton_splits([], pts, u, v, cl, [np.array([0.0, 0.2, 1.36])], (480, 640), CFG, 0.0)
    assert split.reason == "flat" and "box" in (split.detail or "")


def test_a_hand_on_a_box_is_still_split_off_where_the_skeleton_puts_it() -> None:
    # The same box with a fist resting on the middle of its top, one skin region: the fist stands
    # off the box's faces, so the piece at the joint is no box face.
    rng = np.random.default_rng(6)
    box = _box_from_above(rng)
    th, ph = rng.uniform(-np.pi / 2, np.pi / 2, (2, 1500))
    centre = np.array([0.0, 0.08 - 0.042, 1.45])  # on the top face (y = 0.08), over its middle
    fist = (centre + np.stack([0.05 * np.sin(th) * np.cos(ph), 0.042 * np.sin(ph), -0.04 * np.cos(th) * np.cos(ph)],
                              axis=1)).astype(np.float32)
    pts = np.concatenate([box, fist])
    u, v = _project(pts)
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    assert cl.count == 1  # one region: the colour test cannot tell the fist from the wood
    [split] = skeleton_splits([], pts, u, v, cl, [centre], (480, 640), CFG, 0.0)
    assert split.reason != "flat"
    assert np.linalg.norm(split.position - centre) < 0.05


def _arm_and_split_fist(back_m: float, at: tuple[float, float] = (0.4, 0.0), extra: Sequence[Hypothesis] = (),
                        vouch: Callable[[list[Hypothesis]], Callable[[np.ndarray], bool]] | None = None,
                        ) -> tuple[list, list]:
    """The forearm of ``_arm_and_hand`` with its fist ``back_m`` farther from the camera (a depth
    step splits them into two regions) and centred at (x, y) = ``at``: the forearm tips, and the
    whole candidates, after ``leads_into`` (with the ``extra`` candidates, and ``vouch(hyps)`` for
    its ``on_hand``)."""
    pts, u, v, continues = _arm_and_hand()
    fist = pts[:, 0] > 0.35
    pts[fist, 2] += back_m
    pts[fist, 0] += at[0] - 0.4
    pts[fist, 1] += at[1]
    u = (525 * pts[:, 0] / pts[:, 2] + 320).astype(np.int64)
    v = (525 * pts[:, 1] / pts[:, 2] + 240).astype(np.int64)
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    assert cl.count == 2
    hyps = hypotheses(pts, u, v, cl, lambda i: continues[i], (480, 640), CFG, 0.0) + list(extra)
    leads_into(hyps, pts, u, v, cl, 4, None if vouch is None else vouch(hyps))
    return ([h for h in hyps if h.extremity],
            [h for h in hyps if not h.extremity and h.reason is None and all(h is not x for x in extra)])


def test_a_forearm_that_leads_into_a_fist_beyond_its_tip_is_not_the_hand() -> None:
    # An arm pointing away from the camera: the fist's visible side lies 8 cm behind the wrist, a
    # region of its own; the forearm's tip touches it on the image and points at it.
    tips, wholes = _arm_and_split_fist(0.08)
    assert tips and all(t.reason == "leads into a hand" for t in tips)
    assert len(wholes) == 1 and wholes[0].joined == (tips[0].region,)
    # Controls: far behind the wrist (a hand of someone else, a thing behind), or beside the forearm
    # and not beyond its tip, the forearm's free end is still a hand candidate.
    for back, at in ((0.3, (0.4, 0.0)), (0.08, (0.15, 0.13))):
        tips, _ = _arm_and_split_fist(back, at)
        assert any(t.reason is None for t in tips), (back, at)


def test_a_skeleton_hand_vouches_only_for_the_candidate_nearest_it() -> None:
    # Suite seed 0 episode 87: two open hands whose fingertips touch. The fingers of one, split from
    # its palm by a depth step, lead into that palm; the tracker's joint of the other hand lies 14 cm
    # from them (within ON_HAND_M) and vouched for them as a hand, so they were kept and taken for
    # the hand nearest the robot. A joint is one hand: it vouches for the candidate nearest it.
    from pipeline.skin.node import Arms, _vouches

    other = Hypothesis(np.arange(10), np.array([0.2, -0.12, 1.47]), 1.47, np.array([0.1, 0.07, 0.03]), 0.01,
                       0.02, (0, 0, 10, 10), False, False, 9)
    arms = Arms([], [np.array([0.21, -0.10, 1.47])])  # on ``other``, 13 cm from the forearm's tip
    tips, _ = _arm_and_split_fist(0.08, extra=[other], vouch=lambda hyps: partial(_vouches, arms, hyps))
    assert tips and tips[0].reason == "leads into a hand"
    # The control: with no other candidate the joint is nearest the tip, and vouches for it (the fist
    # beyond it, 24 cm from the joint, does not take the tip's place).
    tips, _ = _arm_and_split_fist(0.08, vouch=lambda hyps: partial(_vouches, arms, hyps))
    assert tips and tips[0].reason is None


def test_a_candidate_as_wide_as_a_face_and_not_flat_is_weaker_evidence() -> None:
    from pipeline.skin.hypotheses import FACE_SIZED_DETAIL

    h = Hypothesis(np.arange(10), np.array([0.0, 0.0, 1.5]), 1.5, np.array([0.16, 0.12, 0.06]), 0.017, 0.03,
                   (0, 0, 10, 10), False, False, 0, face_sized=True)
    assert h.embedded and h.detail == FACE_SIZED_DETAIL
    fist = Hypothesis(np.arange(10), np.array([0.0, 0.0, 1.5]), 1.5, np.array([0.1, 0.08, 0.05]), 0.012, 0.02,
                      (0, 0, 10, 10), False, False, 0)
    assert not fist.embedded and fist.detail is None


def test_the_corner_of_a_box_is_no_hand_and_a_fist_reaching_from_a_board_still_is() -> None:
    """A wedge-shaped board (a 40 cm triangle) standing on a 29 x 30 cm face at right angles to it:
    its apex is palm-sized, narrow behind and too narrow to be judged flat on its own, but it lies
    on the faces of a box, both wider than a palm every way: a corner, not a hand. A forearm and
    fist reaching out from a board at its depth, all one region: one face only, and the fist stands
    off it: kept."""
    rng = np.random.default_rng(3)
    n = 6000
    x, y = rng.uniform(0.0, 0.4, n), rng.uniform(-0.146, 0.146, n)
    keep = np.abs(y) <= (0.4 - x) * np.tan(np.radians(20.0))
    wedge = np.stack([x[keep], y[keep], np.full(int(keep.sum()), 1.5)], axis=1)
    face = np.stack([np.zeros(n), rng.uniform(-0.146, 0.146, n), rng.uniform(1.5, 1.8, n)], axis=1)
    box = np.concatenate([wedge, face])
    box[:, 2] += rng.normal(0, 0.002, len(box))
    box = box.astype(np.float32)
    u = (525 * box[:, 0] / box[:, 2] + 320).astype(np.int64)
    v = (525 * box[:, 1] / box[:, 2] + 240).astype(np.int64)
    cl = euclidean_clusters(box, 0.015, 0.03, 30, 100_000)
    assert cl.count == 1
    hyps = hypotheses(box, u, v, cl, lambda i: np.zeros(i.size, bool), (480, 640), CFG, 0.0)
    apex = [h for h in hyps if h.extremity and h.position[0] > 0.25]
    assert apex and all(h.reason == "flat" and "corner" in str(h.detail) for h in apex), \
        [(h.reason, h.detail, np.round(h.position, 2)) for h in hyps]
    assert not [h for h in hyps if h.reason is None]
    pts, _, _, _ = _arm_and_hand(continues_at_shoulder=False)
    board = np.stack([rng.uniform(-0.3, 0.0, 6000), rng.uniform(-0.15, 0.15, 6000),
                      1.5 + rng.normal(0, 0.002, 6000)], axis=1).astype(np.float32)
    pts = np.concatenate([board, pts])
    u = (525 * pts[:, 0] / pts[:, 2] + 320).astype(np.int64)
    v = (525 * pts[:, 1] / pts[:, 2] + 240).astype(np.int64)
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    assert cl.count == 1
    hyps = hypotheses(pts, u, v, cl, lambda i: np.zeros(i.size, bool), (480, 640), CFG, 0.0)
    fists = [h for h in hyps if h.reason is None and h.position[0] > 0.3]
    assert fists and abs(fists[0].position[0] - 0.37) < 0.06, [(h.reason, h.detail, h.position) for h in hyps]


def _pointing_hand(back_m: float, back_len_m: float = 0.08, thick_m: float = 0.0,
                   shift_m: float = 0.0) -> tuple[list[Hypothesis], np.ndarray, np.ndarray, np.ndarray]:
    """A hand pointing at the camera, as the suite renders one reaching for the robot: the palm (a
    ``back_len_m`` x 6 cm patch at 1.22 m) and, in front of it and over it on the image, the fingers
    seen end-on, running along the line of sight from 1.17 m towards the camera; ``back_m`` moves the
    palm farther, ``shift_m`` to the left; ``thick_m`` makes the front piece that thick (a fist). A
    depth step splits them into two regions."""
    rng = np.random.default_rng(5)
    palm = np.column_stack([rng.uniform(0.0, back_len_m, 900), rng.uniform(0.0, 0.06, 900),
                            1.22 + back_m + rng.normal(0, 0.002, 900)])
    fx = rng.uniform(0.01, 0.07, 700)  # a surface slanting away along the line of sight: thin, as fingers are
    fingers = np.column_stack([fx, rng.uniform(0.0, 0.05, 700), 1.11 + (fx - 0.01) + rng.normal(0, 0.002, 700)])
    fingers[:, 2] -= rng.uniform(0.0, thick_m, 700)
    palm[:, 0] -= shift_m
    pts = np.vstack([palm, fingers]).astype(np.float32)
    u = (525 * pts[:, 0] / pts[:, 2] + 320).astype(np.int64)
    v = (525 * pts[:, 1] / pts[:, 2] + 240).astype(np.int64)
    cl = euclidean_clusters(pts, 0.015, 0.03, 30, 100_000)
    assert cl.count == 2
    free = np.zeros(pts.shape[0], dtype=bool)
    hyps = hypotheses(pts, u, v, cl, lambda i: free[i], (480, 640), CFG, 0.0)
    return hyps, pts, u, v


def test_the_fingers_of_a_hand_pointing_at_the_camera_lead_into_its_palm() -> None:
    # Suite seed 2 episode 99: an open hand reaching for the robot beside the camera broke into its
    # fingers (7 cm) and its palm (8 cm) 10 cm behind them; the fingers were followed, 10.5 cm in
    # front of the palm centre, for 37 frames.
    hyps, pts, u, v = _pointing_hand(0.0)
    assert sum(h.reason is None for h in hyps) == 2
    fingers_in_front(hyps, pts, u, v, 4, CFG.max_size_m)
    front = min(hyps, key=lambda h: h.surface_z)
    back = max(hyps, key=lambda h: h.surface_z)
    assert front.reason == "leads into a hand" and front.detail == FINGERS_DETAIL
    assert back.reason is None and back.joined == (front.region,)
    # Controls: a palm 30 cm farther is another thing behind the hand; one making more than a hand
    # with the front piece (22 cm together) is a second hand or an arm; a fist in front (as thick as
    # one) is a hand in its own right; a piece beside the front one's centroid on the image (a
    # forearm running on behind a hand) is not its palm: the front piece stands.
    for back_m, back_len, thick, shift in ((0.3, 0.08, 0.0, 0.0), (0.0, 0.22, 0.0, 0.0), (0.0, 0.08, 0.06, 0.0),
                                           (0.0, 0.08, 0.0, 0.09)):
        hyps, pts, u, v = _pointing_hand(back_m, back_len, thick, shift)
        fingers_in_front(hyps, pts, u, v, 4, CFG.max_size_m)
        assert min(hyps, key=lambda h: h.surface_z).reason is None, (back_m, back_len)
    # A healthy skeleton hand on the front piece alone keeps it.
    hyps, pts, u, v = _pointing_hand(0.0)
    front = min(hyps, key=lambda h: h.surface_z)
    fingers_in_front(hyps, pts, u, v, 4, CFG.max_size_m, lambda p: bool(np.allclose(p, front.position)))
    assert front.reason is None
