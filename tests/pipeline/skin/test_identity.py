"""Identity over time: the followed hand keeps its identity; a newcomer must earn it."""

from __future__ import annotations

import numpy as np

from pipeline.config import HandConfig
from pipeline.skin.hypotheses import Hypothesis
from pipeline.skin.identity import DENIED_DETAIL, HandIdentity

CFG = HandConfig()
ROBOT = np.array([0.5, 0.4, 0.5])
COV = np.eye(3) * 0.01**2


def hyp(p: tuple[float, float, float], region: int | None = None) -> Hypothesis:
    """A candidate at ``p``; its own skin region unless ``region`` is given."""
    r = region if region is not None else abs(hash(p)) % 10**6
    return Hypothesis(np.arange(10), np.asarray(p, float), p[2], np.array([0.1, 0.07, 0.03]), 0.01, 0.02,
                      (0, 0, 10, 10), False, False, r)


def everywhere(_: np.ndarray) -> bool:
    return True


def weak_or_not(p: tuple[float, float, float], weak: bool, region: int | None = None) -> Hypothesis:
    """A candidate at ``p`` that is weaker evidence (``Hypothesis.embedded``) or not."""
    h = hyp(p, region)
    h.embedded = weak
    return h


def following(hand: np.ndarray) -> HandIdentity:
    """An identity step that has followed a candidate at ``hand`` for three frames."""
    ident = HandIdentity()
    for k in range(3):
        ident.choose(k * 0.033, [hyp(tuple(hand))], None if k == 0 else (hand, COV), ROBOT, [], everywhere, CFG, 0.5)
    return ident


def test_no_followed_hand_needs_two_frames_or_the_skeleton() -> None:
    ident = HandIdentity()
    assert ident.choose(0.0, [hyp((0.0, 0.0, 1.5))], None, ROBOT, [], everywhere, CFG, 0.5) is None
    got = ident.choose(0.033, [hyp((0.0, 0.0, 1.5))], None, ROBOT, [], everywhere, CFG, 0.5)
    assert got is not None and got.confirmed
    fresh = HandIdentity()  # a healthy skeleton hand where the candidate is: at once
    assert fresh.choose(0.0, [hyp((0.0, 0.0, 1.5))], None, ROBOT, [np.array([0.02, 0.0, 1.5])], everywhere,
                        CFG, 0.5) is not None


def test_a_thing_coming_out_from_behind_the_border_is_acquired_once_seen_whole_long_enough() -> None:
    import dataclasses

    ident = HandIdentity()
    p = (-1.9, 0.0, 3.2)
    cut = dataclasses.replace(hyp(p, region=1), cut=True)
    assert ident.choose(0.0, [cut], None, ROBOT, [], everywhere, CFG, 0.5) is None
    # Now whole for the first frame: its size has been known for one frame only, not acquire_frames.
    assert ident.choose(0.033, [hyp(p, region=1)], None, ROBOT, [], everywhere, CFG, 0.5) is None
    got = ident.choose(0.067, [hyp(p, region=1)], None, ROBOT, [], everywhere, CFG, 0.5)
    assert got is not None and got.confirmed


def test_a_newcomer_nearer_the_robot_never_takes_over_in_one_frame() -> None:
    hand = np.array([0.0, 0.0, 1.5])
    ident = following(hand)
    other = (0.45, 0.35, 0.8)  # another person's hand, much nearer the robot
    picks, pred = [], hand
    for k in range(3, 3 + CFG.confirm_frames + 1):
        got = ident.choose(k * 0.033, [hyp(tuple(hand)), hyp(other)], (pred, COV), ROBOT, [], everywhere, CFG, 0.5)
        assert got is not None
        pred = got.position  # the node's Kalman track follows what was chosen
        picks.append(tuple(np.round(got.position, 2)))
    assert picks[0] == tuple(np.round(hand, 2))  # the first frame it shows up: the followed hand stays
    assert picks[-1] == other  # confirmed over several frames, the nearer one takes over


def test_a_one_frame_flash_is_forgotten() -> None:
    ident = HandIdentity()
    hand = np.array([0.0, 0.0, 1.5])
    for k in range(3):
        ident.choose(k * 0.033, [hyp(tuple(hand))], None if k == 0 else (hand, COV), ROBOT, [], everywhere, CFG, 0.5)
    ident.choose(0.1, [hyp(tuple(hand)), hyp((0.45, 0.35, 0.8))], (hand, COV), ROBOT, [], everywhere, CFG, 0.5)
    for k in range(4, 10):  # the flash does not come back: its tentative track decays
        got = ident.choose(k * 0.033, [hyp(tuple(hand))], (hand, COV), ROBOT, [], everywhere, CFG, 0.5)
        assert got is not None and np.allclose(got.position, hand)
    assert not ident.tentative


