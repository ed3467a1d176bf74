"""What the tracker sees, for Foxglove: a live Foxglove WebSocket server and/or an MCAP file, with
the ``foxglove-sdk`` (optional: ``pip install 'handtrack-rgbd[foxglove]'``).

Channels (Foxglove's own schemas, protobuf-encoded by the SDK; stamps are the frame's):

- ``/camera/image`` ``foxglove.CompressedImage`` (JPEG) and ``/camera/calibration``
  ``foxglove.CameraCalibration``, in the camera optical frame;
- ``/cloud`` ``foxglove.PointCloud``: the depth band's points (every ``foxglove.cloud_stride``-th
  pixel) with their colour;
- ``/scene`` ``foxglove.SceneUpdate``: the skeleton (joints and bones), every skin candidate (a
  box of its size, green followed, yellow another hand, red rejected, with its reason), the
  followed hand (``/hand_followed``), the skin hand (``/object``) and the removed face regions
  (spheres of ``face.radius_m`` at every known head);
- ``/tf`` ``foxglove.FrameTransforms``: ``robot.base_frame_id`` -> ``camera.frame_id``
  (``robot.base_from_camera``).

The node runs off the event loop after each frame's pose; with neither a server nor a file it
asks for nothing (``wants``), so it costs nothing when off.
"""

from __future__ import annotations

import logging
from typing import Any

import cv2
import numpy as np

from pipeline.config import JOINT_NAMES, Config
from pipeline.messages import Frame, HandPose, Joints, SkinResult
from pipeline.skin.depth import back_project, depth_candidates, pixels_at

log = logging.getLogger("handtrack.foxglove")

BONES = (("head", "neck"), ("neck", "torso"), ("neck", "left_shoulder"), ("neck", "right_shoulder"),
         ("left_shoulder", "left_elbow"), ("left_elbow", "left_hand"), ("right_shoulder", "right_elbow"),
         ("right_elbow", "right_hand"), ("torso", "left_hip"), ("torso", "right_hip"), ("left_hip", "left_knee"),
         ("left_knee", "left_foot"), ("right_hip", "right_knee"), ("right_knee", "right_foot"))
STATUS_RGBA = {"followed": (0.1, 0.9, 0.2, 0.6), "hand": (1.0, 0.85, 0.1, 0.5), "rejected": (0.95, 0.2, 0.2, 0.35)}
TOPICS = ("/camera/image", "/camera/calibration", "/cloud", "/scene", "/tf")


def _sdk() -> Any:
    try:
        import foxglove
    except ImportError:
        raise RuntimeError("Foxglove output needs the foxglove-sdk package: "
                           "pip install 'handtrack-rgbd[foxglove]'") from None
    return foxglove


