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
    near = at[0] + 0.02
    on_hand = at + np.random.default_rng(1).normal(0, 0.02, (40, 3))  # skin points of the hand
    elsewhere = far + np.zeros((40, 3))
    out = miss_census._outcome
    assert out([(near, "flat", None, False, None), (far, None, None, True, None)], at) == "rejected: flat"
    assert out([(near, None, "patchy", False, None)], at) == "weaker evidence: patchy"
    assert out([(near, None, None, False, None)], at) == "strong, not yet confirmed"
    # The nearest hypothesis speaks for the hand, not any within reach.
    assert out([(at[0] + 0.05, "too big", None, False, None), (near, None, None, True, None)], at) \
        == "confirmed, not chosen"
    # None at the hand: where it was lost, first cut first.
    lost = "no hypothesis at the hand: "
    rows = [(far, None, None, True, elsewhere)]
    assert out(rows, at, lambda p: False, on_hand, on_hand) == lost + "outside the search region"
    assert out(rows, at, lambda p: True, on_hand, on_hand, far_m=0.9) == lost + "beyond the depth band"
    assert out(rows, at, lambda p: True, elsewhere, elsewhere) == lost + "no skin there (colour test)"
    assert out(rows, at, lambda p: True, on_hand, elsewhere) == lost + "its skin erased with a face"
    assert out(rows, at, lambda p: True, on_hand, on_hand).startswith(lost + "its skin in no candidate")
    # The hand's skin inside a larger candidate whose centre lies farther off (a tip at the fingers,
    # a hand merged with its sleeve and judged whole).
    merged = [(far, "too big", None, False, np.concatenate([on_hand, elsewhere]))]
    assert out(merged, at, lambda p: True, on_hand, on_hand) == lost + "in a candidate centred farther off (too big)"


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
    odd = subprocess.run([sys.executable, str(ROOT / "scripts" / "miss_census.py"), "--sensor", "kinect9"],
                         capture_output=True, text=True, cwd=ROOT)
    assert odd.returncode == 2 and "invalid choice: 'kinect9'" in odd.stderr