def test_when_the_followed_hand_is_not_seen_a_confirmed_one_waits_its_turn() -> None:
    ident = HandIdentity()
    hand, other = np.array([0.0, 0.0, 1.5]), (0.3, 0.0, 1.5)
    for k in range(5):
        ident.choose(k * 0.033, [hyp(tuple(hand)), hyp(other)], None if k == 0 else (hand, COV), ROBOT, [],
                     everywhere, CFG, 0.5)
    got = [ident.choose((5 + k) * 0.033, [hyp(other)], (hand, COV), ROBOT, [], everywhere, CFG, 0.5)
           for k in range(CFG.confirm_frames)]
    assert got[0] is None  # one frame without the followed hand is no reason to change hands
    assert got[-1] is not None and np.allclose(got[-1].position, other)


def test_a_hidden_hand_the_skeleton_still_holds_is_not_given_up_at_once() -> None:
    """The followed hand is hidden (the robot's arm passes in front of it) while a healthy skeleton
    still puts it where it was predicted: the other hand, confirmed and agreeing with the skeleton,
    waits as many searches as a new hand needs; without that skeleton hand (the hand is gone, or the
    tracker lost it) it still waits, being farther from the robot: the hand nearest the robot is not
    given away after one miss. One as near as the followed hand takes over at once."""
    hand, other = np.array([0.0, 0.0, 1.5]), np.array([-0.4, 0.3, 1.7])  # the other one farther from the robot

    def run(held: bool, other: np.ndarray = other) -> list[Hypothesis | None]:
        ident = HandIdentity()
        for k in range(5):
            ident.choose(k * 0.033, [hyp(tuple(hand)), hyp(tuple(other))], None if k == 0 else (hand, COV), ROBOT,
                         [hand, other], everywhere, CFG, 0.5)
        bones = [hand + 0.02, other] if held else [other]
        return [ident.choose((5 + k) * 0.033, [hyp(tuple(other))], (hand, COV), ROBOT, bones, everywhere, CFG, 0.5)
                for k in range(CFG.confirm_frames)]

    held = run(held=True)
    assert all(g is None for g in held[:-1])
    assert held[-1] is not None and np.allclose(held[-1].position, other)
    gone = run(held=False)
    assert all(g is None for g in gone[:-1])
    assert gone[-1] is not None and np.allclose(gone[-1].position, other)
    as_near = np.array([0.3, -0.3, 1.4])  # no farther from the robot than the followed hand
    gone = run(held=False, other=as_near)
    assert gone[0] is not None and np.allclose(gone[0].position, as_near)


def test_a_hidden_hand_gives_way_to_a_hand_nearer_the_robot() -> None:
    """Held by the skeleton, the hidden hand is still compared as if seen: a hand nearer the robot
    takes over once confirmed."""
    hand, nearer = np.array([0.0, 0.0, 1.5]), np.array([0.3, 0.3, 0.9])
    ident = HandIdentity()
    for k in range(3):
        ident.choose(k * 0.033, [hyp(tuple(hand))], None if k == 0 else (hand, COV), ROBOT, [hand], everywhere,
                     CFG, 0.5)
    got = [ident.choose((3 + k) * 0.033, [hyp(tuple(nearer))], (hand, COV), ROBOT, [hand + 0.02], everywhere, CFG,
                        0.5) for k in range(CFG.confirm_frames)]
    assert all(g is None for g in got[:-1])  # it earns the hand over several frames
    assert got[-1] is not None and np.allclose(got[-1].position, nearer)


def test_an_embedded_candidate_never_starts_a_track_on_its_own_but_keeps_one() -> None:
    def patch(p: tuple[float, float, float]) -> Hypothesis:
        return weak_or_not(p, True)  # its outline is a surface at its depth: a shirt's shade fold

    ident = HandIdentity()
    for k in range(10):  # however long it stays, persistence does not make it a hand
        assert ident.choose(0.033 * k, [patch((0.0, 0.0, 1.5))], None, ROBOT, [], everywhere, CFG, 0.5) is None
    # A healthy skeleton hand where it is vouches for it (a palm laid flat on the chest).
    got = ident.choose(0.4, [patch((0.0, 0.0, 1.5))], None, ROBOT, [np.array([0.02, 0.0, 1.5])], everywhere, CFG, 0.5)
    assert got is not None
    # The followed hand that becomes embedded (it comes to rest on the chest) goes on being followed.
    pred = (np.array([0.0, 0.0, 1.5]), COV)
    assert ident.choose(0.433, [patch((0.005, 0.0, 1.5))], pred, ROBOT, [], everywhere, CFG, 0.5) is not None
    # ... and an embedded newcomer nearer the robot never takes over from it.
    for k in range(10):
        got = ident.choose(0.466 + 0.033 * k, [patch((0.005, 0.0, 1.5)), patch((0.4, 0.35, 0.7))], pred, ROBOT, [],
                           everywhere, CFG, 0.5)
        assert got is not None and got.position[2] == 1.5


