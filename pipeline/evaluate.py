"""``handtrack eval``: score the whole graph on the scenario library, against exact ground truth.

Each scenario is rendered (deterministic per seed), run through the same graph offline as
``handtrack track`` (lockstep: every frame), once per selector, and scored:

- error: 3D distance of ``/hand_followed`` to the true palm centre, median and p95 (cm), over
  frames where a hand is visible and an estimate was published;
- availability: % of frames with a visible hand that have an estimate;
- false estimates: % of frames without a visible hand that have one;
- face confusions: frames whose output is within 10 cm of a face and more than 10 cm from the hand;
- the same error figures for each branch alone (``/object``; the skeleton hand nearest the robot);
- the selector's counts, and the time each frame spent in the graph (p50/p99).
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import platform
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from pipeline.config import Config, apply_patch
from pipeline.messages import Joints
from pipeline.offline import run_offline
from pipeline.recording import Recording
from pipeline.select import skeleton_hand
from pipeline.sources.scenes import SCENARIOS
from pipeline.sources.synthetic import synth_recording

FACE_RADIUS_M = 0.10
T = TypeVar("T")

# (metric, "<=" or ">=", value) per scenario; every selector is held to them.
TARGETS: dict[str, list[tuple[str, str, float]]] = {
    "handover": [("median_cm", "<=", 1.5), ("p95_cm", "<=", 3.0), ("availability_pct", ">=", 99.0)],
    **{s: [("median_cm", "<=", 2.5), ("availability_pct", ">=", 95.0)]
       for s in ("under_car", "arm_swap", "elbow_as_hand", "frozen_joint")},
    "hand_near_face": [("face_confusions", "<=", 0)],
    "two_people": [("face_confusions", "<=", 0)],
    **{s: [("median_cm", "<=", 3.0), ("availability_pct", ">=", 90.0)]
       for s in ("skin_distractor", "lighting_drift", "fast_motion")},
    "hand_leaves": [("false_pct", "<=", 1.0)],
}


def positions(msgs: Sequence[dict[str, Any] | None]) -> np.ndarray:
    """(N,3) positions of a run's messages, NaN where a frame had none."""
    out = np.full((len(msgs), 3), np.nan)
    for i, m in enumerate(msgs):
        if m is not None and m.get("position") is not None:
            p = m["position"]
            out[i] = (p["x"], p["y"], p["z"])
    return out


def _pct(a: float, b: float) -> float:
    return round(100.0 * a / b, 2) if b else math.nan


def error_stats(est: np.ndarray, gt: np.ndarray) -> dict[str, float]:
    """Median/p95 error (cm) and availability (%) of (N,3) estimates against (N,3) truth."""
    visible = np.isfinite(gt).all(axis=1)
    have = np.isfinite(est).all(axis=1)
    both = visible & have
    err = np.linalg.norm(est[both] - gt[both], axis=1) * 100.0
    return {
        "median_cm": round(float(np.median(err)), 2) if err.size else math.nan,
        "p95_cm": round(float(np.percentile(err, 95)), 2) if err.size else math.nan,
        "availability_pct": _pct(both.sum(), visible.sum()),
        "false_pct": _pct((have & ~visible).sum(), (~visible).sum()),
    }


def face_confusions(est: np.ndarray, gt: np.ndarray, faces: np.ndarray | None) -> int:
    if faces is None:
        return 0
    have = np.isfinite(est).all(axis=1)
    d_face = np.nanmin(np.linalg.norm(faces - est[:, None, :], axis=2), axis=1, initial=np.inf,
                       where=np.isfinite(faces).all(axis=2))
    d_hand = np.where(np.isfinite(gt).all(axis=1), np.linalg.norm(est - gt, axis=1), np.inf)
    return int((have & (d_face <= FACE_RADIUS_M) & (d_hand > FACE_RADIUS_M)).sum())


def skeleton_track(rec: Recording, cfg: Config) -> np.ndarray:
    """The skeleton branch alone: its hand nearest the robot (as the selector would compare)."""
    out = np.full((len(rec), 3), np.nan)
    if rec.skeleton is None:
        return out
    for i in range(len(rec)):
        h = skeleton_hand(Joints(i, 0.0, rec.skeleton[i].astype(np.float64)), cfg.skeleton.hand,
                          cfg.robot.camera_position_m)
        if h is not None:
            out[i] = h
    return out


