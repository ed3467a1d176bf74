"""``handtrack eval --random N``: run the random scene suite (``sources.episodes``) and score it.

Each episode is rendered, run through the same graph as ``handtrack track`` (lockstep, every frame)
with the episode's robot position, and every frame is scored against the render's ground truth:

- error (cm): distance of ``/hand_followed`` to the true palm centre, where a hand is visible;
- availability: % of frames with a visible hand that have an estimate;
- ``face_frames``: frames whose estimate lies on a face (any person's head or neck) and not within
  10 cm of the followed hand; ``object_frames``: the same for a non-hand object or another person;
  ``body_frames``: the same for the person's own clothes or arm (what the estimate landed on is
  the class of the nearest labelled surface point, within 12 cm);
- ``false_rate``: % of frames without a visible hand that have an estimate.

The same figures are given per drawn condition (``by_condition``), so a failure shows its cause,
and per episode (the worst ones are listed in the report); availability and error also by how much
of the hands shows (``by_visible_px``). Episodes run in parallel processes.

``sensor`` degrades every rendered frame before tracking (``SENSORS``), or renders it through another
lens (``FOCAL_SCALE``) or without the sensor's noise (``NOISE_SCALE``): a check of how the rules'
constants, set for a Kinect-class sensor, hold on a worse or different one; the truth is unchanged
(with another lens, rendered through it).
"""

from __future__ import annotations

import asyncio
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from pipeline.config import Config, apply_patch
from pipeline.evaluate import positions, run_jobs
from pipeline.sensors import FOCAL_SCALE, JOINED, NOISE_SCALE, degrade
from pipeline.sensors import check as check_sensor

if TYPE_CHECKING:
    from pipeline.messages import Frame
    from pipeline.offline import OfflineRun
    from pipeline.recording import Recording
    from pipeline.sources.episodes import Episode, Truth

ON_HAND_M = 0.10
LABEL_RADIUS_M = 0.12
TIE_M, TIE_FRACTION = 0.05, 0.05  # two hands this close to equally near the robot are both the followed hand

# The drawn condition with no skeleton at any point (``by_skeleton``): skin is the only evidence.
NO_SKELETON = ("skeleton", "lost_start")

# Targets of the hypotheses issue (default config, >= 200 episodes).
TARGETS: list[tuple[str, str, float]] = [
    ("availability", ">=", 95.0), ("median_cm", "<=", 2.0), ("p95_cm", "<=", 5.0), ("face_frames", "<=", 0),
    ("object_pct", "<=", 0.5), ("false_rate", "<=", 1.0),
]


@dataclass
class EpisodeScore:
    """Per-frame outcome of one episode (arrays of length ``frames``)."""

    index: int
    conditions: dict[str, str]
    visible: np.ndarray  # bool: a hand of the followed person is visible
    hidden: np.ndarray  # bool: no pixel of either hand is visible
    have: np.ndarray  # bool: /hand_followed has a position
    err_cm: np.ndarray  # float: error where visible & have, else NaN
    landed: np.ndarray  # int8: class the estimate landed on when not on the hand (-1: on the hand / none)
    skin_have: np.ndarray  # bool: /object has a position
    skin_err_cm: np.ndarray
    frame_ms: list[float]
    miss_reasons: dict[str, int]  # why no position was published while a hand was visible
    hand_px: np.ndarray  # int: pixels of the followed person's hands in view, at VGA


def target_hands(hands: np.ndarray, robot: np.ndarray) -> np.ndarray:
    """The hand(s) to hand over to among ``hands`` (NaN rows: not visible): the visible hand nearest
    the robot, and the other too when it is no more than ``TIE_M`` or ``TIE_FRACTION`` of that
    distance farther (both are equally the hand to hand over to); empty when none is visible."""
    h = hands[np.isfinite(hands).all(axis=1)]
    if not h.shape[0]:
        return h
    d_robot = np.linalg.norm(h - robot, axis=1)
    return h[d_robot <= d_robot.min() + max(TIE_M, TIE_FRACTION * d_robot.min())]


def truth_error_m(est: np.ndarray, hands: np.ndarray, robot: np.ndarray) -> float:
    """Distance to the followed hand: to the nearer of ``target_hands`` (NaN when none is visible)."""
    valid = target_hands(hands, robot)
    if not valid.shape[0]:
        return math.nan
    return float(np.linalg.norm(valid - est, axis=1).min())