def test_a_followed_hand_patchy_for_confirm_frames_with_no_skeleton_on_it_is_let_go() -> None:
    """What was followed turns out to be skin only in parts (a shirt's shoulder, lit): patchy in as
    many searches in a row as a new hand needs to be confirmed, it is let go; a healthy skeleton
    hand on it keeps it (a hand resting on a skin-coloured shirt); skin all over again, it is
    followed again."""
    def patchy(p: tuple[float, float, float], is_patchy: bool = True) -> Hypothesis:
        h = hyp(p, region=1)
        h.patchy = is_patchy
        return h

    p = (0.0, 0.0, 1.5)
    pred = (np.asarray(p), COV)
    for bones, kept in (([], False), ([np.array([0.02, 0.0, 1.5])], True)):
        ident = HandIdentity()
        ident.choose(0.0, [hyp(p, region=1)], None, ROBOT, [], everywhere, CFG, 0.5)
        assert ident.choose(0.033, [hyp(p, region=1)], None, ROBOT, [], everywhere, CFG, 0.5) is not None
        got = [ident.choose(0.067 + 0.033 * k, [patchy(p)], pred, ROBOT, bones, everywhere, CFG, 0.5)
               for k in range(CFG.confirm_frames + 2)]
        assert all(g is not None for g in got[:CFG.confirm_frames - 1])  # a frame or two: still the hand
        assert all((g is not None) == kept for g in got[CFG.confirm_frames:])
        if not kept:
            assert ident.choose(1.0, [patchy(p, False)], pred, ROBOT, [], everywhere, CFG, 0.5) is not None


def test_an_embedded_candidate_continues_the_track_only_near_its_prediction() -> None:
    # The hand went behind the back: its prediction's uncertainty has grown (3 sigma = 30 cm). A free
    # hand 20 cm from the prediction is still that hand; the stub of an arm embedded between its
    # sleeve and the torso, 20 cm away, is not (only within the bare gate, 10 cm).
    grown = (np.array([0.0, 0.0, 1.5]), np.eye(3) * 0.1**2)
    for embedded, expected in ((False, True), (True, False)):
        ident = HandIdentity()
        ident.followed_id = 1
        h = hyp((0.0, 0.2, 1.5))
        h.embedded = embedded
        got = ident.choose(0.0, [h], grown, ROBOT, [], everywhere, CFG, 0.5)
        assert (got is not None) == expected
    near = hyp((0.0, 0.05, 1.5))
    near.embedded = True
    assert HandIdentity().choose(0.0, [near], grown, ROBOT, [], everywhere, CFG, 0.5) is not None


def test_beside_where_the_followed_hand_went_behind_a_nearer_surface_is_its_own_arm() -> None:
    """The followed hand goes out of sight where a nearer surface now covers it (behind the back):
    the elbow left in view 25 cm from it, a free end, is never taken up while the memory lasts,
    however long it is seen; without the depth image's word (no nearer surface there) it is, as any
    confirmed candidate; a hand coming back out where the hand went in, and one 60 cm off, are."""
    hand = np.array([0.0, 0.3, 2.2])
    elbow, far, back = (0.1, 0.07, 2.2), (0.6, 0.3, 2.2), (0.02, 0.32, 2.2)

    def run(covered: bool, late: tuple[float, float, float] | None = None) -> list[Hypothesis | None]:
        ident = HandIdentity()
        for k in range(5):
            ident.choose(k * 0.033, [hyp(tuple(hand)), hyp(elbow)], None if k == 0 else (hand, COV), ROBOT, [],
                         everywhere, CFG, 0.5, lambda p: covered)
        out = []
        for k in range(40):
            seen = [hyp(elbow)] + ([hyp(late)] if late is not None and k >= 30 else [])
            pred = (hand, COV) if k < 15 else None  # the track is forgotten after lost_after_s
            out.append(ident.choose((5 + k) * 0.033, seen, pred, ROBOT, [], everywhere, CFG, 0.5, lambda p: covered))
        return out

    assert all(g is None for g in run(covered=True))
    assert any(g is not None and np.allclose(g.position, elbow) for g in run(covered=False))
    for late in (back, far):
        got = run(covered=True, late=late)
        assert all(g is None for g in got[:30])
        assert any(g is not None and np.allclose(g.position, late) for g in got[30:]), late


