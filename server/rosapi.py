"""What rosapi answers about this server, as rosbridge clients ask it (roslibpy's ``get_*`` calls,
roslibjs's ``Ros.get*``, ROS tools): message definitions (full text and rosapi typedefs), the
services and their types, the node, and the running configuration as read-only parameters.

Pure functions of the configuration and the ROS flavour (``rosbridge.ros_version``); the rosbridge
session (``server.routes.rosbridge``) turns them into ``service_response`` messages.
"""

from __future__ import annotations

from typing import Any

from pipeline.config import Config, public_dump

NODE = "/handtrack"

# Full message definitions (ROS 1 spelling), as ``gendeps --cat`` prints them: field types within
# the owner's package may be short ("Point"), ``Header`` is std_msgs/Header.
_SEP = "\n" + "=" * 80 + "\n"
_DEFS_1 = {
    "std_msgs/Header": "uint32 seq\ntime stamp\nstring frame_id",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w",
    "geometry_msgs/Transform": "Vector3 translation\nQuaternion rotation",
    "geometry_msgs/TransformStamped": "Header header\nstring child_frame_id\nTransform transform",
    "geometry_msgs/PointStamped": "Header header\nPoint point",
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms",
}
# ROS 2's Header has no seq, and its stamp is builtin_interfaces/Time.
_DEFS_2 = {**_DEFS_1, "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id",
           "builtin_interfaces/Time": "int32 sec\nuint32 nanosec"}
_DEPS = {
    "geometry_msgs/PointStamped": ("std_msgs/Header", "geometry_msgs/Point"),
    "tf2_msgs/TFMessage": ("geometry_msgs/TransformStamped", "std_msgs/Header", "geometry_msgs/Transform",
                           "geometry_msgs/Vector3", "geometry_msgs/Quaternion"),
}
# Primitive types need no typedef; ROS 2's rosapi spells them as IDL does.
_PRIMITIVES = {"bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64",
               "float32", "float64", "string"}
_IDL = {"float64": "double", "float32": "float", "bool": "boolean", "byte": "octet"}
# What rosapi's own typedef of ROS 1's builtin time looks like (it mocks one up the same way).
_TIME_1 = {"type": "time", "fieldnames": ["secs", "nsecs"], "fieldtypes": ["int32", "int32"],
           "fieldarraylen": [-1, -1], "examples": ["0", "0"], "constnames": [], "constvalues": []}

# The rosapi services served here, with their service types.
SERVICES = {
    "/rosapi/topics": "Topics", "/rosapi/topic_type": "TopicType", "/rosapi/topics_for_type": "TopicsForType",
    "/rosapi/topics_and_raw_types": "TopicsAndRawTypes", "/rosapi/services": "Services",
    "/rosapi/service_type": "ServiceType", "/rosapi/services_for_type": "ServicesForType",
    "/rosapi/service_providers": "ServiceProviders", "/rosapi/service_node": "ServiceNode",
    "/rosapi/nodes": "Nodes", "/rosapi/node_details": "NodeDetails", "/rosapi/publishers": "Publishers",
    "/rosapi/subscribers": "Subscribers", "/rosapi/action_servers": "GetActionServers",
    "/rosapi/message_details": "MessageDetails", "/rosapi/get_time": "GetTime",
    "/rosapi/get_ros_version": "GetROSVersion", "/rosapi/get_param_names": "GetParamNames",
    "/rosapi/get_param": "GetParam", "/rosapi/has_param": "HasParam", "/rosapi/search_param": "SearchParam",
    "/rosapi/set_param": "SetParam", "/rosapi/delete_param": "DeleteParam",
}
READ_ONLY = ("parameters are read-only over rosbridge (a robot's neighbour should not retune it by "
             "accident): change them with PATCH /api/config, validated and token-protected when a token is set")


def type_name(kind: str, ros: int) -> str:
    """``geometry_msgs/PointStamped`` (ROS 1) or ``geometry_msgs/msg/PointStamped`` (ROS 2)."""
    pkg, _, name = base_name(kind).rpartition("/")
    return f"{pkg}/msg/{name}" if ros == 2 else f"{pkg}/{name}"


def base_name(kind: str) -> str:
    """Either spelling back to ``pkg/Name``."""
    return kind.replace("/msg/", "/")


def service_type(service: str, ros: int) -> str:
    """``rosapi/Topics`` (ROS 1) or ``rosapi_msgs/srv/Topics`` (ROS 2); "" for a service not served here."""
    name = SERVICES.get(service)
    if name is None:
        return ""
    return f"rosapi_msgs/srv/{name}" if ros == 2 else f"rosapi/{name}"


