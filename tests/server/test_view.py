"""The status page's view message: its skin mask is what the skin branch classified."""

from __future__ import annotations

import base64

import cv2
import numpy as np

from pipeline.config import Config
from pipeline.messages import SkinResult
from pipeline.sources.episodes import Episode
from server.routes.view import build_view


def _mask_share(view: dict) -> float:
    png = np.frombuffer(base64.b64decode(view["mask"]), np.uint8)
    mask = cv2.imdecode(png, cv2.IMREAD_UNCHANGED)
    return float(np.count_nonzero(mask)) / mask.size


def test_the_mask_takes_the_cast_off_where_the_skin_branch_did() -> None:
    # Random-suite episode 179 (suite seed 0): a cool light under which nothing passes the colour
    # test as the pixels are; the skin branch then took the cast off (cast fallback).
    frame, _ = Episode(0, 179).render(0)
    cfg = Config()
    raw = build_view(cfg, frame, SkinResult(frame.seq, frame.stamp_s, None), None, None, None, None, 320)
    cast = build_view(cfg, frame, SkinResult(frame.seq, frame.stamp_s, None, cast_off=True), None, None, None,
                      None, 320)
    assert _mask_share(raw) < 0.001
    assert _mask_share(cast) > 0.005
    assert cast["overlays"]["cast_off"] is True and raw["overlays"]["cast_off"] is False


def test_the_view_says_what_depth_noise_the_shape_rules_took_off() -> None:
    frame, _ = Episode(0, 179).render(0)
    v = build_view(Config(), frame, SkinResult(frame.seq, frame.stamp_s, None, depth_noise=0.42), None, None, None,
                   None, 320)
    assert v["overlays"]["depth_noise"] == 0.42
