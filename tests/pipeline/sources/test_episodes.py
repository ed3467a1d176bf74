"""The random scene suite's episodes: independent draws, deterministic, labelled ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.sources.episodes import CLASSES, FACE, HAND, MOTIONS, OBJECT, Episode

KEYS = {"skin_tone", "shirt", "shirt_colour", "sleeves", "hand_shape", "trousers", "pose", "motion", "distance",
        "skeleton", "second_person", "objects", "object", "placement", "brightness", "colour_temperature",
        "camera_height", "tilt"}


def test_an_episode_is_the_same_every_time() -> None:
    a, b = Episode(3, 7), Episode(3, 7)
    fa, ta = a.render(12)
    fb, tb = b.render(12)
    assert a.conditions == b.conditions and a.robot_c == b.robot_c
    assert np.array_equal(fa.rgb, fb.rgb) and np.array_equal(fa.depth_mm, fb.depth_mm)
    assert np.array_equal(ta.points, tb.points) and np.array_equal(ta.classes, tb.classes)


def test_episodes_draw_every_condition_and_vary() -> None:
    eps = [Episode(0, i) for i in range(40)]
    for ep in eps:
        assert set(ep.conditions) == KEYS
    seen = {k: {e.conditions[k] for e in eps} for k in KEYS}
    assert {"skin_like", "other"} <= seen["shirt"] and {"long", "short", "rolled"} <= seen["sleeves"]
    assert {"standing", "leaning", "crouching"} <= seen["pose"] and len(seen["motion"]) >= 5
    assert len(seen["skeleton"]) >= 5 and {"none", "present"} <= seen["second_person"]
    assert {"light", "medium", "dark"} <= seen["skin_tone"] and len(seen["placement"]) >= 4
    assert set(MOTIONS) >= seen["motion"]
    heights = {round(e.renderer.room.camera_height_m, 2) for e in eps}
    assert len(heights) > 25  # camera pose varies per episode


def test_truth_labels_what_is_in_view() -> None:
    ep = next(e for e in (Episode(0, i) for i in range(40))
              if e.conditions["object"] not in ("none", "wall_patch") and e.conditions["motion"] == "reach")
    f, truth = ep.render(30)
    assert truth.points.shape[0] == truth.classes.shape[0] > 1000
    classes = set(truth.classes.tolist())
    assert HAND in classes and FACE in classes and OBJECT in classes and classes <= set(range(len(CLASSES)))
    assert np.isfinite(f.hand_gt_m).all()
    assert any(np.allclose(f.hand_gt_m, h) for h in truth.hands if np.isfinite(h).all())
    # The followed hand is the visible one nearest the robot.
    robot = np.asarray(ep.robot_c)
    vis = [h for h in truth.hands if np.isfinite(h).all()]
    assert np.linalg.norm(f.hand_gt_m - robot) == pytest.approx(min(np.linalg.norm(h - robot) for h in vis))
