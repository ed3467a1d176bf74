"""What the live path costs, measured from outside: ``handtrack serve`` in a subprocess replaying a
VGA recording at 30 Hz, N WebSocket clients on ``/ws/hand``; CPU time (user + system) of the
whole server process tree per published frame, read from /proc through psutil. Also ``track``
over the same recording (wall clock per frame, loading excluded) and the floor (one colour
conversion plus one threshold per frame) on the same frames, so ratios come from one run."""

from __future__ import annotations

import asyncio
import json
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import psutil

from server.latency import free_port, served


def replay_source(recording: Path) -> dict[str, Any]:
    """The ``source`` config that replays ``recording`` at 30 Hz, looped, as a camera feeds it."""
    return {"kind": "replay", "path": str(recording), "loop": True, "realtime": True}


@contextmanager
def handover_recording(frames: int) -> Iterator[tuple[Any, Path]]:
    """The synthetic ``handover`` scene, ``frames`` VGA frames, rendered once and saved to a
    temporary file: (the recording, its path), removed on exit."""
    from pipeline.recording import save_recording
    from pipeline.sources.synthetic import synth_recording

    rec = synth_recording("handover", frames, 0, "vga")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "handover_vga.npz"
        save_recording(rec, path)
        yield rec, path


def _tree_cpu_s(proc: psutil.Process) -> float:
    total = 0.0
    for p in [proc, *proc.children(recursive=True)]:
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except psutil.NoSuchProcess:
            pass
    return total


async def _listen(url: str, n: int, seconds: float) -> int:
    from websockets.asyncio.client import connect

    got = 0

    async def one() -> None:
        nonlocal got
        async with connect(url, open_timeout=10, max_queue=None) as ws:
            end = time.monotonic() + seconds
            while (left := end - time.monotonic()) > 0:
                try:
                    await asyncio.wait_for(ws.recv(), timeout=left)
                except TimeoutError:
                    break
                got += 1

    await asyncio.gather(*(one() for _ in range(n)))
    return got


