"""Write the random suite's figures over several seeds (``docs/random/seeds.json``) for the README.

    .venv/bin/python scripts/summarise_seeds.py docs/random /tmp/seed2 /tmp/seed3 --out docs/random/seeds.json

Each argument is a ``handtrack eval --random N --seed S --report DIR`` directory (or its report.json).
With ``--add`` the summaries already in ``--out`` are kept, but for a seed and sensor given again.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pipeline.suite import seed_summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reports", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--add", action="store_true", help="keep the summaries already in --out")
    args = ap.parse_args()
    seeds = []
    machine = None
    kept = json.loads(args.out.read_text()) if args.add and args.out.exists() else {"seeds": []}
    for r in args.reports:
        path = r / "report.json" if r.is_dir() else r
        data = json.loads(path.read_text())
        if "random" not in data or "by_skeleton" not in data["random"]:
            sys.exit(f"{path}: not a random-suite report of this code (no random.by_skeleton)")
        seeds.append(seed_summary(data["random"]))
        machine = machine or data.get("machine")
    new = {(s["seed"], s.get("sensor", "as_rendered")) for s in seeds}
    seeds = [s for s in kept["seeds"] if (s["seed"], s.get("sensor", "as_rendered")) not in new] + seeds
    machine = kept.get("machine") or machine
    code = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                          cwd=Path(__file__).resolve().parents[1]).stdout.strip()
    args.out.write_text(json.dumps({"code": code, "machine": machine, "seeds": seeds}, indent=1) + "\n")
    print(f"wrote {args.out} ({len(seeds)} seeds)")


if __name__ == "__main__":
    main()
