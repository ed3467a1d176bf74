"""The random suite: its scorer, and a small fixed subset of it (the full run is >= 200 episodes)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.config import Config
from pipeline.sources.episodes import BODY, FACE, HAND, OBJECT
from pipeline.suite import by_condition, figures, landed_on, markdown, run_suite, truth_error_m

ROBOT = np.array([0.5, 0.4, 0.5])


def test_either_hand_is_right_when_both_are_about_as_near_the_robot() -> None:
    near, far = ROBOT + [0, 0, 1.0], ROBOT + [0, 1.03, 0]
    hands = np.stack([near, far])
    assert truth_error_m(far, hands, ROBOT) == pytest.approx(0.0)  # 3 cm farther: a tie
    hands = np.stack([near, ROBOT + [0.4, 0, 1.2]])  # 20 cm farther: only the nearer one
    assert truth_error_m(ROBOT + [0.4, 0, 1.2], hands, ROBOT) == pytest.approx(np.linalg.norm([0.4, 0, 0.2]))
    assert np.isnan(truth_error_m(near, np.full((2, 3), np.nan), ROBOT))


def test_a_wrong_estimate_is_said_to_be_on_what_it_touches() -> None:
    pts = np.array([[0, 0, 1.0], [0.5, 0, 1.0], [1.0, 0, 1.0], [0, 0.5, 1.0]], np.float32)
    cls = np.array([FACE, OBJECT, BODY, HAND], np.int8)
    assert landed_on(np.array([0.02, 0, 1.02]), pts, cls, True) == FACE
    assert landed_on(np.array([0.5, 0.05, 1.0]), pts, cls, True) == OBJECT
    assert landed_on(np.array([3.0, 0, 1.0]), pts, cls, True) == -1  # nothing labelled near
    assert landed_on(np.array([0, 0.5, 1.0]), pts, cls, False) == -1  # a hand too little visible: no false hit


@pytest.fixture(scope="module")
def subset() -> tuple[dict, list]:  # type: ignore[type-arg]
    # A fixed subset (suite seed 0, episodes 0-15, 30 frames): CI's slice of the >= 200-episode run.
    return run_suite(16, 0, 30, Config(), jobs=2)


def test_the_subset_reports_every_figure(subset: tuple[dict, list]) -> None:  # type: ignore[type-arg]
    result, scores = subset
    for key in ("episodes", "availability", "median_cm", "p95_cm", "face_frames", "object_frames", "false_rate",
                "by_condition"):
        assert key in result
    assert result["episodes"] == 16 and result["frames"] == 16 * 30
    assert {"skin_tone", "shirt", "sleeves", "skeleton", "placement", "pose", "motion"} <= set(result["by_condition"])
    assert sum(v["episodes"] for v in result["by_condition"]["pose"].values()) == 16
    assert figures(scores) == {k: v for k, v in result.items() if k in figures(scores)}
    assert set(by_condition(scores)) == set(result["by_condition"])
    md = markdown(result)
    assert "## Random suite" in md and "### By condition" in md and "### Worst episodes" in md


def test_the_subset_never_publishes_a_face(subset: tuple[dict, list]) -> None:  # type: ignore[type-arg]
    # No face, ever; the rest are floors for this subset (it measured 61 % available, median 1.1 cm,
    # p95 3.6 cm, 1 % object frames, no false position): the full run's figures are in the README.
    result, _ = subset
    assert result["face_frames"] == 0
    assert result["object_pct"] <= 3.0 and result["false_rate"] <= 5.0
    assert result["availability"] >= 50.0 and result["median_cm"] <= 2.0 and result["p95_cm"] <= 10.0
