from __future__ import annotations

import numpy as np
import pytest

from pipeline.config import Config, apply_patch
from pipeline.messages import Joints, SkinResult
from pipeline.select import SelectorNode, prox, skeleton_hand

LEFT, RIGHT = 5, 8


def joints(seq: int = 0, stamp: float = 0.0, left=(0.3, 0.1, 1.2), right=(-0.3, 0.3, 1.6)) -> Joints:
    p = np.full((15, 3), np.nan)
    p[0] = (0.0, -0.4, 1.8)
    if left is not None:
        p[LEFT] = left
    if right is not None:
        p[RIGHT] = right
    return Joints(seq, stamp, p)


@pytest.mark.parametrize(("offset_m", "expected"), [(0.0, "skeleton"), (0.099, "skeleton"), (0.101, "skin"),
                                                    (0.5, "skin")])
def test_prox_switches_at_10cm(offset_m: float, expected: str) -> None:
    skel = (0.3, 0.1, 1.2)
    skin = (0.3 + offset_m, 0.1, 1.2)
    pos, src = prox(skin, skel, 0.10)
    assert src == expected
    assert pos == (skin if expected == "skin" else skel)


def test_prox_with_one_side_missing() -> None:
    assert prox(None, (1.0, 0.0, 0.0), 0.1) == ((1.0, 0.0, 0.0), "skeleton")
    assert prox((1.0, 0.0, 0.0), None, 0.1) == ((1.0, 0.0, 0.0), "skin")
    assert prox(None, None, 0.1) == (None, None)


def test_skeleton_hand_nearest_the_robot_or_fixed_side() -> None:
    j = joints()
    robot = (0.5, 0.46, 0.49)
    assert skeleton_hand(j, "nearest", robot) == (0.3, 0.1, 1.2)
    assert skeleton_hand(j, "right", robot) == (-0.3, 0.3, 1.6)
    # Mirrored tracker: the hand nearest the robot is reported as right, "nearest" still finds it.
    mirrored = joints(left=(-0.3, 0.3, 1.6), right=(0.3, 0.1, 1.2))
    assert skeleton_hand(mirrored, "nearest", robot) == (0.3, 0.1, 1.2)
    assert skeleton_hand(joints(left=None), "left", robot) is None
    assert skeleton_hand(None, "nearest", robot) is None


def skin(seq: int, stamp: float, pos=(0.3, 0.1, 1.2), reason: str = "no skin") -> SkinResult:
    return SkinResult(seq, stamp, pos, reason=None if pos else reason)


def test_selector_counts_and_uses_skin_when_the_skeleton_is_wrong() -> None:
    cfg = Config()
    node = SelectorNode()
    elbow_as_hand = joints(left=(0.3, 0.1, 1.45))  # 25 cm behind the real hand
    p = node.process(cfg, skin(0, 0.0), elbow_as_hand)
    assert (p.source, p.position_m, p.state) == ("skin", (0.3, 0.1, 1.2), "tracking")
    p = node.process(cfg, skin(1, 0.033), joints(stamp=0.033, left=(0.31, 0.1, 1.21)))
    assert p.source == "skeleton"
    assert node.selected == {"skin": 1, "skeleton": 1, "fused": 0}
    assert node.skin_only == 0  # a skeleton hand was there both times, wrong the first time


def test_positions_with_no_skeleton_hand_are_counted_as_skin_only() -> None:
    node = SelectorNode()
    p = node.process(Config(), skin(10, 1.0), joints(stamp=0.5, left=(0.31, 0.1, 1.2)))  # stale
    assert p.source == "skin" and p.skeleton_m is None and node.skin_only == 1
    node.process(Config(), skin(11, 1.033), joints(stamp=1.033, left=(0.31, 0.1, 1.2)))
    assert node.skin_only == 1 and node.selected["skeleton"] == 1


def test_stale_skeleton_counts_as_absent() -> None:
    p = SelectorNode().process(Config(), skin(10, 1.0), joints(stamp=0.5, left=(0.31, 0.1, 1.2)))
    assert p.source == "skin"