def landed_on(est: np.ndarray, pts: np.ndarray, cls: np.ndarray, hand_visible: bool) -> int:
    """The class (``episodes.CLASSES``) of the labelled surface nearest a wrong estimate (within
    ``LABEL_RADIUS_M``), -1 when there is none. A hand too little visible to count is no false hit."""
    from pipeline.sources.episodes import HAND

    if pts.shape[0] == 0:
        return -1
    d2 = np.einsum("ij,ij->i", pts - est, pts - est)
    k = int(np.argmin(d2))
    if d2[k] > LABEL_RADIUS_M**2:
        return -1
    c = int(cls[k])
    return -1 if c == HAND and not hand_visible else c


@dataclass
class TrackedEpisode:
    """One random-suite episode rendered, degraded by its sensor and tracked offline."""

    episode: Episode
    rendered: list[tuple[Frame, Truth]]  # as rendered, before the sensor
    recording: Recording  # of the degraded frames
    config: Config  # with the robot where the episode put it
    run: OfflineRun


def track_episode(seed: int, index: int, frames: int, config: Config, resolution: str = "vga",
                  sensor: str = "as_rendered", topics: Sequence[str] = ("/hand_followed",)) -> TrackedEpisode:
    """Render ``frames`` of episode ``index`` of suite ``seed``, degrade them as ``sensor`` does and
    run them through the graph in lockstep, collecting ``topics`` (as the suite scores them)."""
    from pipeline.offline import run_offline
    from pipeline.recording import Recording
    from pipeline.sources.episodes import Episode

    ep = Episode(seed, index, resolution, config.source.fps, FOCAL_SCALE.get(sensor, 1.0), NOISE_SCALE.get(sensor, 1.0),
                 sensor in JOINED)
    rendered = [ep.render(i) for i in range(frames)]
    rng = np.random.default_rng([seed, index, 7])
    rec = Recording.from_frames([degrade(f, sensor, rng) for f, _ in rendered])
    cfg = apply_patch(config, {"robot": {"position_m": list(ep.robot_c)}})
    return TrackedEpisode(ep, rendered, rec, cfg, asyncio.run(run_offline(rec, cfg, topics)))


def run_episode(seed: int, index: int, frames: int, config_json: dict[str, Any],
                resolution: str = "vga", sensor: str = "as_rendered") -> EpisodeScore:
    """Render, track and score one episode (picklable: runs in a worker process)."""
    import cv2

    from pipeline.config import validate_config

    cv2.setNumThreads(1)
    tracked = track_episode(seed, index, frames, validate_config(config_json), resolution, sensor,
                            ("/hand_followed", "/object"))
    ep, rendered, rec, run = tracked.episode, tracked.rendered, tracked.recording, tracked.run
    est = positions(run.messages["/hand_followed"])
    skin = positions(run.messages["/object"])
    assert rec.hand_gt is not None
    gt = rec.hand_gt.astype(np.float64)
    robot = np.asarray(ep.robot_c)
    visible = np.asarray(np.isfinite(gt).all(axis=1))
    # A hand that shows a few pixels only is neither visible nor hidden: such frames count for neither.
    hidden = np.array([t.hand_px == 0 for _, t in rendered]) & ~visible
    have = np.asarray(np.isfinite(est).all(axis=1))
    skin_have = np.asarray(np.isfinite(skin).all(axis=1))
    err = np.full(frames, np.nan)
    skin_err = np.full(frames, np.nan)
    landed = np.full(frames, -1, dtype=np.int8)
    for i in range(frames):
        t = rendered[i][1]
        if visible[i] and have[i]:
            err[i] = truth_error_m(est[i], t.hands, robot) * 100
        if visible[i] and skin_have[i]:
            skin_err[i] = truth_error_m(skin[i], t.hands, robot) * 100
        if have[i] and not (np.isfinite(err[i]) and err[i] / 100 <= ON_HAND_M):
            landed[i] = landed_on(est[i], t.points, t.classes, bool(visible[i]))
    misses: dict[str, int] = {}
    for j in np.flatnonzero(visible & ~have):
        m = run.messages["/hand_followed"][int(j)]
        why = str((m or {}).get("reason") or "no message")
        misses[why] = misses.get(why, 0) + 1
    px = np.array([t.hand_px for _, t in rendered], dtype=np.float64) * (640 / rendered[0][0].shape[1]) ** 2
    return EpisodeScore(index, dict(ep.conditions), visible, hidden, have, err, landed, skin_have, skin_err,
                        list(run.frame_times_s), misses, np.rint(px).astype(np.int32))


