"""scripts/summarise_seeds.py: a report's summary written, and with --add the others kept."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_add_keeps_the_other_summaries_and_replaces_a_seed_given_again(tmp_path: Path) -> None:
    report = ROOT / "docs" / "random" / "report.json"
    seed = json.loads(report.read_text())["random"]["seed"]
    out = tmp_path / "seeds.json"
    old = {"seed": seed, "sensor": "as_rendered", "frames_per_episode": 1, "all": {"episodes": 1}}
    other = {"seed": 99, "sensor": "joined", "frames_per_episode": 1, "all": {"episodes": 1}}
    out.write_text(json.dumps({"code": "x", "machine": {"cpu": "kept"}, "seeds": [old, other]}))
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "summarise_seeds.py"), str(report), "--out", str(out),
                          "--add"], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    seeds = json.loads(out.read_text())["seeds"]
    assert [(s["seed"], s["sensor"]) for s in seeds] == [(99, "joined"), (seed, "as_rendered")]
    assert seeds[1]["all"]["episodes"] > 1 and "never" in seeds[1]  # the report's own summary, not the old one
    assert json.loads(out.read_text())["machine"] == {"cpu": "kept"}
    # Without --add the file holds what was given only.
    subprocess.run([sys.executable, str(ROOT / "scripts" / "summarise_seeds.py"), str(report), "--out", str(out)],
                   check=True, capture_output=True, cwd=ROOT)
    assert [s["seed"] for s in json.loads(out.read_text())["seeds"]] == [seed]
