"""Foxglove output: ``track --mcap`` writes every frame's channels; read back with the ``mcap``
reader and decoded with protobuf from the schemas stored in the file (as Foxglove decodes them)."""

from __future__ import annotations

import asyncio
from collections import defaultdict
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

from pipeline.config import Config, apply_patch
from pipeline.offline import track_async
from pipeline.sources.synthetic import synth_recording


def message_class(schema_name: str, file_descriptor_set: bytes) -> Any:
    """The protobuf class of a Foxglove schema, from its FileDescriptorSet (dependencies first)."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(file_descriptor_set)
    pool = descriptor_pool.DescriptorPool()
    pending = list(fds.file)
    while pending:  # add each file once the files it imports are in
        for fd in list(pending):
            try:
                pool.Add(fd)
                pending.remove(fd)
            except TypeError:
                continue
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def read_mcap(path: Path) -> dict[str, list[Any]]:
    out: dict[str, list[Any]] = defaultdict(list)
    classes: dict[int, Any] = {}
    with open(path, "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages():
            assert schema is not None and schema.encoding == "protobuf" and channel.message_encoding == "protobuf"
            if schema.id not in classes:
                classes[schema.id] = message_class(schema.name, schema.data)
            out[channel.topic].append((msg.log_time, classes[schema.id].FromString(msg.data)))
    return out


def test_track_writes_every_frame_on_every_channel(tmp_path: Path) -> None:
    rec = synth_recording("handover", 12, 1)
    cfg = apply_patch(Config(), {"robot": {"base_frame_id": "base_link", "base_from_camera": {
        "translation_m": [0.1, 0.2, 1.5], "rotation_xyzw": [0.0, 0.0, 0.0, 1.0]}}})
    path = tmp_path / "run.mcap"
    msgs = asyncio.run(track_async(rec, cfg, mcap=str(path)))
    got = read_mcap(path)
    assert {"/camera/image", "/camera/calibration", "/cloud", "/scene", "/tf"} <= set(got)
    assert all(len(got[t]) == len(rec) for t in ("/camera/image", "/cloud", "/scene", "/tf"))
    # Stamps are the frames'.
    assert [t for t, _ in got["/scene"]] == [round(float(s) * 1e9) for s in rec.stamp]
    img = cv2.imdecode(np.frombuffer(got["/camera/image"][5][1].data, np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (480, 640, 3) and got["/camera/image"][5][1].format == "jpeg"
    cal = got["/camera/calibration"][0][1]
    assert cal.width == 640 and abs(cal.K[0] - rec.K[0, 0]) < 1e-6
    cloud = got["/cloud"][5][1]
    pts = np.frombuffer(cloud.data, np.uint8).reshape(-1, cloud.point_stride)[:, :12].copy().view("<f4")
    assert len(pts) > 1000 and np.all((pts[:, 2] > 0.499) & (pts[:, 2] < 3.501))  # the depth band
    tf = got["/tf"][0][1].transforms[0]
    assert (tf.parent_frame_id, tf.child_frame_id) == ("base_link", "camera") and abs(tf.translation.z - 1.5) < 1e-9
    # The scene: skeleton, candidates (one followed), the followed hand where /hand_followed is.
    for i in (4, 8, 11):
        ents = {e.id: e for e in got["/scene"][i][1].entities}
        assert {"skeleton", "candidates", "face", "object", "hand_followed"} <= set(ents)
        assert len(ents["skeleton"].spheres) == 15 and len(ents["skeleton"].lines[0].points) == 28
        pos = msgs[i]["position"]
        if pos is not None:
            s = ents["hand_followed"].spheres[0].pose.position
            assert np.allclose([s.x, s.y, s.z], [pos["x"], pos["y"], pos["z"]], atol=1e-6)
        assert any(t.text == "followed" for t in ents["candidates"].texts)
