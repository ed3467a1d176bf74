"""Measure hand-candidate evidence against the render's truth on random-suite episodes.

    python scripts/candidate_features.py --seed 1 --episodes 60 [--out features.json]

Runs the default pipeline on each episode (as ``handtrack eval --random`` does), and for every
candidate the identity step sees (valid ones, and those rejected as too small) records, with its
label from the render's truth (``hand``: within 8 cm of either true palm centre; else the class of
the labelled surface nearest it, as the suite scores a wrong position):

- ``cover``: the share of the depth band's pixels inside its image box, at its depth, that pass the
  colour test, as the node measures it for the patchy rule (``Hypothesis.cover_fn``,
  ``hypotheses.skin_cover``; ``COVER_MIN``);
- ``across_m``: how wide it is across on the image, in metres at its depth
  (``hypotheses.image_across_m``; the sliver rule, ``SLIVER_M``);
- ``face_d``, ``face_min_d``, ``hand_d``: its chromaticity's distance from the nearest face's (a
  placed head first, else the shape head seen most), from the nearest of every face seen, and from
  the followed hand's remembered colour (``node.HandColour``; the unlike rule, ``UNLIKE_RG``);
- ``width_true_m``: its second axis's extent with the depth noise along the camera ray taken off;
- ``rg``, ``locus_d``: its median chromaticity and how far (in g) it lies off the skin locus
  (``hypotheses.off_locus``; the locus rule, ``LOCUS_MARGIN``);
- ``occluded``: the share of its outline next to a depth-band pixel more than 5 cm nearer, its own
  points left out and every other one counted (``occluded_share``; the node's own test is
  ``hypotheses.goes_behind``, ``OCCLUDED_MAX``), and whether it is an ``extremity``;
- ``thickness_m``: the spread across its thinnest axis with the sensor's depth noise taken off, and
  its point count; with its size, the face-sized rule (``hypotheses.FACE_SIZED_DETAIL``: as wide
  as ``face.head.min_width_m`` and not flat);
- whether it was followed, whether a healthy skeleton was there, its size.

``--sensor NAME`` renders or degrades the episodes as ``handtrack eval --random --sensor NAME`` does
(``suite.track_episode``: ``clean`` without sensor noise, ``joined`` with the arms' parts joined at
the wrist and the elbow, and the rest of ``sensors.SENSORS``).

Prints, per label, the percentiles of each measure and the share beyond each rule's limit (below
it for a size or a share, above it for a colour distance): the evidence behind those constants
(README, "Hand hypotheses"). Uses both cores.
"""

from __future__ import annotations

import argparse
import json
import sys
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def occluded_share(cand: Any, skin: Any, idx: Any, stride: int) -> float:
    """The share of a candidate's outline (its points with a grid cell within ``ATTACH_CELLS`` that
    holds none of them) next to a depth-band pixel more than ``OCCLUDER_M`` nearer than the point,
    its own points left out but every other one counted (the same region's torso too)."""
    from scipy.ndimage import binary_erosion, minimum_filter

    from pipeline.skin.hypotheses import ATTACH_CELLS as c
    from pipeline.skin.hypotheses import OCCLUDER_M as margin_m

    cu, cv, cz = cand
    su, sv, sz = skin
    pu, pv, pz = su[idx] // stride, sv[idx] // stride, sz[idx]
    gu0, gv0 = int(pu.min()) - c, int(pv.min()) - c
    w, h = int(pu.max()) - gu0 + c + 1, int(pv.max()) - gv0 + c + 1
    bu, bv = cu // stride - gu0, cv // stride - gv0
    inside = (bu >= 0) & (bu < w) & (bv >= 0) & (bv < h)
    near = np.full((h, w), np.inf)
    np.minimum.at(near, (bv[inside], bu[inside]), cz[inside])
    own = np.zeros((h, w), dtype=bool)
    own[pv - gv0, pu - gu0] = True
    near[own] = np.inf
    nearest = minimum_filter(near, size=2 * c + 1, mode="constant", cval=np.inf)
    outline = own & ~binary_erosion(own, structure=np.ones((2 * c + 1, 2 * c + 1)), border_value=0)
    on = outline[pv - gv0, pu - gu0]
    if not on.any():
        return 0.0
    return float((nearest[pv - gv0, pu - gu0][on] < pz[on] - margin_m).mean())


