"""scripts/candidate_features.py: candidates measured on the suite's own episodes, labelled by its truth."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

import candidate_features  # noqa: E402


def test_rows_are_labelled_by_the_render_truth() -> None:
    from pipeline.sources.episodes import CLASSES

    rows = candidate_features.episode_rows((0, 0, 10, "as_rendered"))
    assert rows, "no candidate measured in ten frames of a hand-over"
    assert {r["label"] for r in rows} <= set(CLASSES) | {"none"}
    assert any(r["label"] == "hand" for r in rows)
    assert all(0 <= r["frame"] < 10 and r["episode"] == 0 for r in rows)


def test_a_sensor_variant_is_tracked_as_the_suite_tracks_it() -> None:
    # A wide-angle lens is another camera, rendered so: the candidates differ from the default's
    # (before, the script ignored the focal length and measured the default camera's frames).
    default = candidate_features.episode_rows((0, 0, 6, "as_rendered"))
    wide = candidate_features.episode_rows((0, 0, 6, "wide"))
    assert [r["points"] for r in wide] != [r["points"] for r in default]


def test_an_unknown_sensor_is_refused() -> None:
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "candidate_features.py"), "--sensor", "kinect9"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert run.returncode == 2
    assert "invalid choice: 'kinect9'" in run.stderr
