"""scripts/miss_census.py: every frame with a hand in view is counted once, found or missed by cause."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

import miss_census  # noqa: E402


def test_a_miss_is_put_where_it_happens() -> None:
    at = np.array([[0.0, 0.0, 1.0]])
    far = np.array([0.5, 0.0, 1.0])
    assert miss_census._outcome([], at) == "no hypothesis at the hand"
    assert miss_census._outcome([(far, None, None, True)], at) == "no hypothesis at the hand"
    near = at[0] + 0.02
    assert miss_census._outcome([(near, "flat", None, False), (far, None, None, True)], at) == "rejected: flat"
    assert miss_census._outcome([(near, None, "patchy", False)], at) == "weaker evidence: patchy"
    assert miss_census._outcome([(near, None, None, False)], at) == "strong, not yet confirmed"
    # The nearest hypothesis speaks for the hand, not any within reach.
    assert miss_census._outcome([(at[0] + 0.05, "too big", None, False), (near, None, None, True)], at) \
        == "confirmed, not chosen"


def test_the_census_counts_each_visible_frame_once(tmp_path: Path) -> None:
    out = tmp_path / "census.json"
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "miss_census.py"), "--seed", "0", "--episodes", "2",
                          "--frames", "12", "--json", str(out)], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert run.returncode == 0, run.stderr
    census = json.loads(out.read_text())
    assert set(census["episodes"]) == {"0", "1"}
    from pipeline.sources.episodes import Episode

    visible = 0
    for i in (0, 1):
        ep = Episode(0, i, "vga", 30.0)
        visible += sum(bool(np.isfinite(ep.render(f)[1].hands).all(axis=1).any()) for f in range(12))
        assert census["episodes"][str(i)]["conditions"] == ep.conditions
    assert sum(census["total"].values()) == visible
    assert f"frames with a hand in view: {visible}" in run.stdout
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "miss_census.py"), "--where", "skeleton"],
                         capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and "KEY=VALUE" in bad.stderr
