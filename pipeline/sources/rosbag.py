"""ROS 1 bags, ROS 2 bags and MCAP files (read with ``rosbags``, no ROS install) as recordings.

What is read, with the usual Kinect-driver topic names by default (``source.topics``):
``sensor_msgs/Image`` colour (rgb8, bgr8) and depth (16UC1 millimetres, 32FC1 metres), or an
organised ``sensor_msgs/PointCloud2`` with x, y, z and rgb fields; ``sensor_msgs/CameraInfo`` for
the intrinsics; and ``/tf`` from a body tracker: openni_tracker's ``head_1``, ``left_hand_1``, ...
(user id suffix) under ``openni_depth_frame``, composed through the tf tree into the colour
camera's optical frame. Colour and depth are paired by header stamp; the tracked user is the one
whose torso is nearest the robot. Errors name what is wrong: the file, the topic, the encoding.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.config import JOINT_NAMES, Config
from pipeline.geometry import matrix_to_quat
from pipeline.recording import Recording, RecordingError
from pipeline.sources.tf import TfBuffer, skeleton_at

log = logging.getLogger("handtrack.rosbag")

PAIR_TOLERANCE_S = 0.02
OPTICAL_FROM_LINK = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])  # REP 103


class BagError(RecordingError):
    pass


def _typestores() -> tuple[Any, Any]:
    try:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    except ImportError:
        raise BagError("reading ROS bags needs the rosbags library: pip install 'handtrack-rgbd[rosbag]'") from None

    tf_def = get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage")
    ros1 = get_typestore(Stores.ROS1_NOETIC)
    ros2 = get_typestore(Stores.ROS2_HUMBLE)
    for ts in (ros1, ros2):
        if "tf2_msgs/msg/TFMessage" not in ts.types:
            ts.register(tf_def)
    return ros1, ros2


def _stamp(header: Any) -> float:
    st = header.stamp
    return float(st.sec) + float(st.nanosec) * 1e-9


def decode_image(msg: Any, kind: str) -> np.ndarray:
    """Colour -> (H,W,3) uint8 RGB; depth -> (H,W) uint16 millimetres (0 = no reading)."""
    h, w, enc = int(msg.height), int(msg.width), str(msg.encoding).lower()
    data = np.asarray(msg.data, dtype=np.uint8)
    big = bool(msg.is_bigendian)
    if kind == "color":
        if enc not in ("rgb8", "bgr8"):
            raise BagError(f"unsupported colour encoding {msg.encoding!r} (rgb8 or bgr8)")
        img = data.reshape(h, int(msg.step))[:, : w * 3].reshape(h, w, 3)
        return np.ascontiguousarray(img[..., ::-1] if enc == "bgr8" else img)
    if enc in ("16uc1", "mono16"):
        u16 = np.dtype(">u2" if big else "<u2")
        return data.reshape(h, int(msg.step)).view(u16)[:, :w].astype(np.uint16)
    if enc == "32fc1":
        f32 = np.dtype(">f4" if big else "<f4")
        m = data.reshape(h, int(msg.step)).view(f32)[:, :w].astype(np.float32)
        mm = np.where(np.isfinite(m) & (m > 0), np.round(m * 1000.0), 0)
        return np.clip(mm, 0, 65535).astype(np.uint16)
    raise BagError(f"unsupported depth encoding {msg.encoding!r} (16UC1 millimetres or 32FC1 metres)")


def decode_points(msg: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Organised PointCloud2 (x, y, z, rgb) -> rgb (H,W,3), depth (H,W) mm, points (H,W,3) m."""
    h, w = int(msg.height), int(msg.width)
    if h <= 1:
        raise BagError("PointCloud2 is not organised (height 1): cannot make an image of it")
    fields = {f.name: f for f in msg.fields}
    for need in ("x", "y", "z"):
        if need not in fields or int(fields[need].datatype) != 7:
            raise BagError(f"PointCloud2 needs float32 field {need!r}; has {sorted(fields)}")
    colour = fields.get("rgb") or fields.get("rgba")
    if colour is None:
        raise BagError(f"PointCloud2 needs an 'rgb' field; has {sorted(fields)}")
    raw = np.asarray(msg.data, dtype=np.uint8).reshape(h, int(msg.row_step))[:, : w * int(msg.point_step)]
    raw = raw.reshape(h, w, int(msg.point_step))
    order = ">" if msg.is_bigendian else "<"

    def f32(off: int) -> np.ndarray:
        return np.ascontiguousarray(raw[..., off:off + 4]).view(np.dtype(order + "f4"))[..., 0]

    xyz = np.stack([f32(int(fields[k].offset)) for k in ("x", "y", "z")], axis=-1)
    packed = np.ascontiguousarray(raw[..., colour.offset:colour.offset + 4]).view(np.dtype(order + "u4"))[..., 0]
    rgb = np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=-1).astype(np.uint8)
    z = xyz[..., 2]
    depth = np.where(np.isfinite(z) & (z > 0), np.round(z * 1000.0), 0).astype(np.uint16)
    return rgb, depth, xyz


