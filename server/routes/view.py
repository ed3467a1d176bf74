"""``/ws/view``: a downscaled JPEG of the latest frame with everything the pipeline saw, for the page.

It reads what the graph publishes (the latest frame, skin result, joints, faces, pose) at its own
low rate and does its work (resize, JPEG, a skin mask of the small image) in a thread, so the
pipeline never waits for it and never pays for it.
"""

from __future__ import annotations

import asyncio
import base64
import time
from typing import Any

import cv2
import numpy as np
from fastapi import APIRouter, WebSocket

from pipeline.config import JOINT_NAMES, Config
from pipeline.messages import Frame, HandPose, Joints, SkinResult
from pipeline.skin.colour import Ranges, skin_mask, white_balanced
from server.routes.stream import race
from server.security import admit

router = APIRouter(tags=["streams"])

BONES = [("head", "neck"), ("neck", "torso"), ("neck", "left_shoulder"), ("neck", "right_shoulder"),
         ("left_shoulder", "left_elbow"), ("left_elbow", "left_hand"), ("right_shoulder", "right_elbow"),
         ("right_elbow", "right_hand"), ("torso", "left_hip"), ("torso", "right_hip"), ("left_hip", "left_knee"),
         ("left_knee", "left_foot"), ("right_hip", "right_knee"), ("right_knee", "right_foot")]
J = {n: i for i, n in enumerate(JOINT_NAMES)}


def _project(p: Any, K: np.ndarray, scale: float) -> list[float] | None:
    if p is None:
        return None
    x, y, z = (float(v) for v in p)
    if not np.isfinite([x, y, z]).all() or z <= 0.05:
        return None
    return [round((K[0, 0] * x / z + K[0, 2]) * scale, 1), round((K[1, 1] * y / z + K[1, 2]) * scale, 1)]


def build_view(cfg: Config, frame: Frame, skin: SkinResult | None, joints: Joints | None, pose: HandPose | None,
               faces: Any, ranges: dict[str, Ranges] | None, width: int) -> dict[str, Any]:
    """The view message: JPEG, skin-mask PNG (alpha), and overlay geometry in view pixels."""
    h, w = frame.shape
    scale = width / w
    size = (width, max(1, round(h * scale)))
    small = cv2.resize(frame.rgb, size, interpolation=cv2.INTER_AREA)
    ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(small, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 70])
    depth = cv2.resize(frame.depth_mm, size, interpolation=cv2.INTER_NEAREST)
    band = (depth > 0) & (depth >= cfg.skin.depth.near_m * 1000) & (depth <= cfg.skin.depth.far_m * 1000)
    mask = np.zeros(band.shape, np.uint8)
    if band.any():
        # As the skin branch saw it: with the light's cast taken off where it did (cast fallback).
        px = white_balanced(frame.rgb, small[band], cfg.skin, skin is not None and skin.cast_off)
        mask[band] = skin_mask(px, cfg.skin.color_space, cfg.skin, ranges).astype(np.uint8) * 255
    _, png = cv2.imencode(".png", mask)
    K = frame.K
    ov: dict[str, Any] = {"candidates": [], "roi": None, "face_region": None, "heads": [], "face_boxes": [],
                          "joints": {}, "bones": [], "skin": None, "skeleton": None, "selected": None, "source": None}
    if skin is not None:
        ov["candidates"] = [{"bbox": [round(c * scale, 1) for c in cand.bbox_px], "points": cand.points,
                             "status": cand.status, "reason": cand.reason, "detail": cand.detail,
                             "score": cand.score,
                             "size_cm": [round(100 * x, 1) for x in cand.size_m], "track": cand.track,
                             "extremity": cand.extremity,
                             "robot_cm": round(100 * cand.distance_to_robot_m, 1),
                             "arm_cm": None if cand.arm_distance_m is None else round(100 * cand.arm_distance_m, 1)}
                            for cand in skin.candidates]
        ov["roi"] = [round(c * scale, 1) for c in skin.roi_px] if skin.roi_px else None
        ov["cast_off"] = skin.cast_off
        ov["depth_noise"] = skin.depth_noise
        ov["skin"] = _project(skin.object_m, K, scale)
        if cfg.face.remove_near_head:
            for hd in skin.heads_m:
                c = _project(hd, K, scale)
                if c is not None:
                    ov["heads"].append({"centre": c, "radius": round(K[0, 0] * cfg.face.radius_m / hd[2] * scale, 1)})
    if joints is not None:
        pts = {n: _project(joints.positions_m[i], K, scale) for n, i in J.items()}
        ov["joints"] = {n: p for n, p in pts.items() if p is not None}
        ov["bones"] = [[a, b] for a, b in BONES if pts.get(a) and pts.get(b)]
        head = joints.get(J["head"])
        c = _project(head, K, scale)
        if head is not None and c is not None and cfg.face.remove_near_head:
            ov["face_region"] = {"centre": c, "radius": round(K[0, 0] * cfg.face.radius_m / head[2] * scale, 1)}
    if faces is not None:
        ov["face_boxes"] = [[round(v * scale, 1) for v in b] for b in faces.boxes_px]
    if pose is not None:
        ov["skeleton"] = _project(pose.skeleton_m, K, scale)
        ov["selected"] = _project(pose.position_m, K, scale)
        ov["source"] = pose.source
    return {"type": "view", "seq": frame.seq, "stamp": frame.stamp_s, "width": size[0], "height": size[1],
            "frame_width": w, "frame_height": h,
            "jpeg": base64.b64encode(jpeg.tobytes()).decode() if ok else None,
            "mask": base64.b64encode(png.tobytes()).decode(), "overlays": ov}


@router.websocket("/ws/view")
async def ws_view(ws: WebSocket, fps: float = 5.0, width: int = 320) -> None:
    """The latest frame as a small JPEG with overlays, ``fps`` times a second (at most 15)."""
    if not await admit(ws):
        return
    await ws.accept()
    graph = ws.app.state.graph
    if "frames" not in graph.slots:  # handtrack fuse: no camera image here
        await ws.close(code=1008, reason="this server has no camera image (handtrack fuse)")
        return
    period = 1.0 / min(max(fps, 0.5), 15.0)
    width = min(max(width, 80), 1280)

    async def listen() -> None:
        while (await ws.receive())["type"] != "websocket.disconnect":
            pass

    async def produce() -> None:
        last_seq = -1
        while True:
            t0 = time.monotonic()
            s = graph.slots
            frame = s["frames"].value
            if frame is not None and frame.seq != last_seq:
                last_seq = frame.seq
                cfg = graph.config
                ranges = graph.skin_node.tuner.current() if cfg.skin.adaptive.enabled else None
                msg = await asyncio.to_thread(build_view, cfg, frame, s["skin"].value, s["joints"].value,
                                              s["poses"].value, s["faces"].value, ranges, width)
                await ws.send_json(msg)
            await asyncio.sleep(max(period - (time.monotonic() - t0), 0.01))

    await race(produce(), listen())