@dataclass
class Row:
    scenario: str
    selector: str
    frames: int
    seeds: int
    median_cm: float
    p95_cm: float
    availability_pct: float
    false_pct: float
    face_confusions: int
    skin: dict[str, float]
    skeleton: dict[str, float]
    selected: dict[str, int]
    frame_ms_p50: float
    frame_ms_p99: float
    targets: list[dict[str, Any]] = field(default_factory=list)

    @property
    def met(self) -> bool:
        return all(t["met"] for t in self.targets)


@dataclass
class Trace:
    """One scenario/seed run, for the plots: truth, branch outputs and each selector's output."""

    scenario: str
    seed: int
    stamp: np.ndarray
    gt: np.ndarray
    skin: np.ndarray
    skeleton: np.ndarray
    selected: dict[str, np.ndarray]


def check_targets(row: Row) -> list[dict[str, Any]]:
    out = []
    for metric, op, value in TARGETS.get(row.scenario, []):
        got = getattr(row, metric)
        met = bool(np.isfinite(got) and (got <= value if op == "<=" else got >= value))
        out.append({"metric": metric, "op": op, "target": value, "value": got, "met": met})
    return out


def _run_unit(name: str, seed: int, frames: int, cfg_json: dict[str, Any], selectors: Sequence[str],
              resolution: str) -> tuple[dict[str, dict[str, Any]], Trace]:
    """One scenario and seed: render, then track once per selector (a process-pool job)."""
    config = Config.model_validate(cfg_json)
    rec = synth_recording(name, frames, seed, resolution, config.source.fps, config.robot.camera_position_m)
    assert rec.hand_gt is not None
    skel = skeleton_track(rec, config)
    per_sel: dict[str, np.ndarray] = {}
    out: dict[str, dict[str, Any]] = {}
    skin_est = np.full((len(rec), 3), np.nan)
    for sel in selectors:
        cfg = apply_patch(config, {"selector": {"mode": sel}})
        run = asyncio.run(run_offline(rec, cfg, ("/hand_followed", "/object")))
        est = positions(run.messages["/hand_followed"])
        skin_est = positions(run.messages["/object"])
        out[sel] = {"est": est, "gt": rec.hand_gt, "faces": rec.faces_gt, "skin": skin_est, "skel": skel,
                    "times": run.frame_times_s, "selected": run.selected}
        per_sel[sel] = est
    return out, Trace(name, seed, rec.stamp, rec.hand_gt.astype(np.float64), skin_est, skel, per_sel)


def run_jobs(fn: Callable[..., T], calls: Sequence[tuple[Any, ...]], jobs: int | None,
             done: Callable[[int, tuple[Any, ...]], None] | None = None) -> list[T]:
    """``fn(*args)`` for each of ``calls``, in ``jobs`` spawned processes (default: the cores; one:
    in this process), results in the order of ``calls``; ``done(count, args)`` as each finishes."""
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(calls)))
    out: list[Any] = [None] * len(calls)
    if jobs == 1:
        for k, args in enumerate(calls):
            out[k] = fn(*args)
            if done is not None:
                done(k + 1, args)
        return out
    with ProcessPoolExecutor(jobs, mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(fn, *args): k for k, args in enumerate(calls)}
        for n, fut in enumerate(as_completed(futures)):
            k = futures[fut]
            out[k] = fut.result()
            if done is not None:
                done(n + 1, calls[k])
    return out