def live_cpu(recording: Path, clients: tuple[int, ...] = (1, 20), seconds: float = 10.0,
             extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Per client count: CPU ms of the server tree per published frame, and the rate it published."""
    import httpx

    cfg = {"source": replay_source(recording), **(extra or {})}
    with served(cfg) as (port, proc):
        base = f"http://127.0.0.1:{port}"
        ps = psutil.Process(proc.pid)
        out: dict[str, Any] = {}
        for n in clients:
            async def run(n: int = n) -> tuple[float, float, int, int]:
                task = asyncio.ensure_future(_listen(f"ws://127.0.0.1:{port}/ws/hand", n, seconds + 2.0))
                await asyncio.sleep(1.0)  # every client connected and receiving
                h0 = (await asyncio.to_thread(httpx.get, f"{base}/api/health")).json()
                c0, t0 = _tree_cpu_s(ps), time.monotonic()
                await asyncio.sleep(seconds)
                c1, t1 = _tree_cpu_s(ps), time.monotonic()
                h1 = (await asyncio.to_thread(httpx.get, f"{base}/api/health")).json()
                got = await task
                frames = h1["nodes"]["publish_hand"]["processed"] - h0["nodes"]["publish_hand"]["processed"]
                return c1 - c0, t1 - t0, frames, got

            cpu, wall, frames, got = asyncio.run(run())
            out[str(n)] = {"cpu_ms_per_frame": round(1000 * cpu / max(frames, 1), 3),
                           "published_hz": round(frames / wall, 2), "cpu_pct": round(100 * cpu / wall, 1),
                           "messages_received": got}
        return out


def track_cost(recording: Path) -> dict[str, Any]:
    """``track`` on the recording (loading excluded): wall ms per frame."""
    from pipeline.config import Config
    from pipeline.offline import track_async
    from pipeline.recording import load_recording

    rec = load_recording(recording)
    cfg = Config()
    asyncio.run(track_async(rec, cfg))  # warm-up: imports, caches
    t = time.perf_counter()
    asyncio.run(track_async(rec, cfg))
    dt = time.perf_counter() - t
    return {"ms_per_frame": round(1000 * dt / len(rec), 3), "fps": round(len(rec) / dt, 1), "frames": len(rec)}


def paced_compute(frames: list[Any], period_s: float = 1 / 30, passes: int = 2) -> dict[str, Any]:
    """The nodes' compute per frame (skeleton, skin, selector; CPU time of this thread) with the
    frames back to back, as the benchmark times them, and paced at the camera's period with the
    thread asleep in between, as live. Paced, the same frame costs more: its working set (code and
    data) has left the caches the machine shares within about 10 ms of not being used (a busy loop
    in the gap instead of the sleep costs the same, README: Benchmark). The live server's CPU per
    frame includes that, which no engine overhead explains."""
    import numpy as np

    from pipeline.config import Config
    from pipeline.select import SelectorNode
    from pipeline.skeleton import SkeletonNode
    from pipeline.skin.node import SkinNode

    cfg = Config()
    out: dict[str, Any] = {}
    for name, gap in (("back_to_back", 0.0), ("paced", period_s), ("back_to_back_again", 0.0)):
        sk, skin, sel = SkeletonNode(), SkinNode(), SelectorNode()
        skin.open()
        cpu: list[float] = []
        for rep in range(passes):
            for f in frames:
                c0 = time.thread_time()
                j = sk.process(cfg, f)
                sel.process(cfg, skin.process(cfg, f, j, None), j)
                if rep:
                    cpu.append(time.thread_time() - c0)
                if gap:
                    time.sleep(gap)
        a = np.asarray(cpu) * 1000.0
        out[name] = {"p50_ms": round(float(np.median(a)), 3), "mean_ms": round(float(a.mean()), 3)}
    # Back to back before and after the paced run (the machine's load drifts): their mean.
    back = round((out["back_to_back"]["p50_ms"] + out.pop("back_to_back_again")["p50_ms"]) / 2, 3)
    out["back_to_back"]["p50_ms"] = back
    out["paced_over_back_to_back"] = round(out["paced"]["p50_ms"] / back, 2)
    return out


def measure_live(frames: int = 90, seconds: float = 10.0, clients: tuple[int, ...] = (1, 20)) -> dict[str, Any]:
    """The live-path figures of ``handtrack bench``: server CPU per frame, ``track``, the floor."""
    import cv2

    from pipeline.bench import floor_cost

    with handover_recording(frames) as (rec, path):
        cv2.setNumThreads(1)
        recorded = [rec.frame(i) for i in range(len(rec))]
        floor = floor_cost(recorded)
        paced = paced_compute(recorded)
        track = track_cost(path)
        live = live_cpu(path, clients, seconds)
    floor_ms = floor["p50_ms"]
    return {"floor": floor, "compute": paced, "track": track, "server": live,
            "server_over_floor": {k: round(v["cpu_ms_per_frame"] / floor_ms, 2) for k, v in live.items()},
            "track_over_floor": round(track["ms_per_frame"] / floor_ms, 2)}


def zenoh_latency(seconds: float = 10.0, recording: Path | None = None) -> dict[str, Any]:
    """From the server's publish to a Zenoh subscriber on loopback: ``handtrack serve`` (replaying
    ``recording`` at 30 Hz like a camera, or with None the synthetic scene rendered in the server's
    own worker, about 80 % of one of the two cores) as a Zenoh peer listening on a loopback port,
    and a client-mode subscriber in this process; latency = receive time - the message's
    ``published`` time (same clock, same machine)."""
    import threading

    import numpy as np
    import zenoh

    ep = f"tcp/127.0.0.1:{free_port()}"
    lat: list[float] = []
    cfg: dict[str, Any] = {"zenoh": {"enabled": True, "mode": "peer", "listen": [ep]}}
    if recording is not None:
        cfg["source"] = replay_source(recording)
    with served(cfg, ready=lambda h: h["state"] == "tracking" and h["zenoh"]["state"] == "connected"):
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", json.dumps([ep]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        lock = threading.Lock()

        def on(sample: Any) -> None:
            now = time.time()
            msg = json.loads(sample.payload.to_bytes())
            with lock:
                lat.append(now - msg["published"])

        session = zenoh.open(conf)
        try:
            sub = session.declare_subscriber("handtrack/*/hand_followed", on)
            time.sleep(1.0)
            with lock:
                lat.clear()  # connection set-up is not latency
            time.sleep(seconds)
            sub.undeclare()
        finally:
            session.close()
    a = np.asarray(lat) * 1000.0
    if a.size == 0:
        raise RuntimeError("no message arrived over Zenoh")
    return {"p50_ms": round(float(np.percentile(a, 50)), 3), "p99_ms": round(float(np.percentile(a, 99)), 3),
            "messages": int(a.size), "source": "replay" if recording is not None else "synthetic"}


def zenoh_latencies(frames: int = 90, seconds: float = 20.0) -> dict[str, Any]:
    """The Zenoh figures of ``handtrack bench``: from a camera's publish (the server replaying a VGA
    recording at 30 Hz, as a camera driver feeds it) and, for comparison, with the synthetic scene
    rendered on the same two cores as the server and the subscriber."""
    with handover_recording(frames) as (_, path):
        camera = zenoh_latency(seconds, path)
    return {**camera, "synthetic": zenoh_latency(seconds)}


CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def demo_rate(seconds: float = 60.0, chromium: str = CHROMIUM) -> dict[str, Any]:
    """The README's first command (the synthetic scene at 30 Hz, default config) with the status
    page open in Chromium (Playwright): the published rate, sampled every second for ``seconds``."""
    import httpx
    from playwright.sync_api import sync_playwright

    with served() as (port, proc):
        base = f"http://127.0.0.1:{port}"
        ps = psutil.Process(proc.pid)
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, args=CHROMIUM_FLAGS)
            page = browser.new_page()
            page.goto(base + "/")
            time.sleep(3.0)  # the page connected and drawing
            h0 = httpx.get(f"{base}/api/health").json()
            c0, t0 = _tree_cpu_s(ps), time.monotonic()
            rates = []
            while time.monotonic() - t0 < seconds:
                time.sleep(1.0)
                rates.append(httpx.get(f"{base}/api/health").json()["nodes"]["publish_hand"]["hz"])
            c1, t1 = _tree_cpu_s(ps), time.monotonic()
            h1 = httpx.get(f"{base}/api/health").json()
            browser.close()
    frames = h1["nodes"]["publish_hand"]["processed"] - h0["nodes"]["publish_hand"]["processed"]
    return {"seconds": round(t1 - t0, 1), "mean_hz": round(frames / (t1 - t0), 2),
            "min_hz_1s": round(min(rates), 2) if rates else float("nan"),
            "server_cpu_ms_per_frame": round(1000 * (c1 - c0) / max(frames, 1), 2),
            "server_cpu_pct": round(100 * (c1 - c0) / (t1 - t0), 1)}


if __name__ == "__main__":
    print(json.dumps(measure_live(), indent=1))
