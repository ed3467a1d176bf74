"""The README's generated blocks, so that what it says is what the code and the results say."""

from __future__ import annotations

import json
from pathlib import Path

from pipeline.config import reference_table


def eval_block(report_json: Path) -> str:
    from pipeline.evaluate import Row, table

    data = json.loads(report_json.read_text())
    rows = []
    for r in data["rows"]:
        r = {k: v for k, v in r.items() if k != "met"}
        rows.append(Row(**r))
    m = data["machine"]
    first = rows[0]
    missed = [f"{r.scenario}/{r.selector}" for r in rows if not r.met]
    verdict = "Every target met." if not missed else "Targets missed: " + ", ".join(missed) + "."
    return (f"{first.frames} frames x {first.seeds} seeds per scenario, VGA, default configuration; "
            f"{m['cpu']}, {m['cores']} cores; {data['elapsed_s']:.0f} s. {verdict}\n\n" + table(rows))


def bench_block(bench_json: Path) -> str:
    from pipeline.bench import report

    return report(json.loads(bench_json.read_text()))


def blocks(root: Path) -> dict[str, str]:
    out = {"config-reference": reference_table()}
    if (root / "docs" / "eval" / "report.json").is_file():
        out["eval-results"] = eval_block(root / "docs" / "eval" / "report.json")
    if (root / "docs" / "bench.json").is_file():
        out["bench-results"] = bench_block(root / "docs" / "bench.json")
    return out
