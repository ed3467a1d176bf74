"""Real ROS 1 and ROS 2 bags (written with the rosbags writer) from a synthetic scene: replayed
through the graph they give the same hand positions as the .npz of the same scene."""

from __future__ import annotations

import asyncio
import shutil
from pathlib import Path

import numpy as np
import pytest

from pipeline.config import Config, apply_patch
from pipeline.geometry import matrix_to_quat, quat_to_matrix
from pipeline.offline import track_async
from pipeline.recording import Recording
from pipeline.sources.rosbag import BagError, load_bag, write_bag
from pipeline.sources.synthetic import synth_recording
from pipeline.sources.tf import TfBuffer, skeleton_at


@pytest.fixture(scope="module")
def rec() -> Recording:
    return synth_recording("handover", 24, 2, "vga")


@pytest.fixture(scope="module")
def npz_poses(rec: Recording) -> np.ndarray:
    msgs = asyncio.run(track_async(rec, Config()))
    return np.array([[m["position"][k] for k in "xyz"] for m in msgs])


@pytest.mark.parametrize(("ros", "points", "encoding", "storage"), [
    (1, False, "16UC1", "sqlite3"), (2, False, "32FC1", "sqlite3"), (2, False, "16UC1", "mcap"),
    (1, True, "16UC1", "sqlite3"),
])
def test_bag_replays_to_the_same_hand_positions(tmp_path: Path, rec: Recording, npz_poses: np.ndarray, ros: int,
                                                points: bool, encoding: str, storage: str) -> None:
    path = tmp_path / ("scene.bag" if ros == 1 else "scene")
    write_bag(rec, path, Config(), ros=ros, points=points, depth_encoding=encoding, storage=storage)
    back = load_bag(path, Config())
    assert len(back) == len(rec) and np.array_equal(back.rgb, rec.rgb) and np.array_equal(back.depth, rec.depth)
    assert back.skeleton is not None and np.allclose(back.skeleton, rec.skeleton, atol=1e-5, equal_nan=True)
    msgs = asyncio.run(track_async(back, Config()))
    poses = np.array([[m["position"][k] for k in "xyz"] for m in msgs])
    assert np.allclose(poses, npz_poses, atol=1e-6)


def test_pointcloud_without_camera_info_recovers_the_intrinsics(tmp_path: Path, rec: Recording) -> None:
    path = tmp_path / "cloud.bag"
    short = Recording(rec.rgb[:3], rec.depth[:3], rec.stamp[:3], rec.K, rec.skeleton[:3] if rec.skeleton is not None
                      else None)
    write_bag(short, path, Config(), ros=1, points=True)
    cfg = apply_patch(Config(), {"source": {"topics": {"camera_info": "/nothing"}}})
    back = load_bag(path, cfg)
    assert np.allclose(back.K, rec.K, atol=0.05)


def test_tracked_user_is_the_one_nearest_the_robot() -> None:
    tf = TfBuffer()
    tf.add("camera_rgb_optical_frame", "torso_1", 0.0, (0.0, 0.0, 3.0), (0, 0, 0, 1))
    tf.add("camera_rgb_optical_frame", "torso_2", 0.0, (0.3, 0.2, 1.2), (0, 0, 0, 1))
    tf.add("camera_rgb_optical_frame", "left_hand_2", 0.0, (0.4, 0.3, 1.0), (0, 0, 0, 1))
    j = skeleton_at(tf, 0.0, "camera_rgb_optical_frame", "{joint}_{user}", np.array([0.5, 0.46, 0.49]))
    assert np.allclose(j[2], [0.3, 0.2, 1.2]) and np.allclose(j[5], [0.4, 0.3, 1.0]) and np.isnan(j[0]).all()


