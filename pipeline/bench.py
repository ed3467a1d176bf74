"""``handtrack bench``: per-node and whole-graph cost per frame, against a floor and a baseline.

All figures come from one run on the same recorded synthetic frames, in one process on one core
(OpenCV limited to one thread), so ratios are meaningful on a shared, noisy machine:

- per node alone (skeleton, skin, selector, publisher formatting, face detector on its frames)
  and the whole main path (the sum, frame by frame), p50/p99 ms and the rate it allows;
- the floor: one colour conversion plus one threshold of the full frame with OpenCV, the least
  any colour-based detector must do; our main path as a multiple of it;
- the baseline: the original's straightforward approach (threshold the whole frame, no depth
  segmentation first, cluster every skin point with a kd-tree) as a multiple of ours;
- the search region's saving (Kalman ROI on vs off; the original measured 7 %).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from pipeline.bus import Bus
from pipeline.config import Config, apply_patch
from pipeline.evaluate import machine
from pipeline.messages import Frame
from pipeline.publish import object_message, pose_message
from pipeline.recording import Recording
from pipeline.select import SelectorNode
from pipeline.skeleton import SkeletonNode
from pipeline.skin.depth import back_project
from pipeline.skin.facedetect import FaceDetectorNode
from pipeline.skin.node import SkinNode
from pipeline.sources.synthetic import synth_recording

# The original's Table 1 (Hz, VGA / QVGA), for the README: hand detection with depth
# segmentation, and with the skeleton fusion without depth segmentation.
ORIGINAL_HZ = {
    ("normrg", True): (27.28, 24.68), ("normrg", False): (3.62, 21.74),
    ("hsv", True): (29.67, 24.68), ("hsv", False): (11.82, 23.3),
    ("ycbcr", True): (29.42, 29.87), ("ycbcr", False): (7.84, 29.66),
}


def _ms(ts: Sequence[float]) -> dict[str, float]:
    a = np.asarray(ts, dtype=np.float64) * 1000.0
    if a.size == 0:
        return {"p50_ms": float("nan"), "p99_ms": float("nan"), "hz": float("nan")}
    p50 = float(np.percentile(a, 50))
    return {"p50_ms": round(p50, 3), "p99_ms": round(float(np.percentile(a, 99)), 3),
            "hz": round(1000.0 / p50, 1) if p50 > 0 else float("inf")}


@dataclass
class Case:
    resolution: str
    color_space: str
    depth_first: bool
    face_detector: bool
    selector: str
    roi: bool
    nodes: dict[str, dict[str, float]]
    graph: dict[str, float]
    searched_fraction: float

    @property
    def label(self) -> str:
        return (f"{self.resolution} {self.color_space} depth={'on' if self.depth_first else 'off'} "
                f"face={'on' if self.face_detector else 'off'} {self.selector} roi={'on' if self.roi else 'off'}")


def run_case(frames: Sequence[Frame], cfg: Config, resolution: str, repeat: int = 1) -> Case:
    """Run the main path node by node on every frame (after one warm-up pass)."""
    skel, skin, sel, det = SkeletonNode(), SkinNode(), SelectorNode(), FaceDetectorNode()
    det.open()
    bus = Bus()
    times: dict[str, list[float]] = {"skeleton": [], "skin": [], "selector": [], "publish": [], "face_detector": []}
    graph: list[float] = []
    searched: list[float] = []
    for rep in range(repeat + 1):
        faces = None
        for f in frames:
            t0 = time.perf_counter()
            joints = skel.process(cfg, f)
            t1 = time.perf_counter()
            res = skin.process(cfg, f, joints, faces)
            t2 = time.perf_counter()
            pose = sel.process(cfg, res, joints)
            t3 = time.perf_counter()
            bus.publish("/hand_followed", pose_message(pose, "camera"))
            bus.publish("/object", object_message(res, "camera"))
            t4 = time.perf_counter()
            # The detector runs in its own node, off the main path: timed, not added to the graph.
            td = time.perf_counter()
            found = det.process(cfg, f, joints)
            td = time.perf_counter() - td
            if found is not None:
                faces = found
            if rep == 0:
                continue  # warm-up pass: caches, allocator, the Kalman track
            for name, dt in (("skeleton", t1 - t0), ("skin", t2 - t1), ("selector", t3 - t2), ("publish", t4 - t3)):
                times[name].append(dt)
            if found is not None:
                times["face_detector"].append(td)
            graph.append(t4 - t0)
            searched.append(res.searched_px / (f.shape[0] * f.shape[1]))
    return Case(resolution, cfg.skin.color_space, cfg.skin.depth_first, cfg.face.detector.enabled,
                cfg.selector.mode, cfg.track.roi, {k: _ms(v) for k, v in times.items() if v}, _ms(graph),
                round(float(np.mean(searched)), 3))


def floor_cost(frames: Sequence[Frame]) -> dict[str, float]:
    """One full-frame colour conversion plus one threshold, with OpenCV."""
    lo, hi = np.array([30, 135, 80], np.uint8), np.array([255, 180, 135], np.uint8)
    ts = []
    for f in list(frames) * 2:
        t = time.perf_counter()
        ycc = cv2.cvtColor(f.rgb, cv2.COLOR_RGB2YCrCb)
        cv2.inRange(ycc, lo, hi)
        ts.append(time.perf_counter() - t)
    return _ms(ts[len(frames):])


def baseline_cost(frames: Sequence[Frame], cfg: Config) -> dict[str, float]:
    """The original's straightforward approach: threshold the whole frame (no depth segmentation
    first), back-project every skin pixel with depth, and cluster every point with a kd-tree."""
    lo, hi = np.array([30, 135, 80], np.uint8), np.array([255, 180, 135], np.uint8)
    tol = cfg.skin.cluster.tolerance_m
    ts = []
    for f in frames:
        t = time.perf_counter()
        mask = cv2.inRange(cv2.cvtColor(f.rgb, cv2.COLOR_RGB2YCrCb), lo, hi) > 0
        mask &= (f.depth_mm > cfg.skin.depth.near_m * 1000) & (f.depth_mm < cfg.skin.depth.far_m * 1000)
        v, u = np.nonzero(mask)
        pts = back_project(u, v, f.depth_mm[v, u].astype(np.float32) / 1000, f.K)
        pairs = cKDTree(pts).query_pairs(tol, output_type="ndarray")
        n = len(pts)
        g = coo_matrix((np.ones(len(pairs), np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        _, labels = connected_components(g, directed=False)
        sizes = np.bincount(labels)
        for k in np.flatnonzero(sizes >= cfg.skin.cluster.min_points):
            np.median(pts[labels == k], axis=0)
        ts.append(time.perf_counter() - t)
    return _ms(ts)


def run_bench(frames_n: int = 90, seed: int = 0, progress: Callable[[str], None] | None = None,
              latency: Callable[[], dict[str, Any]] | None = None) -> dict[str, Any]:
    cv2.setNumThreads(1)  # one core: OpenCV would otherwise use both
    base = Config()
    recs: dict[str, Recording] = {}
    for res in ("vga", "qvga"):
        if progress:
            progress(f"rendering {frames_n} {res} frames")
        recs[res] = synth_recording("handover", frames_n, seed, res)
    frames = {r: [rec.frame(i) for i in range(len(rec))] for r, rec in recs.items()}

    plan: list[tuple[str, dict[str, Any]]] = []
    for res in ("vga", "qvga"):
        for space in ("ycbcr", "hsv", "normrg", "combined"):
            for depth_first in (True, False):
                plan.append((res, {"skin": {"color_space": space, "depth_first": depth_first}}))
    plan += [("vga", {"face": {"detector": {"enabled": True}}}), ("vga", {"selector": {"mode": "fusion"}}),
             ("vga", {"track": {"roi": False}}), ("qvga", {"track": {"roi": False}})]
    cases = []
    for i, (res, patch) in enumerate(plan):
        cfg = apply_patch(base, patch)
        if progress:
            progress(f"case {i + 1}/{len(plan)}: {res} {json.dumps(patch)}")
        cases.append(run_case(frames[res], cfg, res))
    floor = {r: floor_cost(frames[r]) for r in frames}
    if progress:
        progress("baseline (the original's approach)")
    baseline = {r: baseline_cost(frames[r], base) for r in frames}

    def find(res: str, **kw: Any) -> Case:
        for c in cases:
            if c.resolution == res and all(getattr(c, k) == v for k, v in kw.items()):
                return c
        raise KeyError(kw)

    default = {"color_space": "ycbcr", "depth_first": True, "face_detector": False, "selector": "prox", "roi": True}
    summary: dict[str, Any] = {}
    for res in ("vga", "qvga"):
        ours = find(res, **default)
        no_roi = find(res, **{**default, "roi": False})
        summary[res] = {
            "graph": ours.graph,
            "floor": floor[res],
            "graph_over_floor": round(ours.graph["p50_ms"] / floor[res]["p50_ms"], 2),
            "baseline": baseline[res],
            "baseline_over_graph": round(baseline[res]["p50_ms"] / ours.graph["p50_ms"], 1),
            "roi_saving_pct": round(100 * (1 - ours.graph["p50_ms"] / no_roi.graph["p50_ms"]), 1),
            "roi_searched_fraction": ours.searched_fraction,
        }
    face = find("vga", **{**default, "face_detector": True})
    summary["vga"]["with_face_detector"] = {"graph": face.graph, "detector": face.nodes.get("face_detector")}
    summary["vga"]["fusion"] = find("vga", **{**default, "selector": "fusion"}).graph
    out: dict[str, Any] = {"machine": machine(), "frames": frames_n, "one_core": True, "summary": summary,
                           "cases": [asdict(c) | {"label": c.label} for c in cases]}
    if latency is not None:
        if progress:
            progress("latency through the real server")
        out["latency"] = latency()
    return out


TARGETS = [
    ("VGA prox graph p50 (ms)", lambda r: r["summary"]["vga"]["graph"]["p50_ms"], "<=", 2.0),
    ("VGA prox graph p99 (ms)", lambda r: r["summary"]["vga"]["graph"]["p99_ms"], "<=", 5.0),
    ("VGA main path p99 with face detection (ms)",
     lambda r: r["summary"]["vga"]["with_face_detector"]["graph"]["p99_ms"], "<=", 5.0),
    ("VGA graph / floor", lambda r: r["summary"]["vga"]["graph_over_floor"], "<=", 4.0),
    ("VGA baseline / graph", lambda r: r["summary"]["vga"]["baseline_over_graph"], ">=", 10.0),
    ("latency p99, 1 client (ms)", lambda r: _get(r, "latency", "1", "p99_ms"), "<=", 10.0),
    ("QVGA / VGA main path p50",
     lambda r: r["summary"]["qvga"]["graph"]["p50_ms"] / r["summary"]["vga"]["graph"]["p50_ms"], "<=", 0.6),
    ("live server CPU per frame, 1 client (ms)", lambda r: _get(r, "live", "server", "1", "cpu_ms_per_frame"),
     "<=", 2.0),
    ("live server CPU / floor, 1 client", lambda r: _get(r, "live", "server_over_floor", "1"), "<=", 4.5),
    ("live server CPU per frame, 20 clients (ms)", lambda r: _get(r, "live", "server", "20", "cpu_ms_per_frame"),
     "<=", 3.0),
    ("track per frame (ms)", lambda r: _get(r, "live", "track", "ms_per_frame"), "<=", 2.5),
    ("Zenoh publish to subscriber p99, loopback, camera replay (ms)", lambda r: _get(r, "zenoh", "p99_ms"), "<=", 2.0),
    ("demo with the status page open (Hz, mean over the run)", lambda r: _get(r, "demo", "mean_hz"), ">=", 29.0),
    ("track / (main path compute x 1.5)", lambda r: _get(r, "live", "track", "ms_per_frame")
     / (1.5 * r["summary"]["vga"]["graph"]["p50_ms"]), "<=", 1.0),
]


def _get(r: dict[str, Any], *keys: str) -> float:
    """A figure at ``keys`` in the result, NaN when that part was not measured."""
    v: Any = r
    for k in keys:
        if not isinstance(v, dict) or k not in v:
            return float("nan")
        v = v[k]
    return float(v)


def check(result: dict[str, Any]) -> list[dict[str, Any]]:
    out = []
    for name, get, op, target in TARGETS:
        v = get(result)
        met = bool(np.isfinite(v) and (v <= target if op == "<=" else v >= target))
        out.append({"target": name, "op": op, "value": v, "goal": target, "met": met})
    return out


def report(result: dict[str, Any]) -> str:
    """A terminal/Markdown report: the Table-1 comparison, the summary and the targets."""
    rows = ["| colour space | depth segmentation | ours VGA p50 / p99 ms (Hz) | ours QVGA p50 / p99 ms (Hz) "
            "| original VGA / QVGA Hz |", "|---|---|---|---|---|"]
    for space in ("ycbcr", "hsv", "normrg", "combined"):
        for depth_first in (True, False):
            cells = []
            for res in ("vga", "qvga"):
                c = next(c for c in result["cases"] if c["resolution"] == res and c["color_space"] == space
                         and c["depth_first"] == depth_first and not c["face_detector"] and c["selector"] == "prox"
                         and c["roi"])
                g = c["graph"]
                cells.append(f"{g['p50_ms']:.2f} / {g['p99_ms']:.2f} ({g['hz']:.0f})")
            orig = ORIGINAL_HZ.get((space, depth_first))
            o = f"{orig[0]} / {orig[1]}" if orig else "–"
            rows.append(f"| {space} | {'on' if depth_first else 'off'} | {cells[0]} | {cells[1]} | {o} |")
    s = result["summary"]
    lines = ["\n".join(rows), ""]
    for res in ("vga", "qvga"):
        x = s[res]
        lines.append(f"- {res.upper()}: main path {x['graph']['p50_ms']:.2f} / {x['graph']['p99_ms']:.2f} ms "
                     f"(p50/p99); floor (1 conversion + 1 threshold) {x['floor']['p50_ms']:.2f} ms -> "
                     f"{x['graph_over_floor']:.2f}x floor; original-style baseline {x['baseline']['p50_ms']:.1f} ms "
                     f"-> {x['baseline_over_graph']:.1f}x slower than ours; search region saves "
                     f"{x['roi_saving_pct']:.0f} % (searches {100 * x['roi_searched_fraction']:.0f} % of the frame)")
    f = s["vga"]["with_face_detector"]
    det = f["detector"] or {}
    lines.append(f"- VGA with the Haar face detector on (its own node, every 6th frame): main path "
                 f"{f['graph']['p50_ms']:.2f} / {f['graph']['p99_ms']:.2f} ms; the detector itself "
                 f"{det.get('p50_ms', float('nan')):.1f} / {det.get('p99_ms', float('nan')):.1f} ms per run")
    lines.append(f"- VGA fusion selector: main path {s['vga']['fusion']['p50_ms']:.2f} / "
                 f"{s['vga']['fusion']['p99_ms']:.2f} ms")
    lat = result.get("latency")
    if lat:
        for k, v in lat.items():
            lines.append(f"- capture to client latency, {k} client(s): p50 {v['p50_ms']:.2f} ms, p99 "
                         f"{v['p99_ms']:.2f} ms over {v['messages']} messages")
    live = result.get("live")
    if live:
        srv, tr = live["server"], live["track"]
        for k, v in srv.items():
            lines.append(f"- live server (replay VGA at 30 Hz, {k} client(s)): {v['cpu_ms_per_frame']:.2f} ms CPU per "
                         f"published frame, whole process ({live['server_over_floor'][k]:.1f}x the floor of "
                         f"{live['floor']['p50_ms']:.2f} ms), {v['published_hz']:.1f} Hz published")
        lines.append(f"- `track` on the same recording: {tr['ms_per_frame']:.2f} ms per frame ({tr['fps']:.0f} "
                     f"frames/s, {live['track_over_floor']:.1f}x the floor)")
        comp = live.get("compute")
        if comp:
            lines.append(f"- the nodes' compute on the same frames, CPU per frame p50: back to back "
                         f"{comp['back_to_back']['p50_ms']:.2f} ms, paced at 30 Hz with the core idle between "
                         f"frames (as live) {comp['paced']['p50_ms']:.2f} ms ({comp['paced_over_back_to_back']:.2f}x)")
    zen = result.get("zenoh")
    if zen:
        lines.append(f"- Zenoh, from the server's publish to a subscriber on loopback, the server replaying VGA at "
                     f"30 Hz (a camera's feed): p50 {zen['p50_ms']:.2f} ms, p99 {zen['p99_ms']:.2f} ms over "
                     f"{zen['messages']} messages")
        syn = zen.get("synthetic")
        if syn:
            lines.append(f"- Zenoh, the same with the synthetic scene rendered on the same two cores: p50 "
                         f"{syn['p50_ms']:.2f} ms, p99 {syn['p99_ms']:.2f} ms over {syn['messages']} messages")
    demo = result.get("demo")
    if demo:
        lines.append(f"- the demo (synthetic scene, rendered live) with the status page open in Chromium: "
                     f"{demo['mean_hz']:.2f} Hz over {demo['seconds']:.0f} s (slowest second {demo['min_hz_1s']:.1f} "
                     f"Hz); the server with its render worker used {demo['server_cpu_pct']:.0f} % of one core")
    m = result["machine"]
    lines.append(f"- machine: {m['cpu']}, {m['cores']} cores (benchmark on one), Python {m['python']}, "
                 f"{result['frames']} frames per case")
    lines += ["", "| target | goal | measured | |", "|---|---|---|---|"]
    for t in check(result):
        verdict = "met" if t["met"] else "MISSED"
        lines.append(f"| {t['target']} | {t['op']} {t['goal']} | {t['value']:.2f} | {verdict} |")
    return "\n".join(lines)


def write(result: dict[str, Any], path: Path) -> None:
    result = dict(result)
    result["targets"] = check(result)
    path.write_text(json.dumps(result, indent=2))
