"""Multi-camera evaluation: one shared synthetic world, each camera's graph, the fusion, scored.

Each camera config (``source.shared_world``, a ``robot.base_from_camera`` each, ``output.frame:
base``) renders the same scenario and seed from its own pose; its recording runs through the
tracking graph offline, its ``/hand_followed`` messages (base frame) feed ``FuseCore`` in stamp
order exactly as ``handtrack fuse`` would receive them, and every stream is scored against one
truth: the palm of the person's reaching (left) hand while at least one camera sees it
(``MIN_VISIBLE_PX_VGA`` pixels). So a single camera whose view the robot's arm blocks loses
availability there, and the fused stream is scored on the same frames.

``availability_pct`` is the single-camera scorer's (any estimate while the hand is visible);
``on_hand_pct`` counts only estimates within ``ON_HAND_M`` of the palm, so a camera that shows
the other hand while the reaching one is hidden from it gets no credit: the targets use it.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.config import Config, apply_patch, load_config
from pipeline.evaluate import error_stats, positions, run_jobs
from pipeline.fuse import FuseCore, report_from_message
from pipeline.offline import run_offline
from pipeline.recording import Recording
from pipeline.sources.scenes import MIN_VISIBLE_PX_VGA, J, SyntheticScene

DEFAULT_CAMERAS = ("docs/multicam/cam0.yaml", "docs/multicam/cam1.yaml")
TARGET_AVAIL_PCT = 99.0
ON_HAND_M = 0.10  # the original's 10 cm: farther than this from the palm is not this hand


def _camera_run(cfg_json: dict[str, Any], frames: int, seed: int) -> dict[str, Any]:
    """Render one camera's view of the shared world and track it (a process-pool job)."""
    cfg = Config.model_validate(cfg_json)
    sc = cfg.source
    b = cfg.robot.base_from_camera
    scene = SyntheticScene(sc.scenario, sc.resolution, seed, sc.fps, cfg.robot.camera_position_m,
                           (b.translation_m, b.rotation_xyzw))
    out, seen, palm = [], [], []
    min_px = MIN_VISIBLE_PX_VGA * (scene.renderer.width / 640) ** 2
    for i in range(frames):
        out.append(scene.render(i))
        seen.append(scene.seen.get("hand:0:left", 0) >= min_px)
        palm.append(scene.scenario.joints(i / sc.fps)[J["left_hand"]])  # the world is the base frame
    rec = Recording.from_frames(out)
    run = asyncio.run(run_offline(rec, apply_patch(cfg, {"output": {"frame": "base"}}), ("/hand_followed",)))
    return {"messages": run.messages["/hand_followed"], "seen": np.asarray(seen), "palm": np.asarray(palm)}


def fuse_runs(names: Sequence[str], runs: Sequence[dict[str, Any]], cfg: Config) -> np.ndarray:
    """(N,3) fused positions: every camera's message of frame i fed to the fusion in turn, the
    fused hand after the last of them kept for frame i (NaN: none)."""
    fcfg = apply_patch(cfg, {"fuse": {"cameras": list(names)}})
    core = FuseCore()
    n = len(runs[0]["messages"])
    est = np.full((n, 3), np.nan)
    for i in range(n):
        last = None
        for name, run in zip(names, runs, strict=True):
            msg = run["messages"][i]
            if msg is None:
                continue
            f = core.update(report_from_message(name, msg, float(msg["stamp"]), fcfg), fcfg.fuse)
            last = f if f is not None else last
        if last is not None and last.position is not None:
            est[i] = last.position
    return est


def _round(d: dict[str, float]) -> dict[str, float | None]:
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}


