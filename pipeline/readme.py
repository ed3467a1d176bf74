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


def random_block(report_json: Path) -> str:
    """The random suite's headline, its targets, the previous pipeline on the same episodes (when the
    report has it) and the conditions that cost the most."""
    from pipeline.suite import cell as f
    from pipeline.suite import visible_table

    data = json.loads(report_json.read_text())
    r = data["random"]
    m = data["machine"]

    cols = ("availability", "median_cm", "p95_cm", "face_frames", "object_frames", "object_pct", "body_frames",
            "other_hand_frames", "false_rate")
    lines = [f"{r['episodes']} episodes x {r['frames_per_episode']} frames (suite seed {r['seed']}), VGA, default "
             f"configuration; {m['cpu']}, {m['cores']} cores; {data['elapsed_s']:.0f} s.", "",
             "| pipeline | " + " | ".join(cols) + " |", "|" + "---|" * (len(cols) + 1),
             "| this one | " + " | ".join(f(r[c]) for c in cols) + " |"]
    prev = report_json.parent / "previous.json"
    before = json.loads(prev.read_text()) if prev.is_file() else None
    if before is not None:
        lines.append(f"| {before['label']} | " + " | ".join(f(before[c]) for c in cols) + " |")
    lines += ["", "| target | goal | measured | |", "|---|---|---|---|"]
    for t in r["targets"]:
        verdict = "met" if t["met"] else "n/a" if t["met"] is None else "**missed**"
        lines.append(f"| {t['metric']} | {t['op']} {t['target']:g} | {f(t['value'])} | {verdict} |")
    worst = []
    for key, vals in r["by_condition"].items():
        for v, fig in vals.items():
            if fig["episodes"] >= 5:
                worst.append((fig["availability"] if fig["availability"] == fig["availability"] else 101.0, key, v,
                              fig))
    worst.sort(key=lambda w: w[0])
    lines += ["", "Where it falls short (conditions drawn in at least 5 episodes, lowest availability first; "
              "every condition is in `docs/random/report.md`):", "",
              "| condition | value | episodes | availability | median_cm | p95_cm | object_frames | body_frames |",
              "|---|---|---|---|---|---|---|---|"]
    for _, key, v, fig in worst[:10]:
        lines.append(f"| {key} | {v} | {fig['episodes']} | {f(fig['availability'])} | {f(fig['median_cm'])} | "
                     f"{f(fig['p95_cm'])} | {fig['object_frames']} | {fig['body_frames']} |")
    seen = visible_table(r.get("by_visible_px") or {})
    if seen:
        lines += ["", *seen]
    why = r.get("unavailable_because", {})
    if why:
        lines += ["", "Why no position was published while a hand was visible (frames): " +
                  "; ".join(f"{k} ({v})" for k, v in list(why.items())[:5]) + "."]
    return "\n".join(lines)


def seeds_block(seeds_json: Path) -> str:
    """The random suite over several seeds (``scripts/summarise_seeds.py``), with and without a skeleton."""
    from pipeline.suite import seeds_table

    data = json.loads(seeds_json.read_text())
    m = data.get("machine") or {}
    n = sorted({s["all"]["episodes"] for s in data["seeds"]})
    fr = sorted({s["frames_per_episode"] for s in data["seeds"]})
    seeds = list(dict.fromkeys(s["seed"] for s in data["seeds"]))
    by_seed: dict[int, list[str]] = {}
    for s in data["seeds"]:
        if s.get("sensor", "as_rendered") != "as_rendered":
            by_seed.setdefault(s["seed"], []).append(f"`{s['sensor']}`")
    def listed(v: list[str]) -> str:
        return v[0] if len(v) == 1 else f"{', '.join(v[:-1])} and {v[-1]}"

    others = [f"seed {k} also through the {listed(v)} sensor{'s' if len(v) > 1 else ''}"
              for k, v in sorted(by_seed.items())]
    head = (f"Suite seeds {', '.join(map(str, seeds))}" + (f" ({', '.join(others)})" if others else "")
            + f", {'/'.join(map(str, n))} episodes x {'/'.join(map(str, fr))} frames each, VGA, default "
            f"configuration, code {data['code']}"
            + (f"; {m['cpu']}, {m['cores']} cores" if m else "") + ".")
    return "\n".join([head, "", *seeds_table(data["seeds"])])


def bench_block(bench_json: Path) -> str:
    from pipeline.bench import report

    return report(json.loads(bench_json.read_text()))


def multicam_block(multicam_json: Path) -> str:
    from pipeline.multicam import markdown

    return markdown(json.loads(multicam_json.read_text()))


def blocks(root: Path) -> dict[str, str]:
    out = {"config-reference": reference_table()}
    if (root / "docs" / "eval" / "report.json").is_file():
        out["eval-results"] = eval_block(root / "docs" / "eval" / "report.json")
    if (root / "docs" / "random" / "report.json").is_file():
        out["random-results"] = random_block(root / "docs" / "random" / "report.json")
    if (root / "docs" / "random" / "seeds.json").is_file():
        out["random-seeds"] = seeds_block(root / "docs" / "random" / "seeds.json")
    if (root / "docs" / "multicam" / "multicam.json").is_file():
        out["multicam-results"] = multicam_block(root / "docs" / "multicam" / "multicam.json")
    if (root / "docs" / "bench.json").is_file():
        out["bench-results"] = bench_block(root / "docs" / "bench.json")
    return out