class FoxgloveSink:
    """The channels of one Foxglove context (a live server, an MCAP file, or both)."""

    def __init__(self) -> None:
        fg = _sdk()
        from foxglove import channels as ch

        self.fg = fg
        self.context = fg.Context()
        ctx = self.context
        self.image = ch.CompressedImageChannel("/camera/image", context=ctx)
        self.calibration = ch.CameraCalibrationChannel("/camera/calibration", context=ctx)
        self.cloud = ch.PointCloudChannel("/cloud", context=ctx)
        self.scene = ch.SceneUpdateChannel("/scene", context=ctx)
        self.tf = ch.FrameTransformsChannel("/tf", context=ctx)
        self.server: Any = None
        self.server_port: int | None = None
        self.mcap: Any = None

    def start_server(self, host: str, port: int) -> int:
        self.server = self.fg.start_server(name="handtrack", host=host, port=port, context=self.context)
        self.server_port = int(self.server.port)
        log.info("Foxglove WebSocket server on ws://%s:%d", host, self.server_port)
        return self.server_port

    def stop_server(self) -> None:
        if self.server is not None:
            self.server.stop()
            self.server, self.server_port = None, None

    def open_mcap(self, path: str) -> None:
        self.mcap = self.fg.open_mcap(path, allow_overwrite=True, context=self.context)

    def close(self) -> None:
        self.stop_server()
        if self.mcap is not None:
            self.mcap.close()
            self.mcap = None

    def write(self, cfg: Config, frame: Frame, skin: SkinResult | None, joints: Joints | None,
              pose: HandPose | None) -> None:
        """Log one frame on every channel."""
        from foxglove import messages as m

        fc = cfg.foxglove
        fid = cfg.camera.frame_id
        sec = int(np.floor(frame.stamp_s))
        ts = m.Timestamp(sec, round((frame.stamp_s - sec) * 1e9) % 1_000_000_000)
        log_ns = round(frame.stamp_s * 1e9)
        h, w = frame.shape

        # The image, at most image_width wide (JPEG of the full VGA frame is the dearest item here).
        bgr = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR)
        scale = min(1.0, fc.image_width / w)
        if scale < 1.0:
            bgr = cv2.resize(bgr, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        ok, jpg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, fc.jpeg_quality])
        if ok:
            self.image.log(m.CompressedImage(timestamp=ts, frame_id=fid, data=jpg.tobytes(), format="jpeg"),
                           log_time=log_ns)
        K = frame.K.astype(float)
        K[:2] *= scale  # the intrinsics of the (possibly) downscaled image
        P = np.hstack([K, np.zeros((3, 1))])
        self.calibration.log(m.CameraCalibration(
            timestamp=ts, frame_id=fid, width=round(w * scale), height=round(h * scale),
            distortion_model="plumb_bob", D=[0.0] * 5, K=[float(x) for x in K.ravel()],
            R=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], P=[float(x) for x in P.ravel()]), log_time=log_ns)

        # The depth band as a coloured cloud: x, y, z float32 + r, g, b, a uint8 (16 bytes a point).
        u, v, z = depth_candidates(frame.depth_mm, cfg.skin.depth.near_m, cfg.skin.depth.far_m, fc.cloud_stride)
        pts = back_project(u, v, z, frame.K)
        buf = np.zeros((pts.shape[0], 16), np.uint8)
        buf[:, :12] = pts.astype("<f4").view(np.uint8).reshape(-1, 12)
        buf[:, 12:15] = pixels_at(frame.rgb, u, v)
        buf[:, 15] = 255
        F = m.PackedElementFieldNumericType
        fields = [m.PackedElementField(name=n, offset=o, type=t) for n, o, t in (
            ("x", 0, F.Float32), ("y", 4, F.Float32), ("z", 8, F.Float32), ("red", 12, F.Uint8),
            ("green", 13, F.Uint8), ("blue", 14, F.Uint8), ("alpha", 15, F.Uint8))]
        self.cloud.log(m.PointCloud(timestamp=ts, frame_id=fid, pose=_pose(m, (0.0, 0.0, 0.0)), point_stride=16,
                                    fields=fields, data=buf.tobytes()), log_time=log_ns)

        self.scene.log(m.SceneUpdate(entities=self._entities(m, cfg, ts, fid, skin, joints, pose)), log_time=log_ns)

        b = cfg.robot.base_from_camera
        t, q = b.translation_m, b.rotation_xyzw
        self.tf.log(m.FrameTransforms(transforms=[m.FrameTransform(
            timestamp=ts, parent_frame_id=cfg.robot.base_frame_id, child_frame_id=fid,
            translation=m.Vector3(x=t[0], y=t[1], z=t[2]), rotation=m.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))]),
            log_time=log_ns)

    @staticmethod
    def _entities(m: Any, cfg: Config, ts: Any, fid: str, skin: SkinResult | None, joints: Joints | None,
                  pose: HandPose | None) -> list[Any]:
        def entity(eid: str, **kw: Any) -> Any:
            return m.SceneEntity(timestamp=ts, frame_id=fid, id=eid, frame_locked=True, **kw)

        def sphere(p: Any, d: float, rgba: tuple[float, float, float, float]) -> Any:
            return m.SpherePrimitive(pose=_pose(m, p), size=m.Vector3(x=d, y=d, z=d), color=_colour(m, rgba))

        out = []
        if joints is not None:
            pos = {name: joints.get(i) for i, name in enumerate(JOINT_NAMES)}
            spheres = [sphere(p, 0.04, (0.2, 0.6, 1.0, 0.9)) for p in pos.values() if p is not None]
            seg = []
            for a, b in BONES:
                pa, pb = pos.get(a), pos.get(b)
                if pa is not None and pb is not None:
                    seg += [m.Point3(x=pa[0], y=pa[1], z=pa[2]), m.Point3(x=pb[0], y=pb[1], z=pb[2])]
            lines = [m.LinePrimitive(type=m.LinePrimitiveLineType.LineList, pose=_pose(m, (0.0, 0.0, 0.0)),
                                     thickness=0.01, points=seg, color=_colour(m, (0.2, 0.6, 1.0, 0.9)))] if seg else []
            out.append(entity("skeleton", spheres=spheres, lines=lines))
        if skin is not None:
            cubes, texts = [], []
            for c in skin.candidates:
                rgba = STATUS_RGBA.get(c.status, STATUS_RGBA["rejected"])
                sx, sy, sz = (max(s, 0.02) for s in c.size_m)
                cubes.append(m.CubePrimitive(pose=_pose(m, c.position_m), size=m.Vector3(x=sx, y=sy, z=sz),
                                             color=_colour(m, rgba)))
                label = c.status if c.reason is None else f"{c.reason} ({c.score:.2f})"
                texts.append(m.TextPrimitive(pose=_pose(m, c.position_m), billboard=True, font_size=12.0,
                                             scale_invariant=True, color=_colour(m, (1, 1, 1, 1)), text=label))
            out.append(entity("candidates", cubes=cubes, texts=texts))
            faces = [sphere(hd, 2 * cfg.face.radius_m, (1.0, 0.4, 0.8, 0.25)) for hd in skin.heads_m]
            out.append(entity("face", spheres=faces))
            out.append(entity("object", spheres=[sphere(skin.object_m, 0.05, (1.0, 0.6, 0.0, 0.8))]
                              if skin.object_m is not None else []))
        if pose is not None:
            out.append(entity("hand_followed", spheres=[sphere(pose.position_m, 0.07, (0.1, 1.0, 0.3, 0.9))]
                              if pose.position_m is not None else []))
        return out