def test_error_and_wait_without_skin() -> None:
    cfg = apply_patch(Config(), {"health": {"wait_timeout_s": 0.5}})
    node = SelectorNode()
    node.process(cfg, skin(0, 0.0), joints())
    # Shortly after: the skeleton hand is used only while it agrees with the last skin hand.
    p = node.process(cfg, skin(1, 0.1, None), joints(stamp=0.1, left=(0.31, 0.1, 1.2)))
    assert (p.state, p.source) == ("tracking", "skeleton")
    p = node.process(cfg, skin(2, 0.2, None), joints(stamp=0.2, left=(0.6, 0.1, 1.2)))
    assert (p.state, p.position_m) == ("tracking", None)
    # Past the timeout: waiting, no position at all, the skin branch's reason, however good the skeleton.
    p = node.process(cfg, skin(3, 0.7, None, "no skin cluster in depth range"), joints(stamp=0.7))
    assert (p.state, p.position_m, p.source) == ("waiting", None, None)
    assert p.reason == "no skin cluster in depth range"
    assert node.waiting_reason == p.reason
    # And it resumes by itself.
    p = node.process(cfg, skin(4, 0.8), joints(stamp=0.8))
    assert p.state == "tracking" and p.position_m is not None and node.waiting_reason is None


def test_a_skeleton_hand_the_depth_image_shows_hidden_is_not_published() -> None:
    # The hand went behind the back: the tracker still puts it 5 cm from the last skin hand, but
    # the skin branch saw a nearer surface over it (SkinResult.hidden_hands_m).
    import dataclasses

    cfg = apply_patch(Config(), {"health": {"wait_timeout_s": 0.5}})
    node = SelectorNode()
    node.process(cfg, skin(0, 0.0), joints())
    behind = (0.33, 0.1, 1.24)
    p = node.process(cfg, dataclasses.replace(skin(1, 0.1, None), hidden_hands_m=(behind,)),
                     joints(stamp=0.1, left=behind))
    assert (p.state, p.position_m, p.source) == ("tracking", None, None)
    assert "not seen" in str(p.reason)
    # The other hand hidden says nothing about this one.
    p = node.process(cfg, dataclasses.replace(skin(2, 0.2, None), hidden_hands_m=((-0.3, 0.3, 1.6),)),
                     joints(stamp=0.2, left=behind))
    assert p.source == "skeleton" and p.position_m is not None


def test_never_any_skin_is_waiting_from_the_start() -> None:
    p = SelectorNode().process(Config(), skin(0, 0.0, None, "no depth reading"), joints())
    assert p.state == "waiting" and p.position_m is None


def test_fusion_window_rejects_an_outlier() -> None:
    from pipeline.select import fuse

    window = [(0.30, 0.1, 1.2), (0.31, 0.1, 1.21), (0.29, 0.11, 1.2), (0.30, 0.1, 1.45)]  # last: elbow
    fused = fuse(window, 0.08)
    assert fused is not None
    assert np.allclose(fused, np.mean(window[:3], axis=0))
    assert fuse([], 0.08) is None


def test_fusion_selector_publishes_fused_and_can_be_switched() -> None:
    cfg = apply_patch(Config(), {"selector": {"mode": "fusion", "fusion": {"window": 6, "outlier_m": 0.08}}})
    node = SelectorNode()
    for i in range(3):
        p = node.process(cfg, skin(i, i / 30, (0.30 + 0.002 * i, 0.1, 1.2)),
                         joints(stamp=i / 30, left=(0.305 + 0.001 * i, 0.1, 1.21)))
    assert p.source == "fused"
    p = node.process(cfg, skin(3, 0.1, (0.306, 0.1, 1.2)), joints(stamp=0.1, left=(0.30, 0.1, 1.45)))  # elbow
    assert p.source == "fused"
    assert p.position_m is not None and abs(p.position_m[2] - 1.205) < 0.01  # the elbow was rejected
    p = node.process(Config(), skin(4, 4 / 30), joints(stamp=4 / 30, left=(0.30, 0.1, 1.45)))
    assert p.source == "skin"  # back to prox at run time


