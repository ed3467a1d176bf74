"""Per-person skin colour: learnt from a vouched-for face and the hand, never pulled by a sleeve."""

from __future__ import annotations

import numpy as np

from pipeline.config import Config, apply_patch
from pipeline.skeleton import SkeletonNode
from pipeline.skin.calibrate import PersonCalibrator
from pipeline.skin.colour import fit_person, person_mask, ycrcb
from pipeline.skin.node import SkinNode
from pipeline.sources.scenes import SyntheticScene


def _pixels(rgb: tuple[int, int, int], n: int = 400, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.clip(np.asarray(rgb) * rng.uniform(0.8, 1.15, (n, 1)) + rng.normal(0, 3, (n, 3)), 0,
                   255).astype(np.uint8)


def test_a_person_model_accepts_their_skin_in_any_shade_and_not_a_blue_shirt() -> None:
    skin = _pixels((224, 172, 140))
    model = fit_person(skin)
    assert model is not None and model.samples > 100
    shade = _pixels((150, 112, 90), seed=1)  # the same skin in shadow
    shirt = _pixels((50, 90, 170), seed=2)
    assert person_mask(shade, [model], 3.0, -3.0).mean() > 0.9
    assert person_mask(shirt, [model], 3.0, -3.0).mean() < 0.05


def test_a_hand_sample_far_from_the_model_does_not_move_it_a_face_does() -> None:
    cal = PersonCalibrator()
    assert cal.learn(_pixels((224, 172, 140)), 0.0, "face")
    before = cal.model
    assert not cal.learn(_pixels((200, 120, 60), seed=3), 0.1, "hand")  # an orange sleeve in the hand's box
    assert cal.model == before
    assert cal.learn(_pixels((215, 170, 150), seed=4), 0.2, "face")  # the light changed: the face says so
    assert cal.model != before
    assert cal.current(10.0) is None  # nothing new for long: forgotten (the next person starts afresh)


def test_fixed_calibration_from_the_config_drives_the_skin_branch() -> None:
    frame = SyntheticScene("handover", "vga", 0).render(75)
    skin_px = frame.rgb[frame.depth_mm > 0][:: 50]
    model = fit_person(skin_px[(ycrcb(skin_px)[:, 1] > 140)])  # the scene's skin-coloured pixels
    assert model is not None
    cfg = apply_patch(Config(), {"skin": {"calibration": {"mode": "fixed", "crcb_mean": list(model.mean),
                                                          "crcb_cov": list(model.cov)}}})
    node = SkinNode()
    res = node.process(cfg, frame, SkeletonNode().process(cfg, frame))
    assert node.people(cfg, frame.stamp_s) and res.object_m is not None
    assert np.linalg.norm(np.array(res.object_m) - frame.hand_gt_m) < 0.03


def test_auto_calibration_learns_the_person_from_their_face_and_keeps_tracking() -> None:
    # The live path of ``calibration.mode: auto``: full-frame searches learn from the face the
    # skeleton vouches for (this once raised on every full-frame search with a head).
    scene = SyntheticScene("handover", "vga", 0)
    cfg = apply_patch(Config(), {"skin": {"calibration": {"mode": "auto"}}})
    node, skel = SkinNode(), SkeletonNode()
    errs = []
    for i in range(40):
        frame = scene.render(i)
        res = node.process(cfg, frame, skel.process(cfg, frame))
        if res.object_m is not None and np.isfinite(frame.hand_gt_m).all():
            errs.append(float(np.linalg.norm(np.array(res.object_m) - frame.hand_gt_m)))
    assert node.calibrator.model is not None and node.calibrator.source is not None
    assert len(errs) >= 30 and float(np.median(errs)) < 0.03