def test_tf_composes_chains_and_interpolates_in_time() -> None:
    tf = TfBuffer()
    r = quat_to_matrix(*matrix_to_quat(np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])))
    assert np.allclose(r, [[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    tf.add("/a", "/b", 0.0, (1, 0, 0), matrix_to_quat(r), static=True)
    tf.add("b", "c", 1.0, (0, 1, 0), (0, 0, 0, 1))
    tf.add("b", "c", 2.0, (0, 3, 0), (0, 0, 0, 1))
    assert np.allclose(tf.point("a", "c", 1.5), [1 - 2.0, 0, 0])  # (0,2,0) rotated by 90 deg about z
    assert tf.point("c", "a", 1.5) is not None  # the inverse direction too
    assert tf.point("a", "c", 9.0) is None  # too far from any sample
    assert tf.point("a", "nowhere", 1.0) is None


def test_missing_topics_are_found_by_type_and_encoding(tmp_path: Path, rec: Recording) -> None:
    """openni_launch's rectified colour topic, under a config that names the raw one."""
    short = Recording(rec.rgb[:3], rec.depth[:3], rec.stamp[:3], rec.K, rec.skeleton[:3])
    rect = apply_patch(Config(), {"source": {"topics": {"color": "/camera/rgb/image_rect_color"}}})
    path = tmp_path / "rect.bag"
    write_bag(short, path, rect, ros=1)
    notes: list[str] = []
    got = load_bag(path, Config(), notes=notes)
    assert np.array_equal(got.rgb, short.rgb) and got.skeleton is not None
    assert notes == ["source.topics.color /camera/rgb/image_color is not in the bag: using "
                     "/camera/rgb/image_rect_color, its only colour image (sensor_msgs/Image, rgb8/bgr8)"]
    from pipeline.sources.rosbag import list_bag

    table = list_bag(path, Config())
    assert "| /camera/rgb/image_rect_color | sensor_msgs/msg/Image | 3 | rgb8 | color |" in table
    assert "| /camera/depth_registered/image_raw | sensor_msgs/msg/Image | 3 | 16UC1 | depth |" in table
    assert "| /tf | tf2_msgs/msg/TFMessage | 3 |  | tf (skeleton) |" in table
    assert "note: source.topics.color" in table


def test_error_paths_name_what_is_wrong(tmp_path: Path, rec: Recording) -> None:
    with pytest.raises(BagError, match="no such bag"):
        load_bag(tmp_path / "missing.bag", Config())
    corrupt = tmp_path / "corrupt.bag"
    corrupt.write_bytes(b"#ROSBAG V2.0\n" + b"\x00garbage" * 50)
    with pytest.raises(BagError, match="not a readable ROS bag"):
        load_bag(corrupt, Config())
    good = tmp_path / "good.bag"
    short = Recording(rec.rgb[:2], rec.depth[:2], rec.stamp[:2], rec.K, None)
    write_bag(short, good, Config(), ros=1)
    other = apply_patch(Config(), {"source": {"topics": {"depth": "/kinect/depth", "points": "/none"}}})
    two = tmp_path / "two_colour.bag"
    write_bag(short, two, Config(), ros=1, also_colour="/camera/rgb/image_rect_color")
    with pytest.raises(BagError, match=r"several colour image .*image_color, /camera/rgb/image_rect_color"):
        load_bag(two, apply_patch(Config(), {"source": {"topics": {"color": "/kinect/rgb"}}}))
    notes: list[str] = []
    assert len(load_bag(good, other, notes=notes)) == 2  # one depth image topic: that one, and said so
    assert notes == ["source.topics.depth /kinect/depth is not in the bag: using /camera/depth_registered/image_raw, "
                     "its only depth image (sensor_msgs/Image, 16UC1/32FC1)"]
    assert load_bag(good, Config()).skeleton is None  # no tracker frames: no skeleton, not an error
    mono = tmp_path / "mono"
    write_bag(short, mono, Config(), ros=2)
    # Rewrite the colour encoding as one we do not support.
    from pipeline.sources import rosbag as rb

    class Msg:
        height, width, encoding, is_bigendian, step = 2, 2, "yuv422", 0, 4
        data = np.zeros(8, np.uint8)

    with pytest.raises(BagError, match="unsupported colour encoding 'yuv422'"):
        rb.decode_image(Msg(), "color")
    Msg.encoding = "8UC1"
    with pytest.raises(BagError, match="unsupported depth encoding '8UC1'"):
        rb.decode_image(Msg(), "depth")
    shutil.rmtree(mono)