def _spread(e: np.ndarray) -> dict[str, float]:
    """Median and p95 of the errors ``e`` (cm, finite), rounded; NaN when there are none."""
    return {"median_cm": round(float(np.median(e)), 2) if e.size else math.nan,
            "p95_cm": round(float(np.percentile(e, 95)), 2) if e.size else math.nan}


def figures(scores: Sequence[EpisodeScore]) -> dict[str, Any]:
    """The suite's figures over ``scores`` (all episodes, or those of one condition)."""
    from pipeline.sources.episodes import BODY, FACE, HAND, OBJECT, OTHER

    if not scores:
        return {}
    vis = np.concatenate([s.visible for s in scores])
    hid = np.concatenate([s.hidden for s in scores])
    have = np.concatenate([s.have for s in scores])
    err = np.concatenate([s.err_cm for s in scores])
    landed = np.concatenate([s.landed for s in scores])
    skin_have = np.concatenate([s.skin_have for s in scores])
    skin_err = np.concatenate([s.skin_err_cm for s in scores])
    e = err[np.isfinite(err)]
    se = skin_err[np.isfinite(skin_err)]
    n = int(vis.size)

    def pct(a: int, b: int) -> float:
        return round(100.0 * a / b, 2) if b else math.nan

    obj = int(np.isin(landed, (OBJECT, OTHER)).sum())
    misses: dict[str, int] = {}
    for s in scores:
        for k, v in s.miss_reasons.items():
            misses[k] = misses.get(k, 0) + v
    return {
        "episodes": len(scores),
        "frames": n,
        "visible_frames": int(vis.sum()),
        "availability": pct(int((vis & have).sum()), int(vis.sum())),
        **_spread(e),
        "face_frames": int((landed == FACE).sum()),
        "object_frames": obj,
        "object_pct": pct(obj, n),
        "other_person_frames": int((landed == OTHER).sum()),
        "body_frames": int((landed == BODY).sum()),
        "other_hand_frames": int((landed == HAND).sum()),  # either hand of the followed person, > 10 cm off
        "false_rate": pct(int((have & hid).sum()), int(hid.sum())),
        "unavailable_because": dict(sorted(misses.items(), key=lambda kv: -kv[1])[:8]),
        "skin": {"availability": pct(int((vis & skin_have).sum()), int(vis.sum())),
                 **_spread(se)},
    }


def by_condition(scores: Sequence[EpisodeScore]) -> dict[str, dict[str, dict[str, Any]]]:
    """``figures`` per drawn condition and value (an episode with two objects counts for both)."""
    groups: dict[str, dict[str, list[EpisodeScore]]] = {}
    for s in scores:
        for key, value in s.conditions.items():
            for v in value.split(","):
                groups.setdefault(key, {}).setdefault(v, []).append(s)
    return {k: {v: figures(g) for v, g in sorted(vals.items())} for k, vals in sorted(groups.items())}


# How much of the followed person's hands shows (pixels of both, at VGA), for ``by_visible``. Below
# the first edge a hand is smaller on the image than the smallest skin cluster the default
# configuration keeps (``cluster.min_points`` 30 points sampled every ``depth.stride`` 2 px: 120 px):
# fingers round the back, a hand behind an object but for its rim. The scorer counts a hand visible
# from ``scenes.MIN_VISIBLE_PX_VGA`` (40 px).
VISIBLE_PX_EDGES = (120, 500, 2000)


def by_visible(scores: Sequence[EpisodeScore]) -> dict[str, dict[str, Any]]:
    """Over the frames with a visible hand, by how much of the hands shows (``VISIBLE_PX_EDGES``):
    frames, missed frames (no position), availability, median and p95 error. The targets are over all
    visible frames; this says where the misses lie."""
    if not scores:
        return {}
    vis = np.concatenate([s.visible for s in scores])
    px = np.concatenate([s.hand_px for s in scores])
    have = np.concatenate([s.have for s in scores])
    err = np.concatenate([s.err_cm for s in scores])
    out: dict[str, dict[str, Any]] = {}
    for lo, hi in itertools.pairwise((0, *VISIBLE_PX_EDGES, math.inf)):
        sel = vis & (px >= lo) & (px < hi)
        e = err[sel & np.isfinite(err)]
        n = int(sel.sum())
        out[f">={lo}" if math.isinf(hi) else f"{lo}-{hi}"] = {
            "frames": n, "missed": int((sel & ~have).sum()),
            "availability": round(100.0 * int((sel & have).sum()) / n, 2) if n else math.nan, **_spread(e)}
    return out


