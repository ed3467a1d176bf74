"""Regenerate the README's generated blocks: python scripts/update_readme.py

- the configuration reference, from the pydantic model;
- the evaluation results, from docs/eval/report.json (written by `handtrack eval --report docs/eval`);
- the benchmark results, from docs/bench.json (written by `handtrack bench --out docs/bench.json`).
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.readme import blocks  # noqa: E402


def main() -> None:
    path = ROOT / "README.md"
    text = path.read_text()
    for name, body in blocks(ROOT).items():
        block = f"<!-- {name}:start -->\n{body}\n<!-- {name}:end -->"
        text = re.sub(rf"<!-- {name}:start -->.*?<!-- {name}:end -->", lambda _, b=block: b, text, flags=re.S)
    path.write_text(text)
    print(json.dumps({"updated": list(blocks(ROOT))}))


if __name__ == "__main__":
    main()
