"""``POST /api/calibration/preview``: a person skin model from the live image, and the mask it gives.

The status page's "calibrate now": from the face (the followed person's head the skin branch knows),
from the followed hand, or from a box the operator drew. Nothing changes here: the answer carries the
model, a preview of the skin mask it would give on the latest frame, and the ``PATCH /api/config``
body that applies it (``skin.calibration.mode: fixed``), which the page sends, with ``?persist=true``
to keep it.
"""

from __future__ import annotations

import asyncio
import base64
from typing import Any, Literal

import cv2
import numpy as np
from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field

from pipeline.config import Config
from pipeline.messages import Frame, SkinResult
from pipeline.skin.calibrate import face_pixels
from pipeline.skin.colour import balance, fit_person, person_mask, white_balance_gains
from pipeline.skin.depth import depth_candidates
from server.security import can_write, unauthorized

router = APIRouter(prefix="/api", tags=["calibration"])


class PreviewRequest(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    source: Literal["face", "hand", "box"] = Field(alias="from", description="where the person's skin is")
    box: tuple[int, int, int, int] | None = Field(None, description="from=box: u0, v0, u1, v1 in frame pixels")
    width: int = Field(320, ge=80, le=1280, description="width of the preview mask")


def _error(msg: str, status: int = 409) -> JSONResponse:
    return JSONResponse(status_code=status, content={"detail": [{"loc": "(body)", "msg": msg,
                                                                 "type": "calibration"}]})


def _pixels(cfg: Config, frame: Frame, skin: SkinResult | None, req: PreviewRequest) -> np.ndarray | str:
    """The pixels to learn from, or why there are none."""
    h, w = frame.shape
    if req.source == "box":
        if req.box is None:
            return "from=box needs box: [u0, v0, u1, v1] in frame pixels"
        u0, v0, u1, v1 = req.box
        u0, u1 = sorted((max(0, min(w, u0)), max(0, min(w, u1))))
        v0, v1 = sorted((max(0, min(h, v0)), max(0, min(h, v1))))
        if u1 - u0 < 4 or v1 - v0 < 4:
            return "the box is smaller than 4 x 4 pixels (or outside the frame)"
        return frame.rgb[v0:v1, u0:u1].reshape(-1, 3)
    if skin is None:
        return "no skin result yet"
    if req.source == "hand":
        cand = next((c for c in skin.candidates if c.status == "followed"), None)
        if cand is None:
            return "no followed hand in the latest frame"
        u0, v0, u1, v1 = cand.bbox_px
        u, v, z = depth_candidates(frame.depth_mm, cfg.skin.depth.near_m, cfg.skin.depth.far_m, 1,
                                   (u0, v0, u1 + 1, v1 + 1))
        sel = np.abs(z - cand.position_m[2] + cfg.skin.palm_offset_m) < 0.05
        return frame.rgb[v[sel], u[sel]]
    if not skin.heads_m:
        return "no head known in the latest frame (no /head, no head found, no detector face)"
    robot = np.asarray(cfg.robot.camera_position_m)
    head = min((np.asarray(hd) for hd in skin.heads_m), key=lambda hd: float(np.linalg.norm(hd - robot)))
    u, v, z = depth_candidates(frame.depth_mm, cfg.skin.depth.near_m, cfg.skin.depth.far_m, 1)
    return face_pixels(frame.rgb, frame.K, head, u, v, z)


def preview(cfg: Config, frame: Frame, skin: SkinResult | None, req: PreviewRequest) -> dict[str, Any] | str:
    px = _pixels(cfg, frame, skin, req)
    if isinstance(px, str):
        return px
    # Learnt, and shown, as the colour test will see the pixels (one set of gains for both): with the
    # light's cast off where the skin branch took it off (the cast fallback), as the tuner learns.
    gains = white_balance_gains(frame.rgb, cfg.skin, skin is not None and skin.cast_off)
    model = fit_person(balance(px, gains))
    if model is None:
        return f"not enough skin-coloured pixels to learn from ({px.shape[0]} there)"
    h, w = frame.shape
    size = (req.width, max(1, round(h * req.width / w)))
    small = cv2.resize(frame.rgb, size, interpolation=cv2.INTER_AREA)
    cal = cfg.skin.calibration
    mask = person_mask(balance(small.reshape(-1, 3), gains), [model], cal.max_distance,
                       cal.min_llr).reshape(size[1], size[0])
    _, png = cv2.imencode(".png", mask.astype(np.uint8) * 255)
    patch = {"skin": {"calibration": {"mode": "fixed", "crcb_mean": list(model.mean), "crcb_cov": list(model.cov)}}}
    return {"from": req.source, "seq": frame.seq, "samples": model.samples, "crcb_mean": list(model.mean),
            "crcb_cov": list(model.cov), "width": size[0], "height": size[1],
            "skin_pct": round(100.0 * float(mask.mean()), 2), "mask": base64.b64encode(png.tobytes()).decode(),
            "patch": patch}


@router.post("/calibration/preview", summary="A person skin model from the face, the hand or a box, and the "
             "mask it would give (nothing is applied)", response_model=None)
async def calibration_preview(req: PreviewRequest, request: Request) -> dict[str, Any] | JSONResponse:
    if not can_write(request):
        return unauthorized()
    graph = request.app.state.graph
    if "frames" not in graph.slots:
        return _error("this server has no camera image (handtrack fuse)")
    frame = graph.slots["frames"].value
    if frame is None:
        return _error("no frame yet")
    out = await asyncio.to_thread(preview, graph.config, frame, graph.slots["skin"].value, req)
    return _error(out) if isinstance(out, str) else out
