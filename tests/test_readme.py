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