def evaluate(scenarios: Sequence[str], frames: int, seeds: int, config: Config,
             selectors: Sequence[str] = ("prox", "fusion"), resolution: str = "vga",
             progress: Callable[[str], None] | None = None, jobs: int | None = None) -> tuple[list[Row], list[Trace]]:
    """Score every scenario with every selector; seeds 0..seeds-1, ``frames`` frames each.
    Scenario runs are independent: ``jobs`` processes (default: the cores) share them out."""
    units = [(name, seed) for name in scenarios for seed in range(seeds)]
    total = len(units)
    cfg_json = config.model_dump(mode="json")
    if progress is not None:
        progress(f"0/{total} scenario runs")

    def done(k: int, args: tuple[Any, ...]) -> None:
        if progress is not None:
            progress(f"{k}/{total} {args[0]} seed {args[1]}")

    outs = run_jobs(_run_unit, [(name, seed, frames, cfg_json, selectors, resolution) for name, seed in units],
                    jobs, done)
    results = dict(zip(units, outs, strict=True))
    rows, traces = [], []
    for name in scenarios:
        acc: dict[str, dict[str, list[Any]]] = {s: {"est": [], "gt": [], "faces": [], "skin": [], "skel": [],
                                                    "times": [], "selected": []} for s in selectors}
        for seed in range(seeds):
            per_sel, trace = results[(name, seed)]
            for sel in selectors:
                for key, value in per_sel[sel].items():
                    if key == "times":
                        acc[sel]["times"] += value
                    else:
                        acc[sel][key].append(value)
            traces.append(trace)
        for sel in selectors:
            a = acc[sel]
            est, gt = np.concatenate(a["est"]), np.concatenate(a["gt"]).astype(np.float64)
            faces = (np.concatenate(a["faces"]).astype(np.float64) if all(f is not None for f in a["faces"])
                     else None)
            stats = error_stats(est, gt)
            times_ms = np.asarray(a["times"]) * 1000.0
            selected: dict[str, int] = {}
            for s in a["selected"]:
                for k, v in s.items():
                    selected[k] = selected.get(k, 0) + v
            row = Row(
                scenario=name, selector=sel, frames=frames, seeds=seeds, median_cm=stats["median_cm"],
                p95_cm=stats["p95_cm"], availability_pct=stats["availability_pct"], false_pct=stats["false_pct"],
                face_confusions=face_confusions(est, gt, faces),
                skin=error_stats(np.concatenate(a["skin"]), gt),
                skeleton=error_stats(np.concatenate(a["skel"]), gt),
                selected={k: v for k, v in selected.items() if v or k != "fused"},
                frame_ms_p50=round(float(np.percentile(times_ms, 50)), 2) if times_ms.size else math.nan,
                frame_ms_p99=round(float(np.percentile(times_ms, 99)), 2) if times_ms.size else math.nan,
            )
            row.targets = check_targets(row)
            rows.append(row)
    return rows, traces


def _fmt(v: float) -> str:
    return "–" if not np.isfinite(v) else f"{v:g}"


def table(rows: Sequence[Row]) -> str:
    """The results as a Markdown table."""
    head = ("| scenario | selector | median cm | p95 cm | avail % | false % | face conf. | skin median/avail "
            "| skeleton median/avail | skin:skel:fused | ms p50/p99 | targets |")
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        sel = ":".join(str(r.selected.get(k, 0)) for k in ("skin", "skeleton", "fused"))
        missed = [f"{t['metric']} {t['value']:g} (target {t['op']} {t['target']:g})" for t in r.targets if not t["met"]]
        verdict = "met" if not missed else "**missed**: " + "; ".join(missed)
        if not r.targets:
            verdict = "–"
        lines.append(
            f"| {r.scenario} | {r.selector} | {_fmt(r.median_cm)} | {_fmt(r.p95_cm)} | {_fmt(r.availability_pct)} "
            f"| {_fmt(r.false_pct)} | {r.face_confusions} | {_fmt(r.skin['median_cm'])} / "
            f"{_fmt(r.skin['availability_pct'])} | {_fmt(r.skeleton['median_cm'])} / "
            f"{_fmt(r.skeleton['availability_pct'])} | {sel} | {_fmt(r.frame_ms_p50)} / {_fmt(r.frame_ms_p99)} "
            f"| {verdict} |")
    return "\n".join(lines)


def machine() -> dict[str, Any]:
    import os

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "system": platform.system()}


