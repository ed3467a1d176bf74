"""``/rosbridge``: the rosbridge v2 protocol (JSON over WebSocket), so ROS tooling (roslibpy,
roslibjs pages, a ROS node behind a rosbridge client) consumes our output without custom code.

Operations: ``subscribe`` (with ``throttle_rate`` in ms and ``queue_length``), ``unsubscribe``,
``advertise``, ``unadvertise``, ``publish`` (relayed to this server's other rosbridge subscribers
of an advertised topic), ``call_service`` for the rosapi services that clients call (``server.rosapi``:
topics and their types, full message definitions and typedefs, services and their types, the node,
the time, the ROS version, and the running configuration as read-only parameters; any other service,
and ``set_param``/``delete_param``, get a ``service_response`` with ``result: false`` and the reason)
and ``op: "status"`` errors.
Topics: ``/hand_followed``, ``/object`` and the 15 joints as ``geometry_msgs/PointStamped``, and
``/tf`` as ``tf2_msgs/TFMessage``: ``robot.base_frame_id`` -> ``camera.frame_id`` and the frames
``hand_followed``, ``object`` and the joints (tf2 names, no leading slash) relative to the output
frame (``output.frame``). ``rosbridge.ros_version`` picks ROS 1
stamps (``secs``/``nsecs``, ``header.seq``) or ROS 2 (``sec``/``nanosec``).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from fastapi import APIRouter, WebSocket

from pipeline.publish import JOINT_TOPICS
from server.rosapi import (
    NODE,
    READ_ONLY,
    SERVICES,
    full_text,
    get_param,
    known,
    parameters,
    search_param,
    service_type,
    type_name,
)
from server.rosapi import typedefs as message_typedefs
from server.routes.stream import race
from server.security import admit

router = APIRouter(tags=["rosbridge"])

POINT = "geometry_msgs/PointStamped"
TF = "tf2_msgs/TFMessage"
POINT_TOPICS = ("/hand_followed", "/object", *JOINT_TOPICS)
TYPES = {**{t: POINT for t in POINT_TOPICS}, "/tf": TF}
ALIASES = {POINT: {"geometry_msgs/PointStamped", "geometry_msgs/msg/PointStamped"},
           TF: {"tf2_msgs/TFMessage", "tf2_msgs/msg/TFMessage", "tf/tfMessage"}}


def stamp(t: float, ros: int) -> dict[str, int]:
    secs = math.floor(t)
    nsecs = min(round((t - secs) * 1e9), 999_999_999)
    return {"secs": secs, "nsecs": nsecs} if ros == 1 else {"sec": secs, "nanosec": nsecs}


def header(seq: int, t: float, frame_id: str, ros: int) -> dict[str, Any]:
    h: dict[str, Any] = {"stamp": stamp(t, ros), "frame_id": frame_id}
    if ros == 1:
        h = {"seq": seq, **h}
    return h


def point_stamped(msg: dict[str, Any], ros: int) -> dict[str, Any] | None:
    p = msg.get("position")
    if p is None:
        return None  # no position, no message: a ROS consumer never sees an invented point
    return {"header": header(msg["seq"], msg["stamp"], msg["frame_id"], ros),
            "point": {"x": p["x"], "y": p["y"], "z": p["z"]}}


def tf_message(frame: dict[str, dict[str, Any]], ros: int,
               base: tuple[str, str, Any] | None = None) -> dict[str, Any] | None:
    """The frame's positions as tf2 transforms (None when it has none); with ``base`` ((base frame,
    camera frame, robot.base_from_camera)), the robot's base -> camera transform first."""
    transforms = []
    for topic, msg in frame.items():
        p = msg.get("position")
        if p is None:
            continue
        transforms.append({
            "header": header(msg["seq"], msg["stamp"], msg["frame_id"], ros),
            "child_frame_id": topic.lstrip("/"),
            "transform": {"translation": {"x": p["x"], "y": p["y"], "z": p["z"]},
                          "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
        })
    if not transforms:
        return None
    if base is not None:
        parent, child, b = base
        first = next(iter(frame.values()))
        (tx, ty, tz), (qx, qy, qz, qw) = b.translation_m, b.rotation_xyzw
        transforms.insert(0, {
            "header": header(first["seq"], first["stamp"], parent, ros), "child_frame_id": child,
            "transform": {"translation": {"x": tx, "y": ty, "z": tz}, "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}},
        })
    return {"transforms": transforms}


@dataclass
class Subscriber:
    topic: str
    ids: set[str] = field(default_factory=set)
    throttle_s: float = 0.0
    queue: deque[str] = field(default_factory=lambda: deque(maxlen=1))
    last_sent: float = 0.0
    dropped: int = 0


class Session:
    """One rosbridge connection: its subscriptions and advertisements."""

    def __init__(self, ws: WebSocket, hub: RosHub):
        self.ws = ws
        self.hub = hub
        self.subs: dict[str, Subscriber] = {}
        self.advertised: dict[str, str] = {}
        self.ready = asyncio.Event()

    async def send(self, obj: dict[str, Any]) -> None:
        await self.ws.send_text(json.dumps(obj, separators=(",", ":")))

    async def error(self, msg: str, op_id: Any = None, level: str = "error") -> None:
        out: dict[str, Any] = {"op": "status", "level": level, "msg": msg}
        if op_id is not None:
            out["id"] = op_id
        await self.send(out)

    def offer(self, topic: str, text: str) -> None:
        sub = self.subs.get(topic)
        if sub is None:
            return
        if sub.queue.maxlen is not None and len(sub.queue) == sub.queue.maxlen:
            sub.dropped += 1
        sub.queue.append(text)
        self.ready.set()

    async def pump(self) -> None:
        timeout = self.ws.app.state.graph.config.server.client_timeout_s
        while True:
            self.ready.clear()
            now = time.monotonic()
            next_due = math.inf
            for sub in list(self.subs.values()):
                if not sub.queue:
                    continue
                due = sub.last_sent + sub.throttle_s
                if now >= due:
                    # Throttled: the newest message wins; unthrottled: the queue in order.
                    texts = [sub.queue.pop()] if sub.throttle_s > 0 else list(sub.queue)
                    sub.queue.clear()
                    sub.last_sent = now
                    for text in texts:
                        await asyncio.wait_for(self.ws.send_text(text), timeout)
                else:
                    next_due = min(next_due, due)
            wait = None if math.isinf(next_due) else max(next_due - time.monotonic(), 0.0005)
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self.ready.wait(), wait)

    async def handle(self, text: str) -> None:
        try:
            msg = json.loads(text)
        except ValueError as exc:
            await self.error(f"not JSON: {exc}")
            return
        if not isinstance(msg, dict) or not isinstance(msg.get("op"), str):
            await self.error("a rosbridge message is a JSON object with an 'op'")
            return
        op, op_id = msg["op"], msg.get("id")
        topic: str = msg.get("topic")  # type: ignore[assignment]
        if op in ("subscribe", "unsubscribe", "advertise", "unadvertise", "publish") and not isinstance(topic, str):
            await self.error(f"{op}: 'topic' (a string) is required", op_id)
            return
        if op == "subscribe":
            await self._subscribe(msg, op_id, topic)
        elif op == "unsubscribe":
            sub = self.subs.get(topic)
            if sub is None:
                await self.error(f"unsubscribe: not subscribed to {topic}", op_id, "warning")
                return
            sub.ids.discard(str(op_id))
            if not sub.ids:
                del self.subs[topic]
        elif op == "advertise":
            kind = msg.get("type")
            if not isinstance(kind, str) or "/" not in kind:
                await self.error("advertise: 'type' such as 'geometry_msgs/PointStamped' is required", op_id)
                return
            if topic in TYPES and kind not in ALIASES[TYPES[topic]]:
                await self.error(f"advertise: {topic} is {TYPES[topic]} here, not {kind}", op_id)
                return
            self.advertised[topic] = kind
            self.hub.advertise(topic, kind)
        elif op == "unadvertise":
            self.advertised.pop(topic, None)
        elif op == "publish":
            if topic not in self.advertised:
                await self.error(f"publish: advertise {topic} first", op_id)
                return
            if topic in TYPES:
                await self.error(f"publish: {topic} is published by this server only", op_id)
                return
            if not isinstance(msg.get("msg"), dict):
                await self.error("publish: 'msg' (an object) is required", op_id)
                return
            self.hub.relay(topic, msg["msg"], self)
        elif op == "call_service":
            await self._call_service(msg, op_id)
        elif op in ("set_level", "status"):
            pass
        else:
            await self.error(f"unsupported op {op!r} (subscribe, unsubscribe, advertise, unadvertise, publish, "
                             "call_service)", op_id)

    def _topics(self) -> dict[str, str]:
        """Every topic a client can subscribe to here, with its type (ours, then advertised ones)."""
        return {**TYPES, **{t: k for t, k in self.hub.types.items() if t not in TYPES}}

    async def _call_service(self, msg: dict[str, Any], op_id: Any) -> None:
        service = msg.get("service")
        args = msg.get("args") or {}
        ros = self.ws.app.state.graph.config.rosbridge.ros_version

        async def reply(values: Any, result: bool = True) -> None:
            out: dict[str, Any] = {"op": "service_response", "service": service, "values": values, "result": result}
            if op_id is not None:
                out["id"] = op_id
            await self.send(out)

        if not isinstance(service, str):
            await self.error("call_service: 'service' (a string) is required", op_id)
            return
        if not isinstance(args, (dict, list)):
            await reply("args must be an object", False)
            return
        topics = self._topics()

        def spelt(kind: str) -> str:  # our types in this ROS version's spelling
            return type_name(kind, ros) if known(kind) else kind

        def arg(name: str) -> Any:
            return args.get(name) if isinstance(args, dict) else (args[0] if args else None)

        cfg = self.ws.app.state.graph.config
        if service == "/rosapi/topics":
            await reply({"topics": list(topics), "types": [spelt(k) for k in topics.values()]})
        elif service == "/rosapi/topic_type":
            topic = arg("topic")
            await reply({"type": spelt(topics[topic]) if topic in topics else ""})
        elif service == "/rosapi/topics_for_type":
            kind = arg("type")
            await reply({"topics": [t for t, k in topics.items()
                                    if kind in (k, spelt(k)) or kind in ALIASES.get(k, ())]})
        elif service == "/rosapi/topics_and_raw_types":
            await reply({"topics": list(topics), "types": [spelt(k) for k in topics.values()],
                         "typedefs_full_text": [full_text(k, ros) if known(k) else "" for k in topics.values()]})
        elif service == "/rosapi/services":
            await reply({"services": list(SERVICES)})
        elif service == "/rosapi/service_type":
            await reply({"type": service_type(str(arg("service")), ros)})
        elif service == "/rosapi/services_for_type":
            await reply({"services": [s for s in SERVICES if service_type(s, ros) == arg("type")]})
        elif service == "/rosapi/service_providers":
            await reply({"providers": [NODE] if arg("service") in SERVICES else []})
        elif service == "/rosapi/service_node":
            await reply({"node": NODE if arg("service") in SERVICES else ""})
        elif service == "/rosapi/nodes":
            await reply({"nodes": [NODE]})
        elif service == "/rosapi/node_details":
            ours = arg("node") == NODE
            await reply({"subscribing": [], "publishing": list(TYPES) if ours else [],
                         "services": list(SERVICES) if ours else []})
        elif service == "/rosapi/publishers":
            await reply({"publishers": [NODE] if arg("topic") in TYPES else []})
        elif service == "/rosapi/subscribers":
            await reply({"subscribers": []})
        elif service == "/rosapi/action_servers":
            await reply({"action_servers": []})
        elif service == "/rosapi/message_details":
            defs = message_typedefs(str(arg("type")), ros)
            if defs is None:
                await reply(f"message type {arg('type')} is not known here; known: "
                            f"{', '.join(sorted({spelt(k) for k in TYPES.values()}))} and their parts", False)
            else:
                await reply({"typedefs": defs})
        elif service == "/rosapi/get_time":
            await reply({"time": stamp(time.time(), ros)})
        elif service == "/rosapi/get_ros_version":
            await reply({"version": ros, "distro": ""})  # no ROS distribution runs here
        elif service == "/rosapi/get_param_names":
            await reply({"names": list(parameters(cfg, ros))})
        elif service == "/rosapi/get_param":
            found, value = get_param(cfg, str(arg("name")), ros)
            default = arg("default_value") if isinstance(args, dict) else None
            # rosapi's answer: the value as JSON text; a missing one gives the default (as sent, or null).
            await reply({"value": json.dumps(value) if found else (default if default else "null")})
        elif service == "/rosapi/has_param":
            await reply({"exists": get_param(cfg, str(arg("name")), ros)[0]})
        elif service == "/rosapi/search_param":
            await reply({"global_name": search_param(cfg, str(arg("name")))})
        elif service in ("/rosapi/set_param", "/rosapi/delete_param"):
            await reply(READ_ONLY, False)
        else:
            await reply(f"service {service} is not served here; services: {', '.join(SERVICES)}", False)

    async def _subscribe(self, msg: dict[str, Any], op_id: Any, topic: str) -> None:
        kind = msg.get("type")
        known = TYPES.get(topic) or self.hub.types.get(topic)
        waiting = known is None
        if waiting:
            # As rosbridge does: with its type, a topic nobody advertises yet is subscribed to and
            # waits for a client to advertise and publish it (the subscriber may simply come first).
            if not (isinstance(kind, str) and "/" in kind):
                await self.error(f"subscribe: unknown topic {topic} (give its 'type' to wait for a client to "
                                 f"advertise it); topics: {', '.join([*TYPES, *self.hub.types])}", op_id)
                return
            known = kind
        if kind and known in ALIASES and kind not in ALIASES[known]:
            await self.error(f"subscribe: {topic} is {known}, not {kind}", op_id)
            return
        try:
            throttle_ms = float(msg.get("throttle_rate", 0) or 0)
            queue_length = int(msg.get("queue_length", 0) or 0)
        except (TypeError, ValueError):
            await self.error("subscribe: throttle_rate and queue_length must be numbers", op_id)
            return
        if throttle_ms < 0 or queue_length < 0:
            await self.error("subscribe: throttle_rate and queue_length must not be negative", op_id)
            return
        cap = self.ws.app.state.graph.config.rosbridge.max_queue
        sub = self.subs.get(topic) or Subscriber(topic)
        sub.ids.add(str(op_id))
        sub.throttle_s = throttle_ms / 1000.0
        sub.queue = deque(sub.queue, maxlen=max(1, min(queue_length, cap)))
        self.subs[topic] = sub
        if waiting:
            await self.error(f"subscribe: {topic} is not published yet; waiting for a client to advertise it",
                             op_id, "warning")


class RosHub:
    """Turns bus messages into rosbridge ``publish`` messages (serialised once for all sessions)."""

    def __init__(self) -> None:
        self.sessions: set[Session] = set()
        self.types: dict[str, str] = {}  # topics advertised by clients
        self._seq = -1
        self._frame: dict[str, dict[str, Any]] = {}

    def advertise(self, topic: str, kind: str) -> None:
        self.types.setdefault(topic, kind)

    def relay(self, topic: str, msg: dict[str, Any], sender: Session) -> None:
        text = json.dumps({"op": "publish", "topic": topic, "msg": msg}, separators=(",", ":"))
        for s in self.sessions:
            if s is not sender:
                s.offer(topic, text)

    def on_bus(self, text: str, ros: int, base: tuple[str, str, Any] | None = None) -> None:
        msg = json.loads(text)
        topic = msg["topic"]
        if topic in POINT_TOPICS and any(topic in s.subs for s in self.sessions):
            body = point_stamped(msg, ros)
            if body is not None:
                out = json.dumps({"op": "publish", "topic": topic, "msg": body}, separators=(",", ":"))
                for s in self.sessions:
                    s.offer(topic, out)
        # /tf: one message per frame, sent when its /hand_followed (published last) arrives.
        if msg["seq"] != self._seq:
            self._seq, self._frame = msg["seq"], {}
        if topic in POINT_TOPICS:
            self._frame[topic] = msg
        if topic == "/hand_followed":
            tf = tf_message(self._frame, ros, base)
            self._frame = {}
            if tf is not None and any("/tf" in s.subs for s in self.sessions):
                out = json.dumps({"op": "publish", "topic": "/tf", "msg": tf}, separators=(",", ":"))
                for s in self.sessions:
                    s.offer("/tf", out)


@router.websocket("/rosbridge")
async def rosbridge(ws: WebSocket) -> None:
    if not await admit(ws):
        return
    await ws.accept()
    app = ws.app
    graph = app.state.graph
    hub: RosHub = app.state.roshub
    session = Session(ws, hub)
    hub.sessions.add(session)
    if len(hub.sessions) == 1:
        app.state.rostask = asyncio.create_task(_feed(app))

    async def listen() -> None:
        while True:
            m = await ws.receive()
            if m["type"] == "websocket.disconnect":
                return
            if m.get("text") is not None:
                await session.handle(m["text"])
            else:
                await session.error("binary frames are not supported; send JSON text")

    try:
        await race(session.pump(), listen())
    finally:
        hub.sessions.discard(session)
        graph.bus.dropped_elsewhere += sum(s.dropped for s in session.subs.values())
        if not hub.sessions and getattr(app.state, "rostask", None) is not None:
            app.state.rostask.cancel()
            app.state.rostask = None


async def _feed(app: Any) -> None:
    """While any rosbridge session is open, read every topic from the bus into the hub."""
    graph = app.state.graph
    sub = graph.bus.subscribe(None, maxsize=256)
    try:
        while True:
            text = await sub.get()
            cfg = graph.config
            app.state.roshub.on_bus(text, cfg.rosbridge.ros_version,
                                    (cfg.robot.base_frame_id, cfg.camera.frame_id, cfg.robot.base_from_camera))
    finally:
        graph.bus.unsubscribe(sub)