def intrinsics_from_points(xyz: np.ndarray) -> np.ndarray:
    """Fit fx, fy, cx, cy to an organised cloud (u = fx x/z + cx), for bags without CameraInfo."""
    h, w, _ = xyz.shape
    v, u = np.mgrid[0:h, 0:w]
    ok = np.isfinite(xyz).all(axis=-1) & (xyz[..., 2] > 0)
    if ok.sum() < 10:
        raise BagError("PointCloud2 has too few valid points to recover the intrinsics")
    a = xyz[ok][:, 0] / xyz[ok][:, 2]
    b = xyz[ok][:, 1] / xyz[ok][:, 2]
    fx, cx = np.linalg.lstsq(np.stack([a, np.ones_like(a)], 1), u[ok].astype(float), rcond=None)[0]
    fy, cy = np.linalg.lstsq(np.stack([b, np.ones_like(b)], 1), v[ok].astype(float), rcond=None)[0]
    return np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])


def _open(path: Path) -> Any:
    from rosbags.highlevel import AnyReader, AnyReaderError

    if not path.exists():
        raise BagError(f"{path}: no such bag")
    _, ros2 = _typestores()
    try:
        reader = AnyReader([path], default_typestore=ros2)
        reader.open()
    except (AnyReaderError, Exception) as exc:  # rosbags raises several kinds on a broken file
        raise BagError(f"{path}: not a readable ROS bag ({type(exc).__name__}: {exc})") from None
    return reader


IMAGE, INFO, CLOUD = "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo", "sensor_msgs/msg/PointCloud2"
COLOUR_ENCODINGS = ("rgb8", "bgr8")
DEPTH_ENCODINGS = ("16uc1", "mono16", "32fc1")


def _msgtype(conn: Any) -> str:
    # rosbags names ROS 1 types without "msg/" in some stores: compare one spelling
    pkg, _, name = str(conn.msgtype).rpartition("/")
    return conn.msgtype if "/msg/" in conn.msgtype else f"{pkg}/msg/{name}"


def inventory(reader: Any) -> list[dict[str, Any]]:
    """Every topic of an open bag: type, message count and, for images, the first message's encoding."""
    out = []
    for conn in sorted(reader.connections, key=lambda c: c.topic):
        row: dict[str, Any] = {"topic": conn.topic, "type": _msgtype(conn), "messages": int(conn.msgcount),
                               "encoding": None}
        if row["type"] == IMAGE and conn.msgcount:
            for c, _, raw in reader.messages(connections=[conn]):
                row["encoding"] = str(reader.deserialize(raw, c.msgtype).encoding)
                break
        out.append(row)
    return out


def resolve_topics(rows: list[dict[str, Any]], cfg: Config) -> tuple[dict[str, str | None], list[str]]:
    """The topic used for each role (color, depth, camera_info, points): the configured one when the
    bag has it; else the only candidate of the right message type (and, for images, encoding);
    several candidates: an error naming them. Returns the choice and what was substituted, and why."""
    tc = cfg.source.topics
    by_topic = {r["topic"]: r for r in rows}
    notes: list[str] = []

    def pick(role: str, want: str, cands: list[str], what: str) -> str | None:
        if want in by_topic:
            return want
        if len(cands) == 1:
            notes.append(f"source.topics.{role} {want} is not in the bag: using {cands[0]}, its only {what}")
            return cands[0]
        if len(cands) > 1:
            raise BagError(f"source.topics.{role} {want} is not in the bag and it has several {what} topics: "
                           f"{', '.join(cands)}; set source.topics.{role}")
        return None

    enc = {r["topic"]: (r["encoding"] or "").lower() for r in rows if r["type"] == IMAGE}
    colour = pick("color", tc.color, [t for t, e in enc.items() if e in COLOUR_ENCODINGS],
                  "colour image (sensor_msgs/Image, rgb8/bgr8)")
    depth = pick("depth", tc.depth, [t for t, e in enc.items() if e in DEPTH_ENCODINGS],
                 "depth image (sensor_msgs/Image, 16UC1/32FC1)")
    points = pick("points", tc.points, [r["topic"] for r in rows if r["type"] == CLOUD], "sensor_msgs/PointCloud2")
    infos = [r["topic"] for r in rows if r["type"] == INFO]
    if tc.camera_info not in by_topic and len(infos) > 1 and colour is not None:
        # ROS convention: an image's CameraInfo is published beside it, in the same namespace.
        beside = [t for t in infos if t.rsplit("/", 1)[0] == colour.rsplit("/", 1)[0]]
        if len(beside) == 1:
            notes.append(f"source.topics.camera_info {tc.camera_info} is not in the bag: using {beside[0]}, "
                         f"the CameraInfo beside {colour}")
            infos = beside
    info = pick("camera_info", tc.camera_info, infos, "sensor_msgs/CameraInfo")
    return {"color": colour, "depth": depth, "camera_info": info, "points": points}, notes