def test_a_hand_hidden_where_predicted_does_not_stretch_its_gate() -> None:
    # Unseen for a while, the track's gate has grown to 40 cm. Where a nearer surface covers the
    # prediction, a candidate 20 cm from it is not the hand (only the bare 10 cm gate holds then);
    # where nothing covers it, it is (the hand moved fast).
    grown = (np.array([0.0, 0.0, 2.0]), np.eye(3) * 0.1**2)
    for covered, expected in ((True, False), (False, True)):
        ident = HandIdentity()
        ident.followed_id = 1
        got = ident.choose(0.0, [hyp((0.0, 0.2, 2.0))], grown, ROBOT, [], everywhere, CFG, 0.5, lambda p, c=covered: c)
        assert (got is not None) == expected


def boxed(p: tuple[float, float, float], bbox: tuple[int, int, int, int], reason: str | None = None) -> Hypothesis:
    h = hyp(p)
    h.bbox, h.reason = bbox, reason
    return h


def test_what_a_healthy_skeleton_denied_stays_no_hand_after_it_is_lost() -> None:
    """A hand-shaped box nearer the robot, "not on an arm" while the skeleton was healthy: once the
    skeleton is lost it neither takes over nor gets the track by the hand drifting past it, as long
    as it has not moved (its image box, not its centroid, which a hand passing in front moves)."""
    hand, box = np.array([0.0, 0.0, 1.5]), (0.3, 0.3, 1.0)
    box_px = (300, 300, 370, 390)

    def run(skeleton_said: bool) -> list[tuple[float, ...]]:
        ident, pred, picks = HandIdentity(), None, []
        for k in range(20):
            t = k * 0.033
            verdict = "not on an arm" if skeleton_said and k < 5 else None  # the skeleton is lost at k = 5
            jitter = (0.3, 0.3 + 0.01 * (k % 3), 1.0)  # the box's centroid wanders; its image box does not
            hyps = [boxed(tuple(hand), (100, 100, 130, 130)), boxed(jitter if k else box, box_px, verdict)]
            got = ident.choose(t, hyps, None if pred is None else (pred, COV), ROBOT, [], everywhere, CFG, 0.5)
            pred = None if got is None else got.position
            if got is not None:
                picks.append(tuple(np.round(got.position, 1)))
        return picks

    assert set(run(skeleton_said=True)) == {tuple(np.round(hand, 1))}
    # The control: with no verdict, the box nearer the robot is taken (the original's rule).
    assert (0.3, 0.3, 1.0) in run(skeleton_said=False)


def test_a_denied_candidate_that_moves_is_judged_afresh() -> None:
    ident = HandIdentity()
    first = boxed((0.3, 0.3, 1.0), (300, 300, 370, 390), "not on an arm")
    ident.choose(0.0, [first], None, ROBOT, [], everywhere, CFG, 0.5)
    moved = boxed((0.1, 0.1, 1.0), (200, 200, 270, 290))  # somewhere else now: a hand that came nearer
    ident.choose(0.033, [moved], None, ROBOT, [], everywhere, CFG, 0.5)
    got = ident.choose(0.066, [boxed((0.1, 0.1, 1.0), (200, 200, 270, 290))], None, ROBOT, [], everywhere, CFG, 0.5)
    assert got is not None