def by_skeleton(scores: Sequence[EpisodeScore]) -> dict[str, dict[str, Any]]:
    """``figures`` over the episodes whose body tracker was lost from the start (``never``: skin is the
    only evidence, at every frame) and over the rest (``seen``: a skeleton at some point, right or wrong)."""
    key, value = NO_SKELETON
    never = [s for s in scores if s.conditions.get(key) == value]
    return {"never": figures(never), "seen": figures([s for s in scores if s.conditions.get(key) != value])}


def check(fig: dict[str, Any]) -> list[dict[str, Any]]:
    """Each target with its value; ``met`` is None when there was nothing to measure it on."""
    out = []
    for metric, op, value in TARGETS:
        got = fig.get(metric, math.nan)
        met = None if not np.isfinite(got) else bool(got <= value if op == "<=" else got >= value)
        out.append({"metric": metric, "op": op, "target": value, "value": got, "met": met})
    return out


def episode_summary(s: EpisodeScore) -> dict[str, Any]:
    f = figures([s])
    return {"index": s.index, "conditions": s.conditions,
            **{k: f[k] for k in ("availability", "median_cm", "p95_cm", "face_frames", "object_frames",
                                 "body_frames", "other_hand_frames", "false_rate")}}


def run_suite(episodes: int, seed: int, frames: int, config: Config, jobs: int | None = None,
              progress: Callable[[str], None] | None = None, only: Sequence[int] | None = None,
              resolution: str = "vga", sensor: str = "as_rendered") -> tuple[dict[str, Any], list[EpisodeScore]]:
    """Run episodes 0..episodes-1 (or ``only``) of suite ``seed``; the report's ``random`` object."""
    check_sensor(sensor)  # before any work
    indices = list(only) if only is not None else list(range(episodes))
    cfg_json = config.model_dump(mode="json")
    if progress is not None:
        progress(f"0/{len(indices)} episodes")

    def done(k: int, _: tuple[Any, ...]) -> None:
        if progress is not None:
            progress(f"{k}/{len(indices)} episodes")

    scores = run_jobs(run_episode, [(seed, i, frames, cfg_json, resolution, sensor) for i in indices], jobs, done)
    overall = figures(scores)
    times = np.concatenate([np.asarray(s.frame_ms) for s in scores]) * 1000 if scores else np.zeros(0)
    per_episode = [episode_summary(s) for s in scores]
    worst = sorted(per_episode, key=lambda e: (-(e["face_frames"] + e["object_frames"]),
                                               e["availability"] if np.isfinite(e["availability"]) else 101,
                                               -(e["p95_cm"] if np.isfinite(e["p95_cm"]) else 0)))
    result = {
        "seed": seed, "frames_per_episode": frames, "sensor": sensor, **overall,
        "frame_ms_p50": round(float(np.percentile(times, 50)), 2) if times.size else math.nan,
        "targets": check(overall),
        "by_condition": by_condition(scores),
        "by_visible_px": by_visible(scores),
        "by_skeleton": by_skeleton(scores),
        "episodes_detail": per_episode,
        "worst": [e["index"] for e in worst[:10]],
    }
    return result, scores


def cell(v: Any) -> str:
    """A figure as a table cell: "–" for NaN, floats as %g."""
    return "–" if isinstance(v, float) and not np.isfinite(v) else f"{v:g}" if isinstance(v, float) else str(v)


def visible_table(seen: dict[str, dict[str, Any]]) -> list[str]:
    """``by_visible``'s figures as a markdown table with its caption (no lines when there are none)."""
    if not seen:
        return []
    f = cell
    return ["Frames with a visible hand, by the pixels of the person's hands in view (VGA; below "
            f"{VISIBLE_PX_EDGES[0]} px a hand is smaller than the smallest skin cluster kept):", "",
            "| hand pixels | frames | missed | availability | median_cm | p95_cm |", "|---|---|---|---|---|---|",
            *(f"| {k} | {v['frames']} | {v['missed']} | {f(v['availability'])} | {f(v['median_cm'])} | "
              f"{f(v['p95_cm'])} |" for k, v in seen.items())]