def _pose(m: Any, p: Any) -> Any:
    return m.Pose(position=m.Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                  orientation=m.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))


def _colour(m: Any, rgba: tuple[float, float, float, float]) -> Any:
    return m.Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


class FoxgloveNode:
    """Graph node: after each frame's pose, the frame, its skin result, joints and pose to Foxglove
    (a live server when ``foxglove.enabled``; an MCAP file when built with ``mcap_path``)."""

    name = "foxglove"

    def __init__(self, mcap_path: str | None = None):
        self.mcap_path = mcap_path
        self.sink: FoxgloveSink | None = None
        self.waiting_reason: str | None = None
        self.port: int | None = None  # of the live server, once started

    def wants(self, cfg: Config, pose: Any) -> bool:
        return cfg.foxglove.enabled or self.mcap_path is not None

    def open(self) -> None:
        pass

    def close(self) -> None:
        if self.sink is not None:
            self.sink.close()
            self.sink = None
        self.port = None

    def _ensure(self, cfg: Config) -> FoxgloveSink:
        if self.sink is None:
            self.sink = FoxgloveSink()
            if self.mcap_path is not None:
                self.sink.open_mcap(self.mcap_path)
        fc = cfg.foxglove
        if fc.enabled and (self.sink.server is None or self.sink.server_port not in (fc.port, self.port)):
            self.sink.stop_server()
            self.port = self.sink.start_server(fc.host, fc.port)
        elif not fc.enabled and self.sink.server is not None:
            self.sink.stop_server()
            self.port = None
        return self.sink

    def process(self, cfg: Config, pose: HandPose, frame: Frame | None, skin: SkinResult | None,
                joints: Joints | None) -> HandPose:
        """Writes the frame; passes the pose on (offline, its output marks the frame as done)."""
        if frame is None or getattr(frame, "seq", None) != pose.seq:
            return pose  # the frame this pose came from is gone already (live: a newer one arrived)
        sink = self._ensure(cfg)
        sink.write(cfg, frame, skin if skin is not None and skin.seq == pose.seq else None,
                   joints if joints is not None and joints.seq == pose.seq else None, pose)
        return pose