def test_frozen_skeleton_hand_counts_as_absent() -> None:
    cfg = Config()
    node = SelectorNode()
    frozen = (0.35, 0.1, 1.25)  # 5 cm off, within the 10 cm switch distance, but repeated exactly
    sources = [node.process(cfg, skin(i, i / 30), joints(stamp=i / 30, left=frozen)).source for i in range(5)]
    assert sources[:2] == ["skeleton", "skeleton"]
    assert sources[2:] == ["skin", "skin", "skin"]  # from the third identical frame on
    moving = node.process(cfg, skin(5, 5 / 30), joints(stamp=5 / 30, left=(0.31, 0.1, 1.2)))
    assert moving.source == "skeleton"


def test_covariance_comes_with_the_pose() -> None:
    cov = tuple(float(x) for x in (np.eye(3) * 1e-4).ravel())
    res = SkinResult(0, 0.0, (0.3, 0.1, 1.2), covariance_m2=cov)
    p = SelectorNode().process(Config(), res, None)
    assert p.source == "skin" and p.covariance_m2 == cov
    p = SelectorNode().process(Config(), res, joints(left=(0.3, 0.1, 1.21)))
    assert p.source == "skeleton" and p.covariance_m2 is not None and p.covariance_m2[0] > 0


def test_joint_jitter_measures_the_trackers_noise_not_the_hands_motion() -> None:
    from pipeline.select import JITTER_WINDOW, JointJitter

    rng = np.random.default_rng(0)
    for sigma in (0.006, 0.03):
        jit = JointJitter()
        out: dict[int, float] = {}
        for i in range(JITTER_WINDOW + 2):
            hand = np.array([0.3 + 0.02 * i, 0.1, 1.2 - 0.01 * i])  # a reach at 0.7 m/s
            out = jit.update(joints(i, i / 30, left=tuple(hand + rng.normal(0, sigma, 3)), right=None))
        assert out[LEFT] == pytest.approx(sigma, rel=0.5)
        assert RIGHT not in out  # never seen: not measured
    # The same message twice is one sample; a missing skeleton forgets the window.
    jit = JointJitter()
    assert all(jit.update(joints(0, 0.0)) == {} for _ in range(JITTER_WINDOW + 3))
    for i in range(JITTER_WINDOW + 2):
        jit.update(joints(i, i / 30))
    assert LEFT in jit.update(joints(99, 99.0)) and jit.update(None) == {}


def test_joint_jitter_is_measured_from_a_few_frames_on() -> None:
    """The tracker's noise shows within a few frames: a noisy skeleton is not trusted for the half
    second a full window takes (suite seed 0: most of the noisy tracker's harm was in those frames)."""
    from pipeline.select import JITTER_MIN, JointJitter

    rng = np.random.default_rng(3)
    for sigma in (0.006, 0.03):
        jit = JointJitter()
        for i in range(JITTER_MIN + 2):
            out = jit.update(joints(i, i / 30, left=tuple(np.array([0.3, 0.1, 1.2]) + rng.normal(0, sigma, 3)),
                                    right=None))
            assert (LEFT in out) == (i == JITTER_MIN + 1)  # three second differences need five frames
        assert (out[LEFT] > 0.015) == (sigma > 0.015)


def test_a_skeleton_hand_that_jitters_does_not_replace_the_skin_hand_it_agrees_with() -> None:
    rng = np.random.default_rng(2)
    cfg = Config()
    from pipeline.select import JITTER_MIN

    for sigma, expected in ((0.03, "skin"), (0.004, "skeleton")):
        node = SelectorNode()
        for i in range(25):
            noisy = tuple(np.array([0.3, 0.1, 1.2]) + rng.normal(0, sigma, 3).clip(-0.05, 0.05))
            p = node.process(cfg, skin(i, i / 30), joints(i, i / 30, left=noisy))
            if i <= JITTER_MIN:  # not measured yet: the original 10 cm rule
                assert p.source == "skeleton"
            else:
                assert p.source == expected, i
        if expected == "skin":
            assert p.position_m == (0.3, 0.1, 1.2) and p.skeleton_m is not None  # still shown
    # Off (0): the original rule, whatever the jitter.
    node = SelectorNode()
    off = apply_patch(cfg, {"selector": {"skeleton_jitter_m": 0.0}})
    for i in range(25):
        noisy = tuple(np.array([0.3, 0.1, 1.2]) + rng.normal(0, 0.03, 3).clip(-0.05, 0.05))
        p = node.process(off, skin(i, i / 30), joints(i, i / 30, left=noisy))
    assert p.source == "skeleton"