def known(kind: str) -> bool:
    return base_name(kind) in _DEFS_1


def full_text(kind: str, ros: int) -> str:
    """The full definition, dependencies after it (``MSG: <type>``), as topics_and_raw_types gives it."""
    defs = _DEFS_2 if ros == 2 else _DEFS_1
    kind = base_name(kind)
    deps = list(_DEPS.get(kind, ()))
    if ros == 2 and "std_msgs/Header" in deps:
        deps.append("builtin_interfaces/Time")
    parts = [defs[kind]] + [f"MSG: {type_name(d, ros)}\n{defs[d]}" for d in deps]
    return _SEP.join(parts)


def _resolve(field_type: str, owner: str) -> str:
    """A field's type in full: ``Header`` -> ``std_msgs/Header``, ``Point`` in geometry_msgs ->
    ``geometry_msgs/Point``; ROS 1's ``time`` stays (ROS 2 has no such field here)."""
    if field_type in _PRIMITIVES or field_type == "time" or "/" in field_type:
        return field_type
    if field_type == "Header":
        return "std_msgs/Header"
    return f"{owner.split('/')[0]}/{field_type}"


def _fields(kind: str, ros: int) -> list[tuple[str, str, int]]:
    """(name, full type, rosapi array length: -1 not an array, 0 a variable one) of each field."""
    out = []
    for line in (_DEFS_2 if ros == 2 else _DEFS_1)[kind].splitlines():
        ftype, fname = line.split()
        arraylen = 0 if ftype.endswith("[]") else -1
        out.append((fname, _resolve(ftype.removesuffix("[]"), kind), arraylen))
    return out


def _example(ftype: str, arraylen: int) -> str:
    if arraylen >= 0:
        return "[]"
    if ftype not in _PRIMITIVES:
        return "{}"
    return "" if ftype == "string" else "0.0" if ftype.startswith("float") else "0"


def _typedef(kind: str, ros: int) -> dict[str, Any]:
    fields = _fields(kind, ros)
    return {"type": kind, "fieldnames": [f[0] for f in fields],
            "fieldtypes": [_IDL.get(f[1], f[1]) if ros == 2 else f[1] for f in fields],
            "fieldarraylen": [f[2] for f in fields], "examples": [_example(f[1], f[2]) for f in fields],
            "constnames": [], "constvalues": []}


def typedefs(kind: str, ros: int) -> list[dict[str, Any]] | None:
    """rosapi's message_details: the type's typedef, then those of every type in it (each once, depth
    first, as rosapi orders them); None for a type not known here."""
    root = base_name(kind)
    if root not in _DEFS_1:
        return None
    out: list[dict[str, Any]] = []
    seen: set[str] = set()

    def walk(k: str) -> None:
        if k in seen:
            return
        seen.add(k)
        if k == "time":
            out.append(dict(_TIME_1))
            return
        out.append(_typedef(k, ros))
        for _, sub, _ in _fields(k, ros):
            if sub not in _PRIMITIVES:
                walk(sub)

    walk(root)
    return out


def parameters(cfg: Config, ros: int) -> dict[str, Any]:
    """The running configuration as parameters of node ``/handtrack`` (the token masked, as on
    ``GET /api/config``): ROS 1 names ``/handtrack/hand/gate_m``, ROS 2 ``/handtrack:hand.gate_m``
    (rosapi's ``node:parameter``). Lists are single parameters."""
    out: dict[str, Any] = {}

    def walk(prefix: list[str], v: Any) -> None:
        if isinstance(v, dict) and v:
            for k, sub in v.items():
                walk([*prefix, str(k)], sub)
        else:
            out[f"{NODE}:{'.'.join(prefix)}" if ros == 2 else "/".join([NODE, *prefix])] = v

    walk([], public_dump(cfg))
    return out


def get_param(cfg: Config, name: str, ros: int) -> tuple[bool, Any]:
    """(found, value). ROS 1 also answers a namespace (``/handtrack/hand``) with its dictionary, as
    the ROS 1 parameter server does."""
    flat = parameters(cfg, ros)
    if name in flat:
        return True, flat[name]
    if ros == 1:
        path = [p for p in name.strip("/").split("/") if p]
        if path and path[0] == NODE.strip("/"):
            v: Any = public_dump(cfg)
            for p in path[1:]:
                if not isinstance(v, dict) or p not in v:
                    return False, None
                v = v[p]
            return True, v
    return False, None


def search_param(cfg: Config, name: str) -> str:
    """ROS 1's search_param from this node: the full name of ``name`` under ``/handtrack``, or ""."""
    full = f"{NODE}/{name.strip('/')}"
    return full if get_param(cfg, full, 1)[0] else ""
