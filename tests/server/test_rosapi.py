"""What rosapi answers about this server (``server.rosapi``): typedefs, parameters, service types."""

from __future__ import annotations

from pipeline.config import TOKEN_MASK, Config, apply_patch
from server.rosapi import SERVICES, full_text, get_param, parameters, search_param, service_type, typedefs


def test_typedefs_follow_rosapi_for_ros1() -> None:
    defs = typedefs("geometry_msgs/PointStamped", 1)
    assert defs is not None
    by = {d["type"]: d for d in defs}
    assert [d["type"] for d in defs] == ["geometry_msgs/PointStamped", "std_msgs/Header", "time", "geometry_msgs/Point"]
    assert by["geometry_msgs/PointStamped"]["fieldtypes"] == ["std_msgs/Header", "geometry_msgs/Point"]
    assert by["geometry_msgs/PointStamped"]["examples"] == ["{}", "{}"]
    assert by["std_msgs/Header"]["fieldnames"] == ["seq", "stamp", "frame_id"]
    assert by["time"]["fieldnames"] == ["secs", "nsecs"]
    assert by["geometry_msgs/Point"]["fieldtypes"] == ["float64"] * 3
    tf = typedefs("tf2_msgs/TFMessage", 1)
    assert tf is not None and tf[0]["fieldarraylen"] == [0] and tf[0]["examples"] == ["[]"]  # a variable array
    assert len({d["type"] for d in tf}) == len(tf)  # each type once


def test_typedefs_in_ros2_spelling() -> None:
    defs = typedefs("geometry_msgs/msg/PointStamped", 2)
    assert defs is not None
    by = {d["type"]: d for d in defs}
    assert by["std_msgs/Header"]["fieldtypes"] == ["builtin_interfaces/Time", "string"]
    assert by["builtin_interfaces/Time"]["fieldnames"] == ["sec", "nanosec"]
    assert by["geometry_msgs/Point"]["fieldtypes"] == ["double"] * 3  # IDL names, as ROS 2's rosapi gives
    assert typedefs("std_msgs/String", 1) is None
    assert "MSG: builtin_interfaces/msg/Time" in full_text("geometry_msgs/msg/PointStamped", 2)


def test_configuration_as_parameters() -> None:
    cfg = Config()
    p1, p2 = parameters(cfg, 1), parameters(cfg, 2)
    assert p1["/handtrack/hand/gate_m"] == cfg.hand.gate_m == p2["/handtrack:hand.gate_m"]
    assert p1["/handtrack/robot/position_m"] == list(cfg.robot.position_m)  # a list is one parameter
    assert get_param(cfg, "/handtrack/hand", 1) == (True, cfg.hand.model_dump(mode="json"))  # a namespace
    assert get_param(cfg, "/handtrack/hand/nope", 1) == (False, None)
    assert get_param(cfg, "/handtrack:hand", 2) == (False, None)  # ROS 2: parameters only
    assert search_param(cfg, "hand/gate_m") == "/handtrack/hand/gate_m" and search_param(cfg, "nope") == ""
    secret = apply_patch(cfg, {"server": {"token": "s3cret-token"}})
    for ros in (1, 2):
        values = parameters(secret, ros).values()
        assert "s3cret-token" not in repr(list(values)) and TOKEN_MASK in values


def test_service_types() -> None:
    assert service_type("/rosapi/topics", 1) == "rosapi/Topics"
    assert service_type("/rosapi/get_param", 2) == "rosapi_msgs/srv/GetParam"
    assert service_type("/nope", 1) == ""
    assert all(s.startswith("/rosapi/") for s in SERVICES)