def run_multicam(camera_paths: Sequence[str], frames: int, seeds: int, config: Config,
                 jobs: int | None = None, progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Score each camera alone and the fusion on seeds 0..seeds-1 (``frames`` each)."""
    cams = [load_config(p) for p in camera_paths]
    names = [c.camera.name for c in cams]
    if len(set(names)) != len(names):
        raise ValueError(f"camera names must differ: {names}")
    for p, c in zip(camera_paths, cams, strict=True):
        if c.source.kind != "synthetic" or not c.source.shared_world:
            raise ValueError(f"{p}: a multi-camera scene needs source.kind synthetic and source.shared_world true")
    calls = [(c.model_dump(mode="json"), frames, seed) for seed in range(seeds) for c in cams]

    def done(k: int, args: tuple[Any, ...]) -> None:
        if progress is not None:
            progress(f"{k}/{len(calls)} camera runs")

    results = run_jobs(_camera_run, calls, jobs, done)
    per: dict[str, list[np.ndarray]] = {n: [] for n in [*names, "fused"]}
    truth, hidden = [], {n: 0 for n in names}
    for s in range(seeds):
        runs = results[s * len(cams):(s + 1) * len(cams)]
        seen_any = np.any([r["seen"] for r in runs], axis=0)
        gt = np.where(seen_any[:, None], runs[0]["palm"], np.nan)
        truth.append(gt)
        for name, r in zip(names, runs, strict=True):
            per[name].append(positions(r["messages"]))
            hidden[name] += int((seen_any & ~r["seen"]).sum())
        per["fused"].append(fuse_runs(names, runs, config))
    gt_all = np.concatenate(truth)
    visible = int(np.isfinite(gt_all).all(axis=1).sum())
    streams = {n: _round(error_stats(np.concatenate(v), gt_all)) for n, v in per.items()}
    for n, v in per.items():
        err = np.linalg.norm(np.concatenate(v) - gt_all, axis=1)  # NaN where either is missing
        streams[n]["on_hand_pct"] = round(100.0 * float((err <= ON_HAND_M).sum()) / visible, 2) if visible else None
    for n in names:
        streams[n]["hidden_pct"] = round(100.0 * hidden[n] / visible, 2) if visible else None
    best = max(names, key=lambda n: (streams[n]["on_hand_pct"] or 0.0, -(streams[n]["median_cm"] or 1e9)))
    f, b = streams["fused"], streams[best]
    targets = [
        {"metric": "fused on_hand_pct", "target": f">= {TARGET_AVAIL_PCT}", "value": f["on_hand_pct"],
         "met": bool((f["on_hand_pct"] or 0.0) >= TARGET_AVAIL_PCT)},
        {"metric": f"best single camera's on_hand_pct ({best})", "target": f"< {TARGET_AVAIL_PCT} (the scene "
         "must hide the hand from every camera at some time)", "value": b["on_hand_pct"],
         "met": bool((b["on_hand_pct"] or 0.0) < TARGET_AVAIL_PCT)},
        {"metric": "fused median_cm <= best single camera's", "target": f"<= {b['median_cm']} ({best})",
         "value": f["median_cm"], "met": bool(f["median_cm"] is not None and b["median_cm"] is not None
         and f["median_cm"] <= b["median_cm"])},
    ]
    return {"scenario": cams[0].source.scenario, "cameras": names, "configs": [str(Path(p)) for p in camera_paths],
            "seeds": seeds, "frames": frames, "visible_frames": visible, "streams": streams,
            "best_single": best, "targets": targets}


def markdown(res: dict[str, Any]) -> str:
    lines = [f"Multi-camera `{res['scenario']}` ({len(res['cameras'])} cameras, {res['seeds']} seeds x "
             f"{res['frames']} frames, {res['visible_frames']} frames with the hand visible to some camera)", "",
             "| stream | on the hand % | median cm | p95 cm | avail % (any estimate) | hand hidden from it % |",
             "|---|---|---|---|---|---|"]
    for name, s in res["streams"].items():
        lines.append(f"| {name} | {s['on_hand_pct']} | {s['median_cm']} | {s['p95_cm']} | {s['availability_pct']} | "
                     f"{s.get('hidden_pct', '')} |")
    lines.append("")
    for t in res["targets"]:
        lines.append(f"- {t['metric']}: {t['value']} (target {t['target']}): {'met' if t['met'] else 'MISSED'}")
    return "\n".join(lines)
