"""The operator's "calibrate now" preview learns from the pixels as the colour test sees them."""

from __future__ import annotations

import numpy as np

from pipeline.config import Config
from pipeline.messages import SkinResult
from pipeline.sources.episodes import Episode
from server.routes.calibration import PreviewRequest, preview


def test_the_preview_learns_with_the_cast_off_where_the_skin_branch_took_it_off() -> None:
    # Random-suite episode 179 (suite seed 0): under its cool light no pixel of the hand passes the
    # generic model as it is, so there is nothing to learn from until the cast is off, as it is for
    # the live colour test once the skin branch's cast fallback took it off.
    frame, truth = Episode(0, 179).render(0)
    K = frame.K
    h = next(p for p in truth.hands if np.isfinite(p).all())
    u, v, r = K[0, 0] * h[0] / h[2] + K[0, 2], K[1, 1] * h[1] / h[2] + K[1, 2], K[0, 0] * 0.03 / h[2]
    req = PreviewRequest(**{"from": "box", "box": (int(u - r), int(v - r), int(u + r), int(v + r))})
    raw = preview(Config(), frame, SkinResult(frame.seq, frame.stamp_s, None), req)
    cast = preview(Config(), frame, SkinResult(frame.seq, frame.stamp_s, None, cast_off=True), req)
    assert isinstance(raw, str) and raw.startswith("not enough skin-coloured pixels")
    assert isinstance(cast, dict) and cast["samples"] > 50
    # The model's chroma is a skin's (Cr above Cb), and its mask finds the hand but not the whole frame.
    assert cast["crcb_mean"][0] > cast["crcb_mean"][1]
    assert 0.2 < cast["skin_pct"] < 20
