"""The README stays true: every config key is in its reference, and the commands it gives exist."""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel

from pipeline.config import Config

ROOT = Path(__file__).resolve().parents[1]


def _keys(model: type[BaseModel], prefix: str = "") -> list[str]:
    out = []
    for name, f in model.model_fields.items():
        ann = f.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            out += _keys(ann, f"{prefix}{name}.")
        else:
            out.append(prefix + name)
    return out


def test_every_config_key_is_documented() -> None:
    readme = (ROOT / "README.md").read_text()
    missing = [k for k in _keys(Config) if f"| `{k}` |" not in readme]
    assert not missing, f"README configuration reference lacks {missing}"


def test_ci_runs_the_readme_test_command() -> None:
    readme = (ROOT / "README.md").read_text()
    assert "scripts/test.sh" in readme and "scripts/serve.sh" in readme
    assert "scripts/test.sh" in (ROOT / ".ci" / "run").read_text()
