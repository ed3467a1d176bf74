"""The README stays true: its generated blocks match the model and the committed results."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline.readme import blocks

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", ["config-reference", "eval-results", "random-results", "random-seeds",
                                  "bench-results"])
def test_generated_block_is_current(name: str) -> None:
    readme = (ROOT / "README.md").read_text()
    made = blocks(ROOT)
    assert name in made, f"docs/ lacks the results for {name}"
    assert f"<!-- {name}:start -->\n{made[name]}\n<!-- {name}:end -->" in readme, (
        "run: .venv/bin/python scripts/update_readme.py")


def test_ci_runs_the_readme_test_command() -> None:
    readme = (ROOT / "README.md").read_text()
    assert "scripts/test.sh" in readme and "scripts/serve.sh" in readme
    assert "scripts/test.sh" in (ROOT / ".ci" / "run").read_text()


def test_the_seeds_block_names_every_other_sensor_per_seed(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import json

    from pipeline.readme import seeds_block

    fig = {"episodes": 2, "availability": 90.0, "median_cm": 1.0, "p95_cm": 3.0, "face_frames": 0, "object_pct": 0.0,
           "false_rate": 0.0, "body_frames": 0, "other_hand_frames": 0, "met": 5, "targets": 6}

    def one(seed: int, sensor: str) -> dict:  # type: ignore[type-arg]
        return {"seed": seed, "frames_per_episode": 9, "sensor": sensor, "all": fig}

    f = tmp_path / "seeds.json"
    f.write_text(json.dumps({"code": "abc1234", "machine": None, "seeds": [
        one(2, "as_rendered"), one(2, "clean"), one(2, "wide"), one(0, "as_rendered"), one(2, "joined"),
        one(0, "joined")]}))
    head = seeds_block(f).splitlines()[0]
    assert head.startswith("Suite seeds 2, 0 (seed 0 also through the `joined` sensor, seed 2 also through the "
                           "`clean`, `wide` and `joined` sensors), 2 episodes x 9 frames each")