def test_another_persons_hand_the_skeleton_denied_stays_denied_while_it_moves() -> None:
    """Another person's hand, "not on an arm" of the followed person while the skeleton was healthy,
    keeps moving once the skeleton is lost: seen in every search, never more than a tentative
    track's gate from where it was, it is still the same hand and never takes over (the followed
    hand has gone out of sight). The control: the same hand with no verdict does."""
    hand = np.array([0.0, 0.0, 1.5])

    details: list[str | None] = []

    def run(skeleton_said: bool) -> list[tuple[float, ...]]:
        ident, pred, picks = HandIdentity(), None, []
        for k in range(24):
            t = k * 0.033
            other = (0.45 - 0.02 * k, 0.35, 0.8)  # waving towards the followed hand, 2 cm per frame
            # Its image box moves with it, by more than half its width per frame: the verdict is not
            # held by the box overlapping the last one, only by following the hand.
            box = (400 - 16 * k, 300, 430 - 16 * k, 330)
            verdict = "not on an arm" if skeleton_said and k < 5 else None  # the skeleton is lost at k = 5
            hyps = [boxed(other, box, verdict)] + ([boxed(tuple(hand), (100, 100, 130, 130))] if k < 8 else [])
            got = ident.choose(t, hyps, None if pred is None else (pred, COV), ROBOT, [], everywhere, CFG, 0.5)
            details.append(hyps[0].detail)
            if got is not None:
                pred = got.position
                picks.append(tuple(np.round(got.position, 2)))
        return picks

    assert set(run(skeleton_said=True)) == {tuple(np.round(hand, 2))}
    assert details[-1] == DENIED_DETAIL  # the status page says why it is still no hand
    assert any(p != tuple(np.round(hand, 2)) for p in run(skeleton_said=False))


def test_another_part_of_the_followed_hands_own_region_never_takes_over() -> None:
    """The elbow of a bare arm (a tip of the same skin region as the followed hand) is nearer the
    robot; it is the same limb, seen, not the other hand coming nearer."""
    ident = HandIdentity()
    hand, elbow = (0.0, 0.0, 1.5), (0.1, 0.15, 1.3)
    pred = np.asarray(hand)
    for k in range(3 + CFG.confirm_frames + 2):
        hyps = [hyp(hand, region=7)] + ([hyp(elbow, region=7)] if k >= 3 else [])
        got = ident.choose(k * 0.033, hyps, None if k < 2 else (pred, COV), ROBOT, [], everywhere, CFG, 0.5)
        if k == 0:
            continue  # acquired on the second frame
        assert got is not None and np.allclose(got.position, hand)
        pred = got.position
    # The control: the same candidate in a region of its own (the other hand) does take over.
    other = HandIdentity()
    pred, picks = np.asarray(hand), []
    for k in range(3 + CFG.confirm_frames + 2):
        hyps = [hyp(hand, region=7)] + ([hyp(elbow, region=8)] if k >= 3 else [])
        got = other.choose(k * 0.033, hyps, None if k < 2 else (pred, COV), ROBOT, [], everywhere, CFG, 0.5)
        if got is not None:
            pred = got.position
            picks.append(tuple(got.position))
    assert picks[-1] == elbow


def test_two_hands_touching_in_one_region_are_two_hands_where_the_skeleton_puts_one_on_each() -> None:
    """Two open hands whose fingertips touch are one skin region; following the one farther from the
    robot, the nearer one is no elbow of its limb when a healthy skeleton puts a hand joint on each
    (and neither on both): it takes over as any other nearer hand does. Without the skeleton, or with
    one joint on both, the one-region rule stands."""
    far, near = (-0.16, 0.0, 0.98), (0.0, 0.0, 0.98)
    robot = np.array([0.03, 0.12, 0.72])  # nearer to ``near`` by 6 cm

    def run(skeleton: list[np.ndarray]) -> tuple[float, ...]:
        ident = HandIdentity()
        pred, last = np.asarray(far), far
        for k in range(3 + CFG.confirm_frames + 2):
            hyps = [hyp(far, region=3)] + ([hyp(near, region=3)] if k >= 3 else [])
            got = ident.choose(k * 0.033, hyps, None if k < 2 else (pred, COV), robot,
                               skeleton if k >= 3 else [], everywhere, CFG, 0.5)
            if got is not None:
                pred, last = got.position, tuple(got.position)
        return last

    assert run([np.array([-0.17, 0.0, 1.0]), np.array([0.01, 0.0, 1.0])]) == near
    assert run([]) == far
    assert run([np.array([-0.08, 0.0, 1.0])]) == far  # one joint between them agrees with both


