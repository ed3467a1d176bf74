"""The README stays true: its configuration reference is the model's, and the commands exist."""

from __future__ import annotations

from pathlib import Path

from pipeline.config import reference_table

ROOT = Path(__file__).resolve().parents[1]


def test_config_reference_is_generated_from_the_model() -> None:
    readme = (ROOT / "README.md").read_text()
    assert reference_table() in readme, "run: .venv/bin/python scripts/update_readme.py"


def test_ci_runs_the_readme_test_command() -> None:
    readme = (ROOT / "README.md").read_text()
    assert "scripts/test.sh" in readme and "scripts/serve.sh" in readme
    assert "scripts/test.sh" in (ROOT / ".ci" / "run").read_text()
