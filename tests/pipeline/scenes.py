"""Hand-made variants of random-suite episodes, for tests that need one condition at a time."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from pipeline.config import Config, apply_patch
from pipeline.messages import Frame
from pipeline.skeleton import SkeletonNode
from pipeline.skin.node import SkinNode
from pipeline.sources.episodes import PALETTE, Episode, Thing
from pipeline.sources.render import box
from pipeline.sources.scenes import SKIN_TONES

LIGHT_SKIN = SKIN_TONES[0]
DARK_SKIN = SKIN_TONES[5]


def episode(index: int = 3, seed: int = 5, *, shirt: str | None = None, sleeves: str | None = None,
            skin: np.ndarray | None = None, motion: str | None = None, pose: str | None = None,
            skeleton: str = "ok", things: list[Thing] | None = None, keep_others: bool = False,
            hand: str = "fist") -> Episode:
    """Episode ``index`` of suite ``seed`` with the given conditions forced; no objects and no
    second person unless given; neutral light (the conditions under test are the only ones)."""
    ep = Episode(seed, index)
    b = ep.primary
    p = b.person
    b.person = dataclasses.replace(
        p, shirt_rgb=np.asarray(PALETTE[shirt], float) if shirt else p.shirt_rgb, sleeve_rgb=None,
        sleeves=sleeves or p.sleeves, skin_rgb=p.skin_rgb if skin is None else np.asarray(skin, float), hand=hand,
        folds=0.15)
    if motion:
        b.motion = motion
    if pose == "standing":
        b.lean_rad, b.crouch = 0.0, 0.0
    elif pose == "leaning":
        b.lean_rad, b.crouch = 0.5, 0.0
    ep.skeleton_mode = skeleton
    ep.things = things or []
    if not keep_others:
        ep.others = []
    ep.gains = np.ones(3)
    return ep


def border_box(ep: Episode, colour: tuple[float, float, float] = (196, 140, 95), z: float = 1.2,
               half: float = 0.2) -> Thing:
    """A box whose middle is just beyond the left image border, nearer the camera than most scenes."""
    r = ep.renderer
    u, v = -0.4 * r.K[0, 0] * half / z, 0.6 * r.height
    c = r.to_world(np.array([(u - r.K[0, 2]) * z / r.K[0, 0], (v - r.K[1, 2]) * z / r.K[1, 1], z]))
    return Thing("wood", "border", [box(c, np.array([half, half, half]), np.asarray(colour, float), "object")])


def run(ep: Episode, frames: int, config: Config | None = None,
        patch: dict[str, Any] | None = None) -> list[tuple[Frame, Any, Any]]:
    """The skin branch (with the skeleton node) over ``frames`` frames: (frame, truth, SkinResult)."""
    cfg = apply_patch(config or Config(), {"robot": {"position_m": list(ep.robot_c)}, **(patch or {})})
    node, skel = SkinNode(), SkeletonNode()
    out = []
    for i in range(frames):
        f, truth = ep.render(i)
        out.append((f, truth, node.process(cfg, f, skel.process(cfg, f))))
    return out


def errors_cm(results: list[tuple[Frame, Any, Any]]) -> tuple[np.ndarray, int]:
    """Error of /object where a hand is visible (NaN where none was published), and the count of
    frames with a visible hand."""
    errs = []
    for f, _, res in results:
        if not np.isfinite(f.hand_gt_m).all():
            continue
        errs.append(np.nan if res.object_m is None else 100 * float(np.linalg.norm(np.array(res.object_m) -
                                                                                    f.hand_gt_m)))
    return np.asarray(errs), len(errs)