def test_the_skin_hand_is_not_published_where_a_healthy_skeleton_offers_the_other_hand() -> None:
    """The skin follows the resting hand (the skeleton agrees with it), while the skeleton's other
    hand reaches 30 cm nearer the robot where the skin finds no hand (behind a box): publishing the
    resting hand would send the robot to the wrong hand, so no position, and the reason. Where the
    other hand is not nearer by more than the switch distance, frozen, or jittering, nothing changes."""
    cfg = Config()
    robot = cfg.robot.camera_position_m
    rest = (0.3, 0.1, 1.2)
    d_rest = float(np.linalg.norm(np.subtract(rest, robot)))
    towards = np.subtract(robot, rest) / d_rest
    reach = tuple(float(v) for v in np.add(rest, 0.3 * towards) + np.array([0.15, 0.0, 0.0]))
    assert float(np.linalg.norm(np.subtract(reach, robot))) < d_rest - 0.1
    p = SelectorNode().process(cfg, skin(0, 0.0, rest), joints(left=rest, right=reach))
    assert p.position_m is None and p.state == "tracking" and "nearer the robot" in str(p.reason)
    assert p.skeleton_m == rest  # the skeleton hand of the skin hand's arm, as before
    # The skin branch sees nothing of that hand (hidden in depth, outside the image, no skin at it):
    # the tracker's word alone is no hand offered, and the skin hand stands.
    import dataclasses

    unseen = dataclasses.replace(skin(0, 0.0, rest), hidden_hands_m=(reach,))
    p = SelectorNode().process(cfg, unseen, joints(left=rest, right=reach))
    assert p.position_m == rest and p.source == "skeleton"
    # The next frame finds no skin hand: the resting hand's joint, which agrees with the last skin
    # hand, is not published in its place either.
    node = SelectorNode()
    node.process(cfg, skin(0, 0.0, rest), joints(left=rest, right=reach))
    p = node.process(cfg, skin(1, 0.033, None), joints(1, 0.033, left=rest, right=reach))
    assert p.position_m is None and p.state == "tracking"
    beside = tuple(float(v) for v in np.add(rest, 0.05 * towards) + np.array([0.2, 0.0, 0.0]))
    p = SelectorNode().process(cfg, skin(0, 0.0, rest), joints(left=rest, right=beside))
    assert p.position_m == rest and p.source == "skeleton"
    # A tracker whose joint disagrees with the skin hand by more than the switch distance vouches
    # for nothing: the skin hand is published (prox).
    off = (0.3, 0.1, 1.45)
    p = SelectorNode().process(cfg, skin(0, 0.0, rest), joints(left=off, right=reach))
    assert p.position_m == rest and p.source == "skin"
    # Frozen: the other joint repeated exactly for frozen_frames frames counts as missing.
    node = SelectorNode()
    for k in range(cfg.selector.frozen_frames):
        p = node.process(cfg, skin(k, k / 30, rest), joints(k, k / 30, left=(0.3, 0.1 + 0.001 * k, 1.2), right=reach))
    assert p.position_m is not None
    # Jittering beyond skeleton_jitter_m: once measured, the other joint is no hand offered either.
    from pipeline.select import JITTER_MIN

    rng = np.random.default_rng(5)
    node = SelectorNode()
    for k in range(JITTER_MIN + 4):
        shaky = tuple(np.add(reach, rng.normal(0, 0.03, 3).clip(-0.05, 0.05)))
        p = node.process(cfg, skin(k, k / 30, rest), joints(k, k / 30, left=(0.3, 0.1 + 0.001 * k, 1.2), right=shaky))
    assert p.position_m is not None