def list_bag(path: str | Path, cfg: Config) -> str:
    """``handtrack convert BAG --list``: the bag's topics, and which ones would be used for what."""
    p = Path(path)
    reader = _open(p)
    try:
        rows = inventory(reader)
    finally:
        reader.close()
    try:
        chosen, notes = resolve_topics(rows, cfg)
        problem = None
    except BagError as exc:
        chosen, notes, problem = {}, [], str(exc)
    role_of = {t: role for role, t in chosen.items() if t is not None}
    use_points = chosen.get("points") is not None and (chosen.get("color") is None or chosen.get("depth") is None)
    lines = ["| topic | type | messages | encoding | used as |", "|---|---|---|---|---|"]
    for r in rows:
        role = role_of.get(r["topic"], "")
        if (role in ("color", "depth") and use_points) or (role == "points" and not use_points):
            role = f"({role}, not needed)"
        if r["topic"] in (cfg.source.topics.tf, cfg.source.topics.tf_static) and r["type"].startswith("tf2_msgs"):
            role = "tf (skeleton)"
        lines.append(f"| {r['topic']} | {r['type']} | {r['messages']} | {r['encoding'] or ''} | {role} |")
    lines += [f"note: {n}" for n in notes]
    if problem:
        lines.append(f"error: {problem}")
    return "\n".join(lines)