def plot(traces: Sequence[Trace], out: Path) -> list[Path]:
    """PNG per scenario: error over time per selector, and x/y/z tracks (first seed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    colours = {"prox": "tab:green", "fusion": "tab:purple"}
    for tr in traces:
        if tr.seed != 0:
            continue
        fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
        t = tr.stamp - tr.stamp[0]
        for sel, est in tr.selected.items():
            axes[0].plot(t, np.linalg.norm(est - tr.gt, axis=1) * 100, label=f"/hand_followed ({sel})",
                         color=colours.get(sel), lw=1.2)
        axes[0].plot(t, np.linalg.norm(tr.skin - tr.gt, axis=1) * 100, label="/object (skin)", color="tab:orange",
                     lw=0.8, alpha=0.7)
        axes[0].plot(t, np.linalg.norm(tr.skeleton - tr.gt, axis=1) * 100, label="skeleton hand",
                     color="tab:blue", lw=0.8, alpha=0.7)
        axes[0].set_ylabel("error (cm)")
        axes[0].set_ylim(0, 30)
        axes[0].legend(loc="upper right", fontsize=8)
        axes[0].set_title(f"{tr.scenario} (seed {tr.seed})")
        for k, ax in enumerate(axes[1:]):
            ax.plot(t, tr.gt[:, k], color="black", lw=2, label="ground truth")
            ax.plot(t, tr.skin[:, k], color="tab:orange", lw=1, label="skin")
            ax.plot(t, tr.skeleton[:, k], color="tab:blue", lw=1, label="skeleton")
            for sel, est in tr.selected.items():
                ax.plot(t, est[:, k], color=colours.get(sel), lw=1, ls="--", label=f"selected ({sel})")
            ax.set_ylabel(f"{'xyz'[k]} (m)")
        axes[1].legend(loc="upper right", fontsize=8)
        axes[-1].set_xlabel("time (s)")
        fig.tight_layout()
        path = out / f"{tr.scenario}.png"
        fig.savefig(path, dpi=80)
        plt.close(fig)
        paths.append(path)
    return paths


def write_report(rows: Sequence[Row], traces: Sequence[Trace], out: Path, elapsed_s: float,
                 config: Config, random: dict[str, Any] | None = None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    info = machine()
    data: dict[str, Any] = {"machine": info, "elapsed_s": round(elapsed_s, 1),
                            "rows": [asdict(r) | {"met": r.met} for r in rows],
                            "config": config.model_dump(mode="json")}
    if random is not None:
        data["random"] = random
    (out / "report.json").write_text(json.dumps(data, indent=2, allow_nan=True))
    md = [f"# handtrack evaluation\n\nOn {info['cpu']} ({info['cores']} cores), {elapsed_s:.0f} s.\n"]
    if rows:
        missed = [r for r in rows if not r.met]
        md += [f"## Named scenarios ({rows[0].frames} frames x {rows[0].seeds} seeds per scenario)\n", table(rows), ""]
        md.append("All targets met." if not missed else
                  f"Targets missed in {len(missed)} rows: " + ", ".join(f"{r.scenario}/{r.selector}" for r in missed))
    if random is not None:
        from pipeline.suite import markdown

        md += ["", markdown(random)]
    if rows:
        md += ["", *[f"![{p.stem}]({p.name})" for p in plot(traces, out)]]
    (out / "report.md").write_text("\n".join(md) + "\n")


def run_eval(scenarios: str, frames: int | None, seeds: int, config: Config, report: Path | None,
             progress: Callable[[str], None] | None = None, random_episodes: int | None = None,
             random_seed: int = 0, jobs: int | None = None,
             only: Sequence[int] | None = None,
             sensor: str = "as_rendered") -> tuple[list[Row], dict[str, Any] | None]:
    """The named scenarios (``scenarios``: all, none or a comma-separated list) and, with
    ``random_episodes``, the random suite (its frames degraded as ``sensor`` says: ``suite.SENSORS``);
    writes the report when ``report`` is given."""
    names = [] if scenarios == "none" else list(SCENARIOS) if scenarios == "all" else [
        s.strip() for s in scenarios.split(",") if s.strip()]
    unknown = [s for s in names if s not in SCENARIOS]
    if unknown:
        raise ValueError(f"unknown scenario(s) {', '.join(unknown)}; one of {', '.join(SCENARIOS)}")
    t0 = time.perf_counter()
    rows: list[Row] = []
    traces: list[Trace] = []
    done = 0
    if names:
        rows, traces = evaluate(names, frames or 300, seeds, config, progress=progress, jobs=jobs)
        done = len(names) * seeds
    random = None
    if random_episodes:
        from pipeline.suite import run_suite

        def step(text: str) -> None:
            if progress is not None:
                k = int(text.split("/", 1)[0])
                progress(f"{done + k}/{done + random_episodes} random episodes")

        random, _ = run_suite(random_episodes, random_seed, frames or 90, config, jobs=jobs, progress=step, only=only,
                              sensor=sensor)
    if report is not None:
        write_report(rows, traces, report, time.perf_counter() - t0, config, random)
    return rows, random