def markdown(result: dict[str, Any]) -> str:
    """The random suite's section of ``report.md``."""
    f = cell

    cols = ("episodes", "frames", "availability", "median_cm", "p95_cm", "face_frames", "object_frames",
            "body_frames", "false_rate")
    sensor = result.get("sensor", "as_rendered")
    lines = [f"## Random suite (seed {result['seed']}, {result['episodes']} episodes x "
             f"{result['frames_per_episode']} frames" + (f", sensor {sensor}" if sensor != "as_rendered" else "")
             + ")", "",
             "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols),
             "| " + " | ".join(f(result[c]) for c in cols) + " |", ""]
    missed = [t for t in result["targets"] if t["met"] is False]
    lines.append("Every target met." if not missed else "Targets missed: " + "; ".join(
        f"{t['metric']} {f(t['value'])} (target {t['op']} {t['target']:g})" for t in missed))
    seen = visible_table(result.get("by_visible_px") or {})
    if seen:
        lines += ["", "### By how much of the hands shows", "", *seen]
    lines += ["", "### By condition", "", "| condition | value | " + " | ".join(cols) + " |",
              "|" + "---|" * (len(cols) + 2)]
    for key, vals in result["by_condition"].items():
        for v, fig in vals.items():
            lines.append(f"| {key} | {v} | " + " | ".join(f(fig[c]) for c in cols) + " |")
    lines += ["", "### Worst episodes", "", "| episode | availability | median_cm | p95_cm | face | object | body "
              "| false_rate | conditions |", "|---|---|---|---|---|---|---|---|---|"]
    by_index = {e["index"]: e for e in result["episodes_detail"]}
    for i in result["worst"]:
        e = by_index[i]
        cond = ", ".join(f"{k}={v}" for k, v in e["conditions"].items())
        lines.append(f"| {i} | {f(e['availability'])} | {f(e['median_cm'])} | {f(e['p95_cm'])} | {e['face_frames']} "
                     f"| {e['object_frames']} | {e['body_frames']} | {f(e['false_rate'])} | {cond} |")
    return "\n".join(lines) + "\n"


# Other seeds of the suite: seed 0 is the one the rules were watched on (every episode traced there);
# the same figures on other seeds say how far they carry to scenes nobody looked at. The body tracker
# lost from the start is shown on its own: with no skeleton at any point, skin is the only evidence.
SEED_FIGURES = ("availability", "median_cm", "p95_cm", "face_frames", "object_pct", "false_rate", "body_frames",
                "other_hand_frames")


SKELETON_GROUPS = (("seen", "a skeleton at some point"), ("never", "no skeleton at any point"))


def seed_summary(result: dict[str, Any]) -> dict[str, Any]:
    """A report's ``random`` object cut down to its figures and its targets met (of those it could be
    measured on), in all and over each of ``by_skeleton``'s groups."""
    def cut(fig: dict[str, Any]) -> dict[str, Any]:
        checked = [t["met"] for t in check(fig) if t["met"] is not None]  # not those with nothing to measure
        return {"episodes": fig["episodes"], **{k: fig[k] for k in SEED_FIGURES},
                "met": sum(checked), "targets": len(checked)}

    groups = result.get("by_skeleton") or {}
    return {"seed": result["seed"], "frames_per_episode": result.get("frames_per_episode"),
            "sensor": result.get("sensor", "as_rendered"), "all": cut(result),
            **{g: cut(groups[g]) for g, _ in SKELETON_GROUPS if groups.get(g)}}


def seeds_table(summaries: Sequence[dict[str, Any]]) -> list[str]:
    """``seed_summary`` rows as a markdown table: each seed in all, then each seed by skeleton group;
    the targets' goals in the header."""
    goals = {m: f"{op} {v:g}" for m, op, v in TARGETS}
    head = [f"{c} ({goals[c]})" if c in goals else c for c in SEED_FIGURES]
    lines = ["| seed | episodes | " + " | ".join(head) + " | targets met |", "|" + "---|" * (len(head) + 3)]
    for group, label in (("all", ""), *SKELETON_GROUPS):
        for s in summaries:
            a = s.get(group)
            if a:
                sensor = s.get("sensor", "as_rendered")
                name = f"{s['seed']}" + (f" (sensor {sensor})" if sensor != "as_rendered" else "")
                lines.append(f"| {name}{', ' + label if label else ''} | {a['episodes']} | "
                             + " | ".join(cell(a[c]) for c in SEED_FIGURES) + f" | {a['met']}/{a['targets']} |")
    return lines
