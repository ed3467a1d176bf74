"""``handtrack``: serve | track | synth."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from pipeline.config import Config, ConfigError, load_config
from pipeline.recording import RecordingError
from pipeline.sources.scenes import SCENARIOS


def _load(path: str | None) -> Config:
    if path is None and Path("config.yaml").is_file():
        path = "config.yaml"
    return load_config(path)


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from server.app import create_app

    cfg = _load(args.config)
    host = args.host or cfg.server.host
    port = cfg.server.port if args.port is None else args.port
    app = create_app(cfg)
    shown = f"[{host}]" if ":" in host else host
    print(f"handtrack: status page http://{shown}:{port}/  API docs http://{shown}:{port}/docs  "
          f"(source: {cfg.source.kind})", flush=True)
    uvicorn.run(app, host=host, port=port, log_level=args.log_level, ws="websockets-sansio")
    return 0


def cmd_track(args: argparse.Namespace) -> int:
    from pipeline.offline import track

    cfg = _load(args.config)
    t0 = time.perf_counter()
    last = [0.0]

    def progress(done: int, total: int) -> None:
        now = time.perf_counter()
        if sys.stderr.isatty() and now - last[0] > 0.2:
            last[0] = now
            print(f"\rtracked {done}/{total} frames", end="", file=sys.stderr, flush=True)

    n = track(args.recording, args.out, cfg, progress)
    dt = time.perf_counter() - t0
    if sys.stderr.isatty():
        print("\r", end="", file=sys.stderr)
    print(f"handtrack: {n} frames -> {args.out} in {dt:.2f} s ({n / dt:.0f} frames/s)", file=sys.stderr)
    return 0


def cmd_synth(args: argparse.Namespace) -> int:
    from pipeline.recording import save_recording
    from pipeline.sources.synthetic import synth_recording

    cfg = _load(args.config)
    t0 = time.perf_counter()
    rec = synth_recording(args.scenario, args.frames, args.seed, args.resolution, cfg.source.fps,
                          cfg.robot.position_m)
    save_recording(rec, args.out)
    print(f"handtrack: {len(rec)} {args.resolution} frames of '{args.scenario}' (seed {args.seed}) -> {args.out} "
          f"in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="handtrack", description="Real-time 3D hand tracking for robot hand-over.")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("serve", help="run the server (source and thresholds from the config)")
    s.add_argument("--config", help="config file (default: ./config.yaml if present, else built-in defaults)")
    s.add_argument("--host", default=None, help="bind address (default: server.host, 127.0.0.1)")
    s.add_argument("--port", type=int, default=None, help="port (default: server.port, 8000)")
    s.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    s.set_defaults(fn=cmd_serve)

    t = sub.add_parser("track", help="run the graph offline on a recording: one JSON line per frame")
    t.add_argument("recording", help=".npz recording")
    t.add_argument("--out", required=True, help="output .jsonl")
    t.add_argument("--config", help="config file")
    t.set_defaults(fn=cmd_track)

    y = sub.add_parser("synth", help="write a synthetic recording with ground truth")
    y.add_argument("--scenario", default="handover", choices=list(SCENARIOS))
    y.add_argument("--frames", type=int, default=150)
    y.add_argument("--seed", type=int, default=0)
    y.add_argument("--resolution", default="vga", choices=["vga", "qvga"])
    y.add_argument("--out", required=True, help="output .npz")
    y.add_argument("--config", help="config file (robot position, frame rate)")
    y.set_defaults(fn=cmd_synth)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    try:
        return int(args.fn(args))
    except (ConfigError, RecordingError) as exc:
        print(f"handtrack: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