def load_bag(path: str | Path, cfg: Config, progress: Callable[[int, int], None] | None = None,
             notes: list[str] | None = None) -> Recording:
    """Read a bag into a ``Recording`` (frames at the colour stamps that have a depth partner).
    Topics missing from the bag are replaced by the only one of their kind (``notes`` says which)."""
    p = Path(path)
    reader = _open(p)
    try:
        topics = {c.topic for c in reader.connections}
        chosen, subs = resolve_topics(inventory(reader), cfg)
        for note in subs:
            log.warning("%s: %s", p.name, note)
        if notes is not None:
            notes.extend(subs)
        tc = cfg.source.topics.model_copy(update={k: v for k, v in chosen.items() if v is not None})
        use_points = tc.points in topics and (tc.color not in topics or tc.depth not in topics)
        needed = [tc.points] if use_points else [tc.color, tc.depth]
        missing = [t for t in needed if t not in topics]
        if missing:
            raise BagError(f"{p}: topic(s) {', '.join(missing)} not in the bag; it has {', '.join(sorted(topics))}"
                           f" (set source.topics)")
        wanted = {*needed, tc.camera_info, tc.tf, tc.tf_static}
        conns = [c for c in reader.connections if c.topic in wanted]
        colour: list[tuple[float, np.ndarray]] = []
        depth: list[tuple[float, np.ndarray]] = []
        clouds: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []
        K: np.ndarray | None = None
        tf = TfBuffer()
        total = sum(c.msgcount for c in conns)
        for n, (conn, _, raw) in enumerate(reader.messages(connections=conns)):
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as exc:
                raise BagError(f"{p}: cannot decode a {conn.msgtype} on {conn.topic}: {exc}") from None
            if conn.topic == tc.color and not use_points:
                colour.append((_stamp(msg.header), decode_image(msg, "color")))
            elif conn.topic == tc.depth and not use_points:
                depth.append((_stamp(msg.header), decode_image(msg, "depth")))
            elif conn.topic == tc.points and use_points:
                clouds.append((_stamp(msg.header), *decode_points(msg)))
            elif conn.topic == tc.camera_info and K is None:
                k = getattr(msg, "K", None)
                if k is None:
                    k = msg.k
                K = np.asarray(k, dtype=np.float64).reshape(3, 3)
            elif conn.topic in (tc.tf, tc.tf_static):
                for tr in msg.transforms:
                    t, q = tr.transform.translation, tr.transform.rotation
                    tf.add(tr.header.frame_id, tr.child_frame_id, _stamp(tr.header), (t.x, t.y, t.z),
                           (q.x, q.y, q.z, q.w), static=conn.topic == tc.tf_static)
            if progress is not None and n % 50 == 0:
                progress(n, total)
    finally:
        reader.close()

    frames: list[tuple[float, np.ndarray, np.ndarray]] = []
    if use_points:
        if not clouds:
            raise BagError(f"{p}: no messages on {tc.points}")
        if K is None:
            K = intrinsics_from_points(clouds[0][3])
        frames = [(t, rgb, d) for t, rgb, d, _ in clouds]
    else:
        if not colour or not depth:
            raise BagError(f"{p}: no messages on {tc.color if not colour else tc.depth}")
        if K is None:
            raise BagError(f"{p}: no camera intrinsics: topic {tc.camera_info} missing (or use a PointCloud2)")
        d_stamps = np.array([t for t, _ in depth])
        for t, rgb in colour:
            j = int(np.argmin(np.abs(d_stamps - t)))
            if abs(d_stamps[j] - t) <= PAIR_TOLERANCE_S:
                if depth[j][1].shape != rgb.shape[:2]:
                    raise BagError(f"{p}: depth {depth[j][1].shape} and colour {rgb.shape[:2]} are not registered")
                frames.append((t, rgb, depth[j][1]))
        if not frames:
            raise BagError(f"{p}: no colour frame has a depth frame within {PAIR_TOLERANCE_S * 1000:.0f} ms")
    robot = np.asarray(cfg.robot.camera_position_m)
    has_skeleton = any(re.search(r"_[0-9]+$", f) for f in tf.frames())
    skel = (np.stack([skeleton_at(tf, t, cfg.source.frames.camera, cfg.source.frames.joint, robot)
                      for t, _, _ in frames]).astype(np.float32) if has_skeleton else None)
    return Recording(
        rgb=np.stack([f[1] for f in frames]), depth=np.stack([f[2] for f in frames]),
        stamp=np.array([f[0] for f in frames], dtype=np.float64), K=K, skeleton=skel)