def test_a_piece_of_a_limb_seen_whole_is_no_hand_until_it_moves_out() -> None:
    """The followed hand goes behind the back; the arm it hung from was seen whole a frame before,
    its hand end out of sight (``Hypothesis.limb``). The stub of that arm left in view, inside the
    limb's image box at its depth, neither continues the track nor starts one; a hand that comes out
    of the box, or one a healthy skeleton hand agrees with, is a hand again."""
    hand = np.array([0.3, 0.9, 2.3])
    limb_px, stub = (364, 360, 396, 396), (0.27, 0.62, 2.44)

    def run(with_limb: bool, skeleton: list[np.ndarray] | None = None) -> list[tuple[float, ...] | None]:
        ident, pred, picks = HandIdentity(), None, []
        for k in range(30):
            hyps: list[Hypothesis] = []
            if k < 5:
                hyps.append(boxed(tuple(hand), (380, 430, 400, 450)))
            elif k == 5 and with_limb:
                arm = boxed((0.28, 0.69, 2.46), limb_px, "too big")
                arm.limb = True
                hyps.append(arm)
            elif k > 5:
                hyps.append(boxed(stub, (368, 376, 384, 388)))
            got = ident.choose(k * 0.033, hyps, None if pred is None else (pred, np.eye(3) * 0.04**2), ROBOT,
                               skeleton or [], everywhere, CFG, 0.5)
            pred = None if got is None else got.position
            picks.append(None if got is None else tuple(np.round(got.position, 2)))
        return picks

    assert stub not in run(with_limb=True)
    assert stub in run(with_limb=False)  # the control: without the verdict the stub is taken
    assert stub in run(with_limb=True, skeleton=[np.asarray(stub)])  # the skeleton vouches for it
    # Out of the box (a hand brought back from behind the back), it is judged afresh.
    ident = HandIdentity()
    arm = boxed((0.28, 0.69, 2.46), limb_px, "too big")
    arm.limb = True
    ident.choose(0.0, [arm], None, ROBOT, [], everywhere, CFG, 0.5)
    out = [ident.choose(0.033 * k, [boxed((0.4, 0.6, 2.4), (420, 360, 440, 380))], None, ROBOT, [], everywhere,
                        CFG, 0.5) for k in (1, 2)]
    assert out[-1] is not None


def _published_behind_the_back(seed: int, index: int) -> list[bool]:
    """Random-suite episode ``index`` of ``seed`` (hands behind the back, no skeleton from the start),
    run whole: for each frame with no hand in view, whether a position was published."""
    from pipeline.sources.episodes import Episode
    from tests.pipeline.scenes import run

    ep = Episode(seed, index)
    assert ep.skeleton_mode == "lost_start" and ep.conditions["motion"] == "behind_back"
    return [res.object_m is not None for _, truth, res in run(ep, 90) if truth.hand_px == 0]


def test_the_arm_left_in_view_is_not_the_hand_that_went_behind_the_back() -> None:
    # Random-suite episode 168 (suite seed 0): crouching, 2.4 m away, short sleeves, the skeleton lost
    # from the start; the followed hand goes behind the back at frame 28 and comes back at 86. The
    # bare upper arm left in view below the sleeve used to carry the track on for all 58 frames.
    hidden = _published_behind_the_back(0, 168)
    assert len(hidden) >= 50 and sum(hidden) <= 3, sum(hidden)


def test_the_elbows_left_in_view_are_not_the_hands_that_went_behind_the_back() -> None:
    # Random-suite episode 63 (suite seed 0): leaning towards the camera, dark skin, a tan shirt with
    # short sleeves, a second person behind, the skeleton lost from the start. Both hands go behind
    # the back at frame 14 and come back at 78; the torso then covers where the followed hand is
    # predicted. The elbow of the arm it went with, 25 cm away, a free end of skin, carried the track
    # for 45 of the 58 frames with no hand in view. With the hidden hand's place held (identity.Hidden)
    # and what goes on behind the torso weaker evidence (hypotheses.goes_behind): 6.
    hidden = _published_behind_the_back(0, 63)
    assert len(hidden) >= 55 and sum(hidden) <= 12, sum(hidden)


def test_a_candidate_earns_the_hand_only_by_frames_in_a_row_as_strong_evidence() -> None:
    # A shade fold of a skin-coloured shirt whose outline flickers between a patch on the torso
    # (embedded) and a free-looking stub: seen in every frame but strong evidence in every other one
    # only, it never earns the hand by persistence; seen strong twice in a row, it does.
    def seen(weak: bool) -> Hypothesis:
        return weak_or_not((0.0, 0.0, 1.5), weak, region=1)

    ident = HandIdentity()
    for k in range(10):
        assert ident.choose(0.033 * k, [seen(k % 2 == 1)], None, ROBOT, [], everywhere, CFG, 0.5) is None
    assert ident.choose(0.33, [seen(False)], None, ROBOT, [], everywhere, CFG, 0.5) is None
    got = ident.choose(0.363, [seen(False)], None, ROBOT, [], everywhere, CFG, 0.5)
    assert got is not None and got.confirmed


