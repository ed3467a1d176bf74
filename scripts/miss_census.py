"""Why visible hands are missed: a census of the random suite, frame by frame, against the render's truth.

    python scripts/miss_census.py --seed 5 --episodes 200 [--where skeleton=lost_start] [--json FILE]

Runs the default pipeline on each episode (as ``handtrack eval --random`` does) and, for every frame
with a hand in view, asks whether the published position is on the hand to hand over to (the one
nearest the robot, or either where the two are tied: ``suite.target_hands``; within ``suite.ON_HAND_M``).
Where it is not, the frame is counted by what was published (nothing, the other hand, something
else) and by the best the identity step had at that hand: the hypothesis nearest it within
``NEAR_M``, if any, and whether it was rejected (its reason), valid but weaker evidence (why: patchy,
goes on behind a nearer surface, ...), valid and strong but not confirmed, or confirmed and not
chosen. So a miss is put where it happens: in the colour test and the clustering (no hypothesis at
the hand), in the shape rules, or in the identity step. ``--where KEY=VALUE`` (repeatable) keeps the
episodes whose drawn condition has that value. Uses both cores.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
from collections.abc import Callable
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

NEAR_M = 0.06  # a hypothesis this near the hand's palm centre is "at the hand"
SKIN_NEAR_M = 0.08  # skin points this near the palm centre are the hand's (a hand is 16-19 cm long)
MIN_POINTS = 10  # fewer skin points than this at the hand: as good as none (a region needs 30)


def _near(p: np.ndarray | None, targets: np.ndarray, r: float) -> int:
    """How many of the points ``p`` lie within ``r`` of any of ``targets``."""
    if p is None or p.shape[0] == 0:
        return 0
    d = np.linalg.norm(p[:, None, :].astype(np.float64) - targets[None, :, :], axis=2).min(axis=1)
    return int(np.count_nonzero(d <= r))


def _outcome(rows: list[tuple[np.ndarray, str | None, str | None, bool, np.ndarray | None]], targets: np.ndarray,
             covered: Callable[[np.ndarray], bool] | None = None, raw_skin: np.ndarray | None = None,
             skin: np.ndarray | None = None, far_m: float = np.inf) -> str:
    """The best the identity step had at the target hand(s): ``rows`` are (position, reason, why
    weak, confirmed, its points) per hypothesis of the frame; with none at the hand, where it was
    lost (``covered``: the search region; ``raw_skin``, ``skin``: the skin points before and after
    face removal; ``far_m``: the depth band's far limit)."""
    best: tuple[float, str | None, str | None, bool] | None = None
    for p, reason, why, confirmed, _ in rows:
        d = float(np.min(np.linalg.norm(targets - p, axis=1)))
        if d <= NEAR_M and (best is None or d < best[0]):
            best = (d, reason, why, confirmed)
    if best is not None:
        _, reason, why, confirmed = best
        if reason is not None:
            return f"rejected: {reason}"
        if why is not None:
            return f"weaker evidence: {why}"
        return "confirmed, not chosen" if confirmed else "strong, not yet confirmed"
    lost = "no hypothesis at the hand"
    if covered is not None and not any(covered(t) for t in targets):
        return f"{lost}: outside the search region"
    if float(targets[:, 2].min()) > far_m:
        return f"{lost}: beyond the depth band"
    if _near(raw_skin, targets, SKIN_NEAR_M) < MIN_POINTS:
        return f"{lost}: no skin there (colour test)"
    if _near(skin, targets, SKIN_NEAR_M) < MIN_POINTS:
        return f"{lost}: its skin erased with a face"
    holders = [(reason, n) for _, reason, _, _, pts in rows if (n := _near(pts, targets, SKIN_NEAR_M)) >= MIN_POINTS]
    if not holders:
        return f"{lost}: its skin in no candidate (too few points for a region)"
    reason = max(holders, key=lambda x: x[1])[0]
    return f"{lost}: in a candidate centred farther off ({reason or 'valid'})"


def _why_weak(h: Any) -> str | None:
    """Why a valid hypothesis is weaker evidence (``Hypothesis.weakness``), in a few words; None: it is not."""
    if not h.embedded:
        return None
    return (h.weakness or "embedded").split(" (")[0].split(":")[0]


def episode(args: tuple[int, int, int, str]) -> tuple[int, dict[str, str], dict[str, int]]:
    seed, index, frames, sensor = args
    import cv2

    from pipeline.config import load_config
    from pipeline.evaluate import positions
    from pipeline.skin import node as skin_node
    from pipeline.skin.depth import back_project
    from pipeline.suite import ON_HAND_M, target_hands, track_episode, truth_error_m

    cv2.setNumThreads(1)
    cfg = load_config(ROOT / "config.yaml")
    seen: dict[float, Any] = {}
    decide = skin_node.SkinNode._decide

    def spy(self: Any, cfg_: Any, frame: Any, srch: Any, *a: Any) -> Any:
        out = decide(self, cfg_, frame, srch, *a)
        skin = None if srch.skin is None else back_project(*srch.skin, frame.K)
        rows = [(h.position.copy(), h.reason, _why_weak(h) if h.reason is None else None, bool(h.confirmed),
                 None if skin is None else skin[h.idx]) for h in srch.hyps]
        seen[round(frame.stamp_s, 4)] = (rows, srch.covered, srch.raw_skin, skin)  # the last search decided
        return out

    skin_node.SkinNode._decide = spy  # type: ignore[method-assign]
    try:
        tracked = track_episode(seed, index, frames, cfg, sensor=sensor)
    finally:
        skin_node.SkinNode._decide = decide  # type: ignore[method-assign]
    est = positions(tracked.run.messages["/hand_followed"])
    robot = np.asarray(tracked.episode.robot_c, dtype=np.float64)
    gt = tracked.recording.hand_gt
    tally: collections.Counter[str] = collections.Counter()
    for i, (frame, truth) in enumerate(tracked.rendered):
        if gt is None or not np.isfinite(gt[i]).all():
            continue  # no hand in view, as the suite counts it
        have = bool(np.isfinite(est[i]).all())
        if have and truth_error_m(est[i], truth.hands, robot) <= ON_HAND_M:
            tally["found"] += 1
            continue
        hands = truth.hands[np.isfinite(truth.hands).all(axis=1)]
        published = ("nothing" if not have else
                     "the other hand" if float(np.min(np.linalg.norm(hands - est[i], axis=1))) <= ON_HAND_M else
                     "something else")
        got = seen.get(round(frame.stamp_s, 4))
        far_m = tracked.config.skin.depth.far_m
        why = "no search" if got is None else _outcome(got[0], target_hands(truth.hands, robot), *got[1:], far_m)
        tally[f"{published} | {why}"] += 1
    return index, dict(tracked.episode.conditions), dict(tally)


def main() -> int:
    from pipeline.sensors import SENSORS

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--sensor", default="as_rendered", choices=sorted(SENSORS),
                    help="as handtrack eval --random --sensor (default: as_rendered)")
    ap.add_argument("--where", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--json", type=Path, help="also write the census (and each episode's) here")
    args = ap.parse_args()
    from pipeline.sources.episodes import Episode

    where = [w.split("=", 1) for w in args.where]
    if any(len(w) != 2 for w in where):
        ap.error("--where takes KEY=VALUE")
    chosen = [i for i in range(args.episodes)
              if all(Episode(args.seed, i, "vga", 30.0).conditions.get(k) == v for k, v in where)]
    print(f"{len(chosen)} episodes", file=sys.stderr)
    total: collections.Counter[str] = collections.Counter()
    per: dict[int, dict[str, Any]] = {}
    jobs = [(args.seed, i, args.frames, args.sensor) for i in chosen]
    with Pool(2) as pool:
        for index, conditions, tally in pool.imap_unordered(episode, jobs):
            total.update(tally)
            per[index] = {"conditions": conditions, "tally": tally}
    visible = sum(total.values())
    print(f"frames with a hand in view: {visible}; found: {total['found']}")
    print("missed, by what was published | the best hypothesis at the hand:")
    for key, n in total.most_common():
        if key != "found":
            print(f"{n:7d}  {key}")
    if args.json:
        args.json.write_text(json.dumps({"seed": args.seed, "sensor": args.sensor, "where": args.where,
                                         "total": dict(total), "episodes": {str(k): per[k] for k in sorted(per)}},
                                        indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
