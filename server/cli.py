"""``handtrack``: serve | fuse | track | synth | eval | skin | bench | convert | record."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path
from typing import Any, TextIO

from pipeline.config import Config, ConfigError, load_config
from pipeline.recording import RecordingError
from pipeline.sensors import SENSORS
from pipeline.sources.scenes import ALL_SCENARIOS, SCENARIOS


def _load(path: str | None) -> Config:
    if path is None and Path("config.yaml").is_file():
        path = "config.yaml"
    return load_config(path)


def cmd_serve(args: argparse.Namespace) -> int:
    from server.app import create_app

    cfg = _load(args.config)
    # Frames are produced and processed in threads that share the GIL: with Python's default 5 ms
    # switch interval a frame could wait that long for its turn. 0.5 ms keeps latency low.
    sys.setswitchinterval(0.0005)
    host = args.host or cfg.server.host
    port = cfg.server.port if args.port is None else args.port
    app = create_app(cfg, config_path=Path(args.config) if args.config else (
        Path("config.yaml") if Path("config.yaml").is_file() else None))
    shown = f"[{host}]" if ":" in host else host
    print(f"handtrack: status page http://{shown}:{port}/  API docs http://{shown}:{port}/docs  "
          f"(source: {cfg.source.kind})", flush=True)
    return _run(app, cfg, host, port, args.log_level)


def _run(app: Any, cfg: Config, host: str, port: int, log_level: str) -> int:
    import uvicorn

    # The WebSocket ping catches clients that stopped reading: no pong within the timeout, closed.
    uvicorn.run(app, host=host, port=port, log_level=log_level, ws="websockets-sansio",
                ws_per_message_deflate=False,  # small JSON messages: compression costs more CPU than it saves bytes
                ws_ping_interval=cfg.server.client_timeout_s, ws_ping_timeout=cfg.server.client_timeout_s,
                ws_max_size=cfg.server.max_body_bytes, h11_max_incomplete_event_size=cfg.server.max_body_bytes)
    return 0


def cmd_fuse(args: argparse.Namespace) -> int:
    from pipeline.config import apply_patch
    from pipeline.fusegraph import build_fuse_graph
    from server.app import create_app

    cfg = _load(args.config)
    if not cfg.fuse.cameras:
        raise ConfigError([{"loc": "fuse.cameras", "msg": "list the cameras to fuse (their camera.name)"}])
    # The fusion reads and writes Zenoh; its outputs are handtrack/<fuse.name>/...
    cfg = apply_patch(cfg, {"zenoh": {"enabled": True}, "camera": {"name": cfg.fuse.name}})
    host = args.host or cfg.server.host
    port = cfg.server.port if args.port is None else args.port
    app = create_app(cfg, build_fuse_graph(cfg), config_path=Path(args.config) if args.config else None)
    shown = f"[{host}]" if ":" in host else host
    print(f"handtrack: fusing {', '.join(c.name for c in cfg.fuse.cameras)} -> handtrack/{cfg.fuse.name}/"
          f"hand_followed; API http://{shown}:{port}/api/health", flush=True)
    return _run(app, cfg, host, port, args.log_level)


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

    n = track(args.recording, args.out, cfg, progress, mcap=args.mcap)
    dt = time.perf_counter() - t0
    if sys.stderr.isatty():
        print("\r", end="", file=sys.stderr)
    also = f" and {args.mcap}" if args.mcap else ""
    print(f"handtrack: {n} frames -> {args.out}{also} in {dt:.2f} s ({n / dt:.0f} frames/s)", file=sys.stderr)
    return 0


def cmd_synth(args: argparse.Namespace) -> int:
    from pipeline.recording import save_recording
    from pipeline.sources.synthetic import synth_recording

    cfg = _load(args.config)
    t0 = time.perf_counter()
    if args.episode is not None:
        from pipeline.recording import Recording
        from pipeline.sources.episodes import Episode

        ep = Episode(args.seed, args.episode, args.resolution, cfg.source.fps)
        rec = Recording.from_frames([ep.render(i)[0] for i in range(args.frames)])
        robot = ", ".join(f"{v:.3f}" for v in ep.robot_c)
        drawn = ", ".join(f"{k}={v}" for k, v in ep.conditions.items())
        what = f"random episode {args.episode} (seed {args.seed}; robot.position_m [{robot}]; {drawn})"
    else:
        rec = synth_recording(args.scenario, args.frames, args.seed, args.resolution, cfg.source.fps,
                              cfg.robot.camera_position_m)
        what = f"'{args.scenario}' (seed {args.seed})"
    save_recording(rec, args.out)
    print(f"handtrack: {len(rec)} {args.resolution} frames of {what} -> {args.out} "
          f"in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


class Progress:
    """A one-line progress bar on a terminal; plain lines otherwise (CI logs)."""

    def __init__(self, total: int, stream: TextIO = sys.stderr):
        self.total = max(total, 1)
        self.stream = stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()

    def __call__(self, text: str) -> None:
        done = int(text.split("/", 1)[0]) if text[:1].isdigit() else 0
        frac = min(done / self.total, 1.0)
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        line = f"[{bar}] {100 * frac:3.0f}% {time.perf_counter() - self.t0:5.0f} s  {text.split(' ', 1)[-1]}"
        if self.tty:
            print(f"\r{line[:110]:<110}", end="", file=self.stream, flush=True)
        else:
            print(line, file=self.stream, flush=True)

    def close(self) -> None:
        if self.tty:
            print(file=self.stream)


def _multicam(args: argparse.Namespace, cfg: Config) -> int:
    import json

    from pipeline.multicam import markdown, run_multicam

    paths = [p.strip() for p in args.multicam.split(",") if p.strip()]
    bar = Progress(len(paths) * args.seeds)
    try:
        res = run_multicam(paths, args.frames or 150, args.seeds, cfg, jobs=args.jobs, progress=bar)
    except (ValueError, ConfigError) as exc:
        bar.close()
        print(f"handtrack: error: {exc}", file=sys.stderr)
        return 2
    bar.close()
    print(markdown(res))
    if args.report:
        out = Path(args.report)
        out.mkdir(parents=True, exist_ok=True)
        (out / "multicam.json").write_text(json.dumps(res, indent=2) + "\n")
        (out / "multicam.md").write_text(markdown(res) + "\n")
        print(f"\nreport: {out}/multicam.md and multicam.json", file=sys.stderr)
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from pipeline.evaluate import run_eval, table

    cfg = _load(args.config)
    if args.multicam:
        return _multicam(args, cfg)
    scenarios = args.scenarios or ("none" if args.random else "all")
    n = 0 if scenarios == "none" else len(SCENARIOS) if scenarios == "all" else len(
        [s for s in scenarios.split(",") if s.strip()])
    bar = Progress(n * args.seeds + (args.random or 0))
    only = [int(x) for x in args.episodes.split(",")] if args.episodes else None
    try:
        rows, random = run_eval(scenarios, args.frames, args.seeds, cfg, Path(args.report) if args.report else None,
                                progress=bar, random_episodes=args.random, random_seed=args.seed,
                                jobs=args.jobs, only=only, sensor=args.sensor)
    except ValueError as exc:
        bar.close()
        print(f"handtrack: error: {exc}", file=sys.stderr)
        return 2
    bar.close()
    if rows:
        print(table(rows))
    missed = [r for r in rows if not r.met]
    if random is not None:
        from pipeline.suite import markdown

        print(markdown(random).split("### By condition")[0].rstrip())
    if args.report:
        print(f"\nreport: {args.report}/report.md and report.json" + (", one PNG per scenario" if rows else ""),
              file=sys.stderr)
    if rows:
        print(f"targets: {len(rows) - len(missed)}/{len(rows)} rows met" +
              (": missed " + ", ".join(f"{r.scenario}/{r.selector}" for r in missed) if missed else ""),
              file=sys.stderr)
    if random is not None:
        miss = [t for t in random["targets"] if t["met"] is False]
        print(f"random suite: {len(random['targets']) - len(miss)}/{len(random['targets'])} targets met" +
              (": missed " + ", ".join(t["metric"] for t in miss) if miss else ""), file=sys.stderr)
    return 0


def cmd_skin(args: argparse.Namespace) -> int:
    from pipeline.photos import PhotoError, run_photos

    cfg = _load(args.config)

    def progress(text: str) -> None:
        print(f"skin: {text}", file=sys.stderr, flush=True)

    try:
        summary = run_photos(args.images, Path(args.out), cfg, args.calibrate,
                             Path(args.truth) if args.truth else None, progress)
    except PhotoError as exc:
        print(f"handtrack: error: {exc}", file=sys.stderr)
        return 2
    what = cfg.skin.color_space + (f", calibrated from faces in {summary['calibrated_images']} of "
                                   f"{summary['images']} images" if args.calibrate == "auto" else "")
    print(f"handtrack: {summary['images']} masks -> {args.out} ({what})", file=sys.stderr)
    if "scores" in summary:
        s, k = summary["scores"], summary["kovac_scores"]
        print("| test | precision | recall | F1 |\n|---|---|---|---|")
        print(f"| {what} | {s['precision']:.3f} | {s['recall']:.3f} | {s['f1']:.3f} |")
        print(f"| Kovac et al. 2003 RGB rule | {k['precision']:.3f} | {k['recall']:.3f} | {k['f1']:.3f} |")
    if args.json:
        import json

        Path(args.json).write_text(json.dumps(summary, indent=2))
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from pipeline.bench import report, run_bench, write
    from server.latency import measure_latency

    def progress(text: str) -> None:
        print(f"bench: {text}", file=sys.stderr, flush=True)

    latency = None if args.no_latency else (lambda: measure_latency(seconds=args.latency_seconds))
    result = run_bench(args.frames, progress=progress, latency=latency)
    if not args.no_live:
        from server.livecost import measure_live

        progress("the live path: serve replaying VGA at 30 Hz (1 and 20 clients), track, the floor")
        result["live"] = measure_live(args.frames, seconds=args.live_seconds)
    try:
        import zenoh  # noqa: F401
    except ImportError:
        progress("no eclipse-zenoh: the Zenoh latency is not measured")
    else:
        from server.livecost import zenoh_latencies

        progress(f"Zenoh: from the server's publish to a subscriber on loopback ({args.zenoh_seconds:g} s replaying, "
                 f"{args.zenoh_seconds:g} s with the synthetic scene)")
        result["zenoh"] = zenoh_latencies(args.frames, args.zenoh_seconds)
    if not args.no_demo:
        from server.livecost import CHROMIUM, demo_rate

        if Path(CHROMIUM).exists():
            progress(f"the demo (synthetic scene) with the status page open in Chromium, {args.demo_seconds:g} s")
            result["demo"] = demo_rate(args.demo_seconds)
        else:
            progress(f"no {CHROMIUM}: the demo-with-page rate is not measured")
    text = report(result)
    print(text)
    write(result, Path(args.out))
    print(f"bench: wrote {args.out}", file=sys.stderr)
    return 0


def cmd_convert(args: argparse.Namespace) -> int:
    from pipeline.recording import save_recording
    from pipeline.sources.rosbag import list_bag, load_bag

    cfg = _load(args.config)
    if args.list:
        print(list_bag(args.bag, cfg))
        return 0
    if not args.out:
        raise RuntimeError("convert: --out FILE.npz is required (or --list)")
    t0 = time.perf_counter()
    notes: list[str] = []
    rec = load_bag(args.bag, cfg, notes=notes)
    for n in notes:
        print(f"handtrack: {n}", file=sys.stderr)
    save_recording(rec, args.out)
    skel = "with" if rec.skeleton is not None else "without"
    print(f"handtrack: {len(rec)} frames {rec.rgb.shape[2]}x{rec.rgb.shape[1]} {skel} skeleton -> {args.out} "
          f"in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    from pipeline.graph import make_source
    from pipeline.messages import frame_problem
    from pipeline.recording import Recording, save_recording

    cfg = _load(args.config)
    source = make_source(cfg)
    frames = []
    source.open()
    try:
        period = source.period_s()
        t_end = time.monotonic() + args.seconds
        next_t = time.monotonic()
        while time.monotonic() < t_end:
            frame = source.read()
            if frame is None:
                break
            if frame_problem(frame) is None:
                frames.append(frame)
            if period:
                next_t += period
                time.sleep(max(next_t - time.monotonic(), 0))
    except KeyboardInterrupt:
        pass
    finally:
        source.close()
    if not args.out and not args.mcap:
        raise RuntimeError("record: --out FILE.npz and/or --mcap FILE.mcap is required")
    if not frames:
        raise RuntimeError(f"record: no usable frame came from {cfg.source.kind}")
    rec = Recording.from_frames(frames)
    if args.out:
        save_recording(rec, args.out)
    if args.mcap:
        # The same channels as the live Foxglove server: the recorded frames through the tracker.
        import asyncio

        from pipeline.offline import run_offline

        asyncio.run(run_offline(rec, cfg, mcap=args.mcap))
    outs = " and ".join(x for x in (args.out, args.mcap) if x)
    print(f"handtrack: recorded {len(frames)} frames from {cfg.source.kind} -> {outs}", file=sys.stderr)
    return 0


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError("must be at least 1")
    return value


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="handtrack", description="Real-time 3D hand tracking for robot hand-over.")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("serve", help="run the server (source and thresholds from the config)")
    s.add_argument("--config", help="config file (default: ./config.yaml if present, else built-in defaults)")
    s.add_argument("--host", default=None, help="bind address (default: server.host, 127.0.0.1)")
    s.add_argument("--port", type=int, default=None, help="port (default: server.port, 8000)")
    s.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    s.set_defaults(fn=cmd_serve)

    f = sub.add_parser("fuse", help="fuse several cameras' outputs over Zenoh into handtrack/<fuse.name>/"
                       "hand_followed (same WebSocket, REST and rosbridge API as serve)")
    f.add_argument("--config", help="config file (fuse.cameras, zenoh.*, robot.base_frame_id)")
    f.add_argument("--host", default=None, help="bind address (default: server.host)")
    f.add_argument("--port", type=int, default=None, help="port (default: server.port)")
    f.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    f.set_defaults(fn=cmd_fuse)

    t = sub.add_parser("track", help="run the graph offline on a recording: one JSON line per frame")
    t.add_argument("recording", help=".npz recording")
    t.add_argument("--out", required=True, help="output .jsonl")
    t.add_argument("--mcap", help="also write every frame's Foxglove channels (image, cloud, scene, tf) to "
                   "this MCAP file")
    t.add_argument("--config", help="config file")
    t.set_defaults(fn=cmd_track)

    y = sub.add_parser("synth", help="write a synthetic recording with ground truth")
    y.add_argument("--scenario", default="handover", choices=list(ALL_SCENARIOS))
    y.add_argument("--episode", type=int, default=None, help="a random-suite episode instead (with --seed)")
    y.add_argument("--frames", type=_positive, default=150)
    y.add_argument("--seed", type=int, default=0)
    y.add_argument("--resolution", default="vga", choices=["vga", "qvga"])
    y.add_argument("--out", required=True, help="output .npz")
    y.add_argument("--config", help="config file (robot position, frame rate)")
    y.set_defaults(fn=cmd_synth)

    e = sub.add_parser("eval", help="score the graph on the synthetic scenarios against ground truth")
    e.add_argument("--scenarios", default=None, help="all (the default without --random), none, or a "
                   "comma-separated list")
    e.add_argument("--frames", type=_positive, default=None, help="frames per scenario and seed (300), or per "
                   "random episode (90)")
    e.add_argument("--seeds", type=_positive, default=3, help="seeds 0..K-1 per scenario")
    e.add_argument("--random", type=_positive, default=None, metavar="N",
                   help="also score N random episodes (the random scene suite)")
    e.add_argument("--seed", type=int, default=0, help="seed of the random suite")
    e.add_argument("--episodes", default=None, help="only these random episodes (comma-separated indices)")
    e.add_argument("--sensor", default="as_rendered", choices=list(SENSORS),
                   help="degrade the random episodes' frames: " + "; ".join(f"{k}: {v}" for k, v in SENSORS.items()))
    e.add_argument("--jobs", type=_positive, default=None, help="worker processes (default: cores)")
    e.add_argument("--multicam", nargs="?", const="docs/multicam/cam0.yaml,docs/multicam/cam1.yaml", default=None,
                   metavar="CONFIGS", help="instead: several cameras on one shared world (comma-separated camera "
                   "configs; default the two-camera example), each alone and fused (fuse.* from --config); "
                   "--frames per seed (150), --seeds")
    e.add_argument("--config", help="config file")
    e.add_argument("--report", help="directory for report.json, report.md and the plots")
    e.set_defaults(fn=cmd_eval)

    k = sub.add_parser("skin", help="the configured colour test on photographs: one mask PNG per image")
    k.add_argument("images", nargs="+", help="image files (PNG, JPEG, ...) or directories of them")
    k.add_argument("--out", required=True, help="directory for the masks (same stem, 255 = skin)")
    k.add_argument("--config", help="config file (skin.*)")
    k.add_argument("--calibrate", choices=["auto", "none"], default="none",
                   help="auto: learn each person's skin from the faces found in the photo first")
    k.add_argument("--truth", help="directory of true masks (same stem, > 127 = skin): print precision/recall/F1")
    k.add_argument("--json", help="also write the per-image results and scores to this file")
    k.set_defaults(fn=cmd_skin)

    b = sub.add_parser("bench", help="time every node and the whole graph against a floor and a baseline")
    b.add_argument("--frames", type=_positive, default=90, help="recorded synthetic frames per case")
    b.add_argument("--out", default="bench.json", help="where to write the results (JSON)")
    b.add_argument("--no-latency", action="store_true", help="skip the capture-to-client latency run")
    b.add_argument("--latency-seconds", type=float, default=5.0, help="seconds per client count")
    b.add_argument("--no-live", action="store_true", help="skip the live-path CPU run (serve, track)")
    b.add_argument("--live-seconds", type=float, default=10.0, help="seconds of CPU measurement per client count")
    b.add_argument("--zenoh-seconds", type=float, default=20.0,
                   help="seconds of Zenoh latency measurement per source (30 messages a second)")
    b.add_argument("--no-demo", action="store_true", help="skip the demo-with-the-page-open rate (Chromium)")
    b.add_argument("--demo-seconds", type=float, default=60.0, help="seconds of the demo-with-page run")
    b.set_defaults(fn=cmd_bench)

    c = sub.add_parser("convert", help="convert a ROS 1/ROS 2/MCAP bag to the .npz recording format")
    c.add_argument("bag", help=".bag file, or a ROS 2 bag directory (.db3 or .mcap)")
    c.add_argument("--out", help="output .npz")
    c.add_argument("--list", action="store_true", help="print the bag's topics (type, count, encoding) and "
                   "which would be used, then exit")
    c.add_argument("--config", help="config file (source.topics, source.frames, robot)")
    c.set_defaults(fn=cmd_convert)

    r = sub.add_parser("record", help="record what the configured source delivers to a .npz")
    r.add_argument("--out", help="output .npz")
    r.add_argument("--mcap", help="also (or only) the Foxglove channels of the recorded frames, as MCAP")
    r.add_argument("--seconds", type=float, default=10.0, help="how long (Ctrl-C stops early)")
    r.add_argument("--config", help="config file (the source)")
    r.set_defaults(fn=cmd_record)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    logging.getLogger("httpx").setLevel(logging.WARNING)
    try:
        return int(args.fn(args))
    except (ConfigError, RecordingError, OSError, RuntimeError) as exc:
        print(f"handtrack: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