def test_a_newcomer_weak_in_every_other_frame_never_takes_over() -> None:
    hand = np.array([0.0, 0.0, 1.5])
    ident = following(hand)
    other = (0.45, 0.35, 0.8)  # nearer the robot, but weak evidence in every other frame
    for k in range(3, 15):
        got = ident.choose(k * 0.033, [hyp(tuple(hand)), weak_or_not(other, k % 2 == 0)], (hand, COV), ROBOT, [],
                           everywhere, CFG, 0.5)
        assert got is not None and got.position[2] == 1.5
    picks = [ident.choose(k * 0.033, [hyp(tuple(hand)), weak_or_not(other, False)], (hand, COV), ROBOT, [],
                          everywhere, CFG, 0.5) for k in range(15, 15 + CFG.confirm_frames)]
    assert all(p is not None for p in picks)
    assert [p.position[2] for p in picks if p is not None] == [1.5] * (CFG.confirm_frames - 1) + [0.8]


def test_a_shirts_fold_is_not_the_hands_that_are_behind_the_back_from_the_first_frame() -> None:
    # Random-suite episode 50 (suite seed 1): a khaki shirt with short sleeves, both hands behind the
    # back from the first frame to frame 41 and again from frame 70, no skeleton ever. A shade fold of
    # the shirt on the chest, flickering between a patch and a stub that goes on behind the arm, was
    # taken up in frame 9 (seen for two frames, the second strong) and published in 23 of the 61
    # frames with no hand in view. Taken up only after two strong frames in a row: 1.
    hidden = _published_behind_the_back(1, 50)
    assert len(hidden) >= 35 and sum(hidden) <= 3, sum(hidden)


def test_a_hand_the_skeleton_holds_in_sight_is_not_given_to_the_farther_hand() -> None:
    """The followed hand is not found by the skin (most of it behind a box) while a healthy skeleton
    puts it where it was predicted and the image shows it there (``shown``): the farther hand, confirmed,
    never takes over however many frames the skin misses it; where the image does not show it (hidden
    in depth, no skin there) it waits its turn as before. A confirmed candidate at that skeleton hand
    is the followed hand, found again: taken at once."""
    hand, other = np.array([0.0, 0.0, 1.5]), np.array([-0.4, 0.3, 1.7])  # the other one farther from the robot

    def run(shown: bool, seen: tuple[np.ndarray, ...] = ()) -> list[Hypothesis | None]:
        ident = HandIdentity()
        for k in range(5):
            ident.choose(k * 0.033, [hyp(tuple(hand)), hyp(tuple(other))], None if k == 0 else (hand, COV), ROBOT,
                         [hand, other], everywhere, CFG, 0.5)
        bones = [hand + 0.02, other]
        return [ident.choose((5 + k) * 0.033, [hyp(tuple(other))] + [weak_or_not(tuple(s), True) for s in seen],
                             (hand, COV),
                             ROBOT, bones, everywhere, CFG, 0.5, shown=lambda _p: shown)
                for k in range(3 * CFG.confirm_frames)]

    assert all(g is None for g in run(shown=True))
    gone = run(shown=False)
    assert all(g is None for g in gone[:CFG.confirm_frames - 1])
    assert gone[CFG.confirm_frames - 1] is not None and np.allclose(gone[CFG.confirm_frames - 1].position, other)
    # Found again as weaker evidence (embedded) beyond the gate round the prediction, but where the
    # skeleton puts the hand: once the skeleton has confirmed it, it is the followed hand.
    again = hand + np.array([0.02, 0.11, 0.02])
    back = run(shown=True, seen=(again,))
    got = [g for g in back if g is not None]
    assert got and all(np.allclose(g.position, again) for g in got)


def test_a_nearer_candidate_no_skeleton_hand_agrees_with_never_takes_over_from_one_it_does() -> None:
    """A healthy skeleton puts a hand on the followed candidate and none on a nearer one (the
    forearm of the other arm reaching past it): the nearer one does not take over, however long it
    is seen; the other hand, where the skeleton puts its other hand joint, does once confirmed. With
    one arm's hand joint not believable (on its elbow: the tracker's elbow-as-hand fault), the
    skeleton cannot say where that arm's hand is, and the nearer one takes over as before."""
    hand, forearm, other_hand = (0.0, 0.0, 1.0), (0.1, 0.1, 0.85), (0.2, 0.15, 0.8)  # nearer the robot in turn

    def run(newcomer: tuple[float, float, float], both: bool = True) -> tuple[float, ...]:
        ident, pred, last = HandIdentity(), np.asarray(hand), hand
        bones = [np.asarray(hand) + 0.01] + ([np.asarray(other_hand) + 0.01] if both else [])
        for k in range(3 + 3 * CFG.confirm_frames):
            hyps = [hyp(hand, region=1)] + ([hyp(newcomer, region=2)] if k >= 3 else [])
            got = ident.choose(k * 0.033, hyps, None if k < 2 else (pred, COV), ROBOT, bones, everywhere, CFG, 0.5)
            if got is not None:
                pred, last = got.position, tuple(got.position)
        return last

    assert run(forearm) == hand
    assert run(other_hand) == other_hand
    assert run(forearm, both=False) == forearm



