"""Regenerate the README's configuration reference from the model: python scripts/update_readme.py"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.config import reference_table  # noqa: E402


def main() -> None:
    path = ROOT / "README.md"
    text = path.read_text()
    block = f"<!-- config-reference:start -->\n{reference_table()}\n<!-- config-reference:end -->"
    new = re.sub(r"<!-- config-reference:start -->.*?<!-- config-reference:end -->", lambda _: block, text,
                 flags=re.S)
    path.write_text(new)


if __name__ == "__main__":
    main()
