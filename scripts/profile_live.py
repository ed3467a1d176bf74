"""Flame graphs of where the time goes, with py-spy (a sampling profiler: no instrumentation, the
process runs at full speed).

- ``live.svg``: ``handtrack serve`` replaying the synthetic handover scene (VGA, 30 Hz, as a camera
  feeds it) with ``--clients`` WebSocket clients on ``/ws/hand``, one root per thread (the event
  loop, the skin node's worker threads);
- ``compute.svg``: the nodes' compute (skeleton, skin, selector) frame after frame in one thread,
  as ``handtrack bench`` times it.

Also prints, per thread, the functions of this project with the largest share of samples (self
time, numpy's and OpenCV's work counted to the function that called them).

    .venv/bin/pip install py-spy   # or: pip install '.[profile]'
    .venv/bin/python scripts/profile_live.py --out docs/profile --seconds 10

py-spy reads the target's memory: it needs ptrace (root, or ``kernel.yama.ptrace_scope=0``; in a
container, the ``SYS_PTRACE`` capability).
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

COMPUTE = r"""
import sys, time
sys.path.insert(0, {root!r})
import cv2
cv2.setNumThreads(1)
from pipeline.bench import run_case
from pipeline.config import Config
from pipeline.sources.synthetic import synth_recording
rec = synth_recording("handover", 150, 0, "vga")
frames = [rec.frame(i) for i in range(len(rec))]
run_case(frames, Config(), "vga")
print("ready", flush=True)
end = time.monotonic() + {seconds}
while time.monotonic() < end:
    run_case(frames, Config(), "vga")
"""


def py_spy() -> str:
    exe = shutil.which("py-spy") or str(Path(sys.executable).with_name("py-spy"))
    if not Path(exe).exists():
        raise SystemExit("py-spy is not installed: pip install py-spy (or '.[profile]')")
    return exe


def record(args: list[str], svg: Path, raw: Path) -> None:
    """One py-spy recording gives one format: the flame graph and the raw stacks (for the table)
    come from two recordings of the same target, one after the other."""
    for fmt, out in (("flamegraph", svg), ("raw", raw)):
        cmd = [py_spy(), "record", "-r", "250", "--function", "-f", fmt, "-o", str(out), *args]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0 or not out.exists():
            raise SystemExit(f"py-spy failed ({res.returncode}): {res.stderr.strip()[-400:]}\n"
                             "it needs ptrace: run as root, or allow it (see the module's docstring)")


def table(raw: Path, top: int = 12) -> str:
    """Per thread: the share of its busy samples whose innermost frame of this project is each function."""
    own: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    busy: collections.Counter[str] = collections.Counter()
    for line in raw.read_text().splitlines():
        if not line.strip():
            continue
        stack, n_s = line.rsplit(" ", 1)
        frames = stack.split(";")
        thread = re.sub(r"\s*\(?\d+\)?|0x[0-9a-f]+", "", frames[0]).strip() or frames[0]
        calls = [re.sub(r":\d+\)", ")", f) for f in frames[1:]]
        if calls and re.search(r"select|_worker|wait", calls[-1]) and "pipeline" not in calls[-1]:
            continue  # idle: the event loop in epoll, a worker waiting for work
        mine = [f for f in calls if "pipeline/" in f or "server/" in f]
        key = mine[-1] if mine else (calls[-1] if calls else "?")
        if key.startswith("_run (server/cli.py"):
            key = "the web server (uvicorn, starlette, asyncio's own work)"
        own[thread][key] += int(n_s)
        busy[thread] += int(n_s)
    lines = []
    for thread, n in busy.most_common():
        lines.append(f"{thread}: {n} busy samples")
        for f, m in own[thread].most_common(top):
            lines.append(f"  {100 * m / n:5.1f} %  {f}")
    return "\n".join(lines)


def live(out: Path, seconds: float, clients: int) -> str:
    from server.latency import served
    from server.livecost import _listen, handover_recording, replay_source

    with handover_recording(90) as (_, path), served({"source": replay_source(path)}) as (port, proc):
        async def run() -> None:
            listening = asyncio.ensure_future(_listen(f"ws://127.0.0.1:{port}/ws/hand", clients, 2 * seconds + 6))
            await asyncio.sleep(1.0)
            args = ["-p", str(proc.pid), "-d", str(int(seconds)), "--threads", "--nonblocking"]
            await asyncio.to_thread(record, args, out / "live.svg", out / "live.txt")
            listening.cancel()

        asyncio.run(run())
    return table(out / "live.txt")


def compute(out: Path, seconds: float) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "compute.py"
        script.write_text(COMPUTE.format(root=str(ROOT), seconds=2 * seconds + 10))
        proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
        try:
            assert proc.stdout is not None
            proc.stdout.readline()  # "ready": imports, rendering and a warm-up pass are not profiled
            record(["-p", str(proc.pid), "-d", str(int(seconds)), "--threads", "--nonblocking"], out / "compute.svg",
                   out / "compute.txt")
        finally:
            proc.kill()
            proc.wait()
    return table(out / "compute.txt")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "profile")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--clients", type=int, default=1)
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    print("live server:\n" + live(a.out, a.seconds, a.clients), flush=True)
    print("\nnodes' compute, back to back:\n" + compute(a.out, a.seconds))
    for f in ("live.txt", "compute.txt"):
        (a.out / f).unlink(missing_ok=True)
    print(f"\nflame graphs: {a.out / 'live.svg'}, {a.out / 'compute.svg'}")


if __name__ == "__main__":
    main()
