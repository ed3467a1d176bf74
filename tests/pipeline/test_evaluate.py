"""The evaluation's scorer, and the targets of every scenario on a small number of frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.config import Config
from pipeline.evaluate import TARGETS, error_stats, evaluate, face_confusions, write_report
from pipeline.sources.scenes import SCENARIOS


def test_error_stats_counts_availability_and_false_estimates() -> None:
    gt = np.array([[0, 0, 1], [0, 0, 1], [np.nan] * 3, [np.nan] * 3], dtype=float)
    est = np.array([[0, 0, 1.01], [np.nan] * 3, [0, 0, 1], [np.nan] * 3], dtype=float)
    s = error_stats(est, gt)
    assert s["median_cm"] == pytest.approx(1.0)
    assert s["availability_pct"] == 50.0 and s["false_pct"] == 50.0


def test_face_confusion_needs_near_face_and_far_from_hand() -> None:
    faces = np.array([[[0, 0, 2.0]]] * 3)
    gt = np.array([[0.5, 0, 1.5], [0, 0, 1.95], [0.5, 0, 1.5]])
    est = np.array([[0.0, 0.0, 2.05], [0.0, 0.0, 2.0], [0.5, 0.0, 1.5]])
    # Frame 0: at the face, far from the hand. Frame 1: the hand is at the face. Frame 2: at the hand.
    assert face_confusions(est, gt, faces) == 1


def test_every_scenario_has_targets() -> None:
    assert set(TARGETS) == set(SCENARIOS)


@pytest.fixture(scope="module")
def results() -> tuple[list, list]:  # type: ignore[type-arg]
    # Enough frames for every scenario to reach its failure (the tracker lost, the light turned).
    return evaluate(SCENARIOS, frames=120, seeds=1, config=Config())


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_scenario_meets_its_targets(results: tuple[list, list], scenario: str) -> None:  # type: ignore[type-arg]
    rows = [r for r in results[0] if r.scenario == scenario]
    assert {r.selector for r in rows} == {"prox", "fusion"}
    for r in rows:
        assert r.met, (r.selector, [t for t in r.targets if not t["met"]])
        assert r.face_confusions == 0


def test_skin_carries_the_selector_where_the_skeleton_is_wrong(results: tuple[list, list]) -> None:  # type: ignore[type-arg]
    row = next(r for r in results[0] if r.scenario == "elbow_as_hand" and r.selector == "prox")
    assert row.skeleton["median_cm"] > 10  # the skeleton alone is far off...
    assert row.median_cm < 2.5 and row.selected["skin"] > 0  # ...the selector is not


def test_report_is_written(tmp_path: Path, results: tuple[list, list]) -> None:  # type: ignore[type-arg]
    rows, traces = results
    write_report(rows[:4], [t for t in traces if t.scenario in ("handover", "under_car")], tmp_path, 1.0, Config())
    assert (tmp_path / "report.json").is_file()
    md = (tmp_path / "report.md").read_text()
    assert "| handover | prox |" in md and "![handover](handover.png)" in md
    assert (tmp_path / "handover.png").stat().st_size > 10_000