def episode_rows(args: tuple[int, int, int, str]) -> list[dict[str, Any]]:
    seed, index, frames, sensor = args
    import cv2

    from pipeline.config import load_config
    from pipeline.skin import node as skin_node
    from pipeline.skin.depth import back_project
    from pipeline.skin.hypotheses import depth_sigma_m, image_across_m, off_locus, principal
    from pipeline.sources.episodes import CLASSES
    from pipeline.suite import landed_on, track_episode

    cv2.setNumThreads(1)
    cfg = load_config(ROOT / "config.yaml")
    rows: list[dict[str, Any]] = []
    where: list[tuple[int, np.ndarray]] = []  # each row's frame and candidate position, labelled after the run
    decide = skin_node.SkinNode._decide

    def true_width(p3: Any, noise: float) -> float:
        # The second axis's robust extent with the depth noise along the camera ray taken off.
        size, vecs, _ = principal(p3)
        c = p3.mean(axis=0)
        ray = c / np.linalg.norm(c)
        sig = depth_sigma_m(float(c[2]), noise) * abs(float(vecs[:, 1] @ ray))
        return float(np.sqrt(max(size[1] ** 2 - (3.29 * sig) ** 2, 0.0)))

    def spy(self: Any, cfg_: Any, frame: Any, s: Any, arms: Any, pred: Any) -> Any:
        out = decide(self, cfg_, frame, s, arms, pred)
        if s.skin is None:
            return out
        su, sv, sz = s.skin
        for h in s.hyps:
            if h.reason is not None and h.reason != "too small":
                continue
            p3 = back_project(su[h.idx], sv[h.idx], sz[h.idx], frame.K)
            stride = max(1, round(cfg_.skin.stride * frame.shape[1] / 640))
            occ = occluded_share(s.cand, s.skin, h.idx, stride) if s.cand is not None else None
            faces = [t for t in self.heads.tracks if t.face_rg is not None]
            face_d = None
            if faces and h.rg_fn is not None:
                placed = [t for t in faces if t.source != "shape"]
                near = (min(placed, key=lambda t: float(np.linalg.norm(t.position_m - h.position))) if placed
                        else max(faces, key=lambda t: t.hits))
                face_d = float(np.linalg.norm(h.rg_fn() - near.face_rg))
            face_min_d = (min(float(np.linalg.norm(h.rg_fn() - t.face_rg)) for t in faces)
                          if faces and h.rg_fn is not None else None)
            hand_d = None
            if self._hand_rg is not None and h.rg_fn is not None:
                hand_d = float(np.linalg.norm(h.rg_fn() - self._hand_rg.rg))
            where.append((frame.seq, h.position.copy()))
            rows.append({"episode": index, "frame": frame.seq, "label": None, "reason": h.reason,
                         "followed": h is out.followed, "skeleton": arms is not None,
                         # The node's own measure (``Hypothesis.cover_fn``), as the patchy rule asks it.
                         "cover": h.cover_fn() if h.cover_fn is not None else None,
                         "across_m": image_across_m(p3), "face_d": face_d, "hand_d": hand_d, "face_min_d": face_min_d,
                         "rg": None if h.rg_fn is None else [float(x) for x in h.rg_fn()],
                         "locus_d": None if h.rg_fn is None else off_locus(h.rg_fn()),
                         "occluded": occ, "extremity": bool(h.extremity),
                         "size_m": [float(x) for x in h.size], "width_true_m": true_width(p3, self._noise),
                         "thickness_m": float(h.thickness_m), "points": int(h.idx.size)})
        return out

    # Put back after the episode: a worker runs many, and a spy wrapping the last one's spy would
    # keep every episode's frames alive (memory grows with the episodes).
    skin_node.SkinNode._decide = spy  # type: ignore[method-assign,assignment]
    try:
        # Rendered, degraded by its sensor and tracked as the suite does (``suite.track_episode``).
        tracked = track_episode(seed, index, frames, cfg, "vga", sensor)
    finally:
        skin_node.SkinNode._decide = decide  # type: ignore[method-assign]
    for row, (seq, position) in zip(rows, where, strict=True):
        truth = tracked.rendered[seq][1]
        hands = truth.hands[np.isfinite(truth.hands).all(axis=1)]
        d = float(np.linalg.norm(hands - position, axis=1).min()) if len(hands) else np.inf
        if d < 0.08:
            row["label"] = "hand"
        else:
            c = landed_on(position, truth.points, truth.classes, True)
            row["label"] = CLASSES[c] if c >= 0 else "none"
    return rows


def summary(rows: list[dict[str, Any]]) -> str:
    from pipeline.skin.hypotheses import COVER_MIN, LOCUS_MARGIN, OCCLUDED_MAX, SLIVER_M, UNLIKE_RG
    from pipeline.skin.node import UNLIKE_FACE_RG

    lines = []
    # A size or a share is judged below its limit (its lower percentiles matter); a colour distance
    # above it (its upper ones).
    for name, limit, above in (("cover", COVER_MIN, False), ("across_m", SLIVER_M, False),
                               ("hand_d", UNLIKE_RG, True), ("face_min_d", UNLIKE_FACE_RG, True),
                               ("locus_d", LOCUS_MARGIN, True), ("occluded", OCCLUDED_MAX, True)):
        q, side = ([50, 95, 99], "above") if above else ([5, 25, 50], "below")
        lines.append(f"{name} (limit {limit}): percentiles {'/'.join(map(str, q))}, share {side} the limit "
                     "(all / no skeleton)")
        for label in sorted({r["label"] for r in rows}):
            sel = [r for r in rows if r["label"] == label and r[name] is not None
                   and (name != "cover" or r["reason"] is None)]
            if not sel:
                continue
            a = np.array([r[name] for r in sel])
            lone = np.array([r[name] for r in sel if not r["skeleton"]])
            pct = np.percentile(a, q).round(3).tolist()
            share = ((a > limit) if above else (a < limit)).mean()
            share_lone = (((lone > limit) if above else (lone < limit)).mean() if lone.size else float("nan"))
            lines.append(f"  {label:13s} n={a.size:6d}  {pct}  {side} {share:.3f} / {share_lone:.3f}")
    return "\n".join(lines)


def main() -> None:
    from pipeline.sensors import SENSORS

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--episodes", type=int, default=60)
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--sensor", default="as_rendered", choices=sorted(SENSORS),
                    help="as handtrack eval --random --sensor: the variant the episodes are rendered or degraded as")
    a = ap.parse_args()
    with Pool(2) as pool:
        parts = pool.map(episode_rows, [(a.seed, i, a.frames, a.sensor) for i in range(a.episodes)], chunksize=1)
    rows = [r for p in parts for r in p]
    if a.out:
        a.out.write_text(json.dumps(rows))
    print(summary(rows))


if __name__ == "__main__":
    main()