def write_bag(rec: Recording, path: str | Path, cfg: Config, ros: int = 1, points: bool = False,
              depth_encoding: str = "16UC1", storage: str = "sqlite3", also_colour: str | None = None) -> None:
    """Write a recording as a bag a Kinect driver and openni_tracker would have produced (tests,
    interoperability): images or an organised cloud, camera info, the camera's tf and the joints
    as ``{joint}_1`` frames under ``openni_depth_frame``. ``also_colour``: the colour images on a
    second topic too (e.g. raw and rectified)."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2

    ros1, ros2 = _typestores()
    ts = ros1 if ros == 1 else ros2
    T = ts.types
    tc, fr = cfg.source.topics, cfg.source.frames
    p = Path(path)

    def header(t: float, frame: str) -> Any:
        sec = int(t)
        stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=round((t - sec) * 1e9))
        if ros == 1:
            return T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def tfs(t: float, pairs: list[tuple[str, str, np.ndarray, np.ndarray]]) -> Any:
        out = []
        for parent, child, r, tr in pairs:
            x, y, z, w = matrix_to_quat(r)
            out.append(T["geometry_msgs/msg/TransformStamped"](
                header=header(t, parent), child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=float(tr[0]), y=float(tr[1]), z=float(tr[2])),
                    rotation=T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w))))
        return T["tf2_msgs/msg/TFMessage"](transforms=out)

    def info(t: float, h: int, w: int) -> Any:
        kw = dict(header=header(t, fr.camera), height=h, width=w, distortion_model="plumb_bob",
                  binning_x=0, binning_y=0,
                  roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                              do_rectify=False))
        arrays = {"D": np.zeros(5), "K": rec.K.ravel().astype(np.float64), "R": np.eye(3).ravel(),
                  "P": np.hstack([rec.K, np.zeros((3, 1))]).ravel()}
        kw.update({(k if ros == 1 else k.lower()): v for k, v in arrays.items()})
        return T["sensor_msgs/msg/CameraInfo"](**kw)

    if ros == 1:
        writer: Any = Writer1(p)
    else:
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer2(p, version=9, storage_plugin=plugin)
    ser = ts.serialize_ros1 if ros == 1 else ts.serialize_cdr
    with writer:
        def conn(topic: str, kind: str) -> Any:
            return writer.add_connection(topic, kind, typestore=ts)

        c_tf = conn(tc.tf, "tf2_msgs/msg/TFMessage")
        c_info = conn(tc.camera_info, "sensor_msgs/msg/CameraInfo")
        c_col = c_dep = c_pts = None
        if points:
            c_pts = conn(tc.points, "sensor_msgs/msg/PointCloud2")
        else:
            c_col = conn(tc.color, "sensor_msgs/msg/Image")
            c_dep = conn(tc.depth, "sensor_msgs/msg/Image")
        c_col2 = conn(also_colour, "sensor_msgs/msg/Image") if also_colour and not points else None
        n, h, w = rec.rgb.shape[:3]
        link_from_optical = OPTICAL_FROM_LINK.T
        for i in range(n):
            t = float(rec.stamp[i]) + 1000.0  # bags start at a plausible epoch
            ns = int(t * 1e9)
            pairs = [("camera_link", fr.camera, link_from_optical, np.zeros(3)),
                     ("camera_link", "openni_depth_frame", np.eye(3), np.array([0.0, 0.02, 0.0]))]
            if rec.skeleton is not None:
                for j, name in enumerate(JOINT_NAMES):
                    pc = rec.skeleton[i, j].astype(np.float64)
                    if np.isfinite(pc).all():
                        pl = link_from_optical @ pc - np.array([0.0, 0.02, 0.0])  # in openni_depth_frame
                        pairs.append(("openni_depth_frame", fr.joint.format(joint=name, user=1), np.eye(3), pl))
            writer.write(c_tf, ns, ser(tfs(t, pairs), "tf2_msgs/msg/TFMessage"))
            writer.write(c_info, ns, ser(info(t, h, w), "sensor_msgs/msg/CameraInfo"))
            if points:
                d = rec.depth[i].astype(np.float32) / 1000.0
                v, u = np.mgrid[0:h, 0:w]
                x = (u - rec.K[0, 2]) * d / rec.K[0, 0]
                y = (v - rec.K[1, 2]) * d / rec.K[1, 1]
                z = np.where(d > 0, d, np.nan).astype(np.float32)
                x, y = np.where(d > 0, x, np.nan).astype(np.float32), np.where(d > 0, y, np.nan).astype(np.float32)
                c = rec.rgb[i].astype(np.uint32)
                packed = ((c[..., 0] << 16) | (c[..., 1] << 8) | c[..., 2]).astype(np.uint32)
                buf = np.zeros((h, w, 16), np.uint8)
                for k, arr in enumerate((x, y, z)):
                    buf[..., 4 * k:4 * k + 4] = arr[..., None].view(np.uint8).reshape(h, w, 4)
                buf[..., 12:16] = packed[..., None].view(np.uint8).reshape(h, w, 4)
                PF = T["sensor_msgs/msg/PointField"]
                msg = T["sensor_msgs/msg/PointCloud2"](
                    header=header(t, fr.camera), height=h, width=w,
                    fields=[PF(name=nm, offset=4 * k, datatype=7, count=1)
                            for k, nm in enumerate(("x", "y", "z", "rgb"))],
                    is_bigendian=False, point_step=16, row_step=16 * w, data=buf.ravel(), is_dense=False)
                writer.write(c_pts, ns, ser(msg, "sensor_msgs/msg/PointCloud2"))
            else:
                img = T["sensor_msgs/msg/Image"](header=header(t, fr.camera), height=h, width=w, encoding="rgb8",
                                                 is_bigendian=0, step=3 * w, data=rec.rgb[i].ravel())
                writer.write(c_col, ns, ser(img, "sensor_msgs/msg/Image"))
                if c_col2 is not None:
                    writer.write(c_col2, ns, ser(img, "sensor_msgs/msg/Image"))
                if depth_encoding == "32FC1":
                    dm = np.where(rec.depth[i] > 0, rec.depth[i] / 1000.0, np.nan).astype("<f4")
                    data, step = dm.view(np.uint8).ravel(), 4 * w
                else:
                    data, step = rec.depth[i].astype("<u2").view(np.uint8).ravel(), 2 * w
                dimg = T["sensor_msgs/msg/Image"](header=header(t, fr.camera), height=h, width=w,
                                                  encoding=depth_encoding, is_bigendian=0, step=step, data=data)
                writer.write(c_dep, ns, ser(dimg, "sensor_msgs/msg/Image"))