def tip(p: tuple[float, float, float], region: int, width_behind_m: float) -> Hypothesis:
    """A tip of skin region ``region`` with ``width_behind_m`` of it just behind the tip."""
    h = hyp(p, region)
    h.extremity, h.width_behind_m = True, width_behind_m
    return h


def test_of_a_regions_tips_only_the_one_narrowest_behind_is_taken_up() -> None:
    """A bare forearm is one skin region with two ends: the hand, with the wrist behind it (5 cm),
    and the elbow, the upper arm or a sleeve behind it (10 cm). With no followed hand, the elbow is
    nearer the robot but the hand is taken up, and the elbow stays a wider end while its width is
    within the grid's resolution of the hand's (a noisy frame), until seen as the narrow end. A tip
    a healthy skeleton hand agrees with, or one with nothing measured behind it, is never held back,
    and tips of different regions are not compared."""
    from pipeline.skin.identity import WIDER_END_DETAIL, WIDTH_RESOLUTION_M, end_verdicts

    hand, elbow = (0.0, 0.0, 1.5), (0.1, 0.15, 1.3)
    assert np.linalg.norm(np.subtract(elbow, ROBOT)) < np.linalg.norm(np.subtract(hand, ROBOT))
    ident = HandIdentity()
    pred = None
    for k, elbow_w in enumerate([0.10, 0.10, 0.06, 0.06, 0.06, 0.06]):
        hyps = [tip(hand, 7, 0.05), tip(elbow, 7, elbow_w)]
        got = ident.choose(k * 0.033, hyps, pred, ROBOT, [], everywhere, CFG, 0.5)
        if k == 0:
            assert got is None
            continue
        assert got is not None and np.allclose(got.position, hand)
        assert hyps[1].detail == WIDER_END_DETAIL and not hyps[1].confirmed
        pred = (got.position, COV)
    # Seen as the narrow end (the hand's end now wider by more than the resolution), or as a region of
    # its own (no end of anything), it is no longer held back.
    hyps = [tip(hand, 7, 0.05 + 2 * WIDTH_RESOLUTION_M), tip(elbow, 7, 0.05)]
    ident.choose(0.3, hyps, pred, ROBOT, [], everywhere, CFG, 0.5)
    assert hyps[1].detail is None
    ident.choose(0.333, [tip(hand, 7, 0.05), tip(elbow, 7, 0.10)], pred, ROBOT, [], everywhere, CFG, 0.5)
    hyps = [tip(hand, 7, 0.05), hyp(elbow, 9)]
    ident.choose(0.367, hyps, pred, ROBOT, [], everywhere, CFG, 0.5)
    assert hyps[1].detail is None
    # The verdicts, and their controls.
    a, b = tip(hand, 7, 0.05), tip(elbow, 7, 0.10)
    assert end_verdicts([a, b], []) == {id(a): False, id(b): True}
    assert end_verdicts([a, b], [np.asarray(elbow)]) == {id(a): False}  # the skeleton's hand is there
    assert end_verdicts([tip(hand, 7, 0.05), tip(elbow, 8, 0.10)], []) == {}  # two regions
    assert end_verdicts([tip(hand, 7, 0.05), tip(elbow, 7, 0.07)], []) == {}  # within the resolution
    assert end_verdicts([tip(hand, 7, 0.0), tip(elbow, 7, 0.10)], []) == {}  # nothing measured
    assert end_verdicts([hyp(hand, 7), tip(elbow, 7, 0.10)], []) == {}  # a whole candidate: no tip
    # Without widths (the code before the rule), the elbow nearer the robot is taken up.
    plain = HandIdentity()
    for k in range(2):
        got = plain.choose(k * 0.033, [hyp(hand, 7), hyp(elbow, 7)], None, ROBOT, [], everywhere, CFG, 0.5)
    assert got is not None and np.allclose(got.position, elbow)
