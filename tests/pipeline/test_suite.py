"""The random suite: its scorer, and a small fixed subset of it (the full run is >= 200 episodes)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.config import Config
from pipeline.sources.episodes import BODY, FACE, HAND, OBJECT
from pipeline.suite import (
    EpisodeScore,
    by_condition,
    by_skeleton,
    by_visible,
    figures,
    landed_on,
    markdown,
    run_suite,
    seed_summary,
    seeds_table,
    truth_error_m,
)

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


def test_the_misses_are_told_by_how_much_of_the_hands_shows() -> None:
    # Six frames: four with a hand in view (60, 300, 300 and 5000 px), one hidden, one with a few
    # pixels the scorer does not count as visible; the 60 px one and one 300 px one are missed.
    px = np.array([60, 300, 300, 5000, 0, 20], np.int32)
    visible = np.array([True, True, True, True, False, False])
    have = np.array([False, False, True, True, False, True])
    err = np.array([np.nan, np.nan, 1.0, 3.0, np.nan, np.nan])
    s = EpisodeScore(0, {}, visible, ~visible & (px == 0), have, err, np.full(6, -1, np.int8), have, err, [], {}, px)
    got = by_visible([s])
    assert list(got) == ["0-120", "120-500", "500-2000", ">=2000"]
    assert got["0-120"] == {"frames": 1, "missed": 1, "availability": 0.0, "median_cm": got["0-120"]["median_cm"],
                            "p95_cm": got["0-120"]["p95_cm"]} and np.isnan(got["0-120"]["median_cm"])
    assert got["120-500"]["frames"] == 2 and got["120-500"]["missed"] == 1 and got["120-500"]["availability"] == 50.0
    assert got["120-500"]["median_cm"] == 1.0 and got[">=2000"]["availability"] == 100.0
    assert got["500-2000"]["frames"] == 0 and np.isnan(got["500-2000"]["availability"])
    assert sum(v["frames"] for v in got.values()) == int(visible.sum())
    assert by_visible([]) == {}


def _episode(index: int, skeleton: str, have: list[bool]) -> EpisodeScore:
    """Four frames, all with a visible hand; an estimate 1 cm off where there is one."""
    h = np.array(have)
    vis = np.ones(4, bool)
    err = np.where(h, 1.0, np.nan)
    return EpisodeScore(index, {"skeleton": skeleton}, vis, ~vis, h, err, np.full(4, -1, np.int8), h, err, [], {},
                        np.full(4, 900, np.int32))


def test_the_seeds_are_summed_up_with_and_without_a_skeleton() -> None:
    # Two episodes with a skeleton (all frames found) and one whose skeleton was never there (half).
    scores = [_episode(0, "ok", [True] * 4), _episode(1, "frozen", [True] * 4),
              _episode(2, "lost_start", [True, False, True, False])]
    groups = by_skeleton(scores)
    assert groups["seen"]["episodes"] == 2 and groups["seen"]["availability"] == 100.0
    assert groups["never"]["episodes"] == 1 and groups["never"]["availability"] == 50.0
    result = {"seed": 7, **figures(scores), "targets": [], "by_skeleton": groups}
    s = seed_summary(result)
    assert s["seed"] == 7 and s["all"]["availability"] == pytest.approx(83.33)
    # The targets are checked afresh on each group: availability fails without a skeleton only; with
    # no frame where the hand is hidden the false rate has nothing to be measured on.
    assert s["seen"]["met"] == s["seen"]["targets"] == 5 and s["never"]["met"] == 4
    rows = seeds_table([s])
    assert rows[0].startswith("| seed | episodes | availability (>= 95)") and len(rows) == 5
    assert rows[2].startswith("| 7 | 3 | 83.33") and rows[3].startswith("| 7, a skeleton at some point | 2 | 100")
    assert rows[4].startswith("| 7, no skeleton at any point | 1 | 50") and rows[4].endswith("| 4/5 |")
    # Another sensor is named in the row.
    assert seeds_table([{**s, "sensor": "clean"}])[2].startswith("| 7 (sensor clean) | 3 |")
    # A report without the groups (older code) gives its overall row only.
    assert len(seeds_table([seed_summary({k: v for k, v in result.items() if k != "by_skeleton"})])) == 3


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
    seen = result["by_visible_px"]
    assert sum(v["frames"] for v in seen.values()) == result["visible_frames"]
    assert sum(v["missed"] for v in seen.values()) == sum(int((s.visible & ~s.have).sum()) for s in scores)
    md = markdown(result)
    assert "## Random suite" in md and "### By condition" in md and "### Worst episodes" in md
    assert "### By how much of the hands shows" in md
    assert result["by_skeleton"] == by_skeleton(scores)


def test_the_subset_never_publishes_a_face(subset: tuple[dict, list]) -> None:  # type: ignore[type-arg]
    # No face, ever; the rest are floors for this subset (it measured 61 % available, median 1.1 cm,
    # p95 3.6 cm, 1 % object frames, no false position): the full run's figures are in the README.
    result, _ = subset
    assert result["face_frames"] == 0
    assert result["object_pct"] <= 3.0 and result["false_rate"] <= 5.0
    assert result["availability"] >= 50.0 and result["median_cm"] <= 2.0 and result["p95_cm"] <= 10.0
