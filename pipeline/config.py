"""The one configuration model: loaded from ``config.yaml`` and used to validate REST changes.

Every model forbids unknown keys, rejects NaN/inf, and is frozen, so a node that holds a snapshot
can never see it change under its feet; a new configuration is a new object swapped in whole.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from pipeline.geometry import quat_to_matrix

JOINT_NAMES: tuple[str, ...] = (
    "head",
    "neck",
    "torso",
    "left_shoulder",
    "left_elbow",
    "left_hand",
    "right_shoulder",
    "right_elbow",
    "right_hand",
    "left_hip",
    "left_knee",
    "left_foot",
    "right_hip",
    "right_knee",
    "right_foot",
)


def _ordered(r: tuple[float, float]) -> tuple[float, float]:
    if r[0] > r[1]:
        raise ValueError(f"range low {r[0]} is above high {r[1]}")
    return r


Range = Annotated[tuple[float, float], AfterValidator(_ordered)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class CameraConfig(_Model):
    frame_id: str = Field("camera", min_length=1, max_length=64, description="frame_id of every message")
    name: str = Field("cam0", min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_-]+$",
                      description="this camera's name in Zenoh key expressions (handtrack/<name>/...)")


class TopicsConfig(_Model):
    color: str = Field("/camera/rgb/image_color", description="rosbag: colour sensor_msgs/Image (rgb8, bgr8)")
    depth: str = Field("/camera/depth_registered/image_raw", description="rosbag: depth Image registered to "
                       "colour (16UC1 mm, 32FC1 m)")
    camera_info: str = Field("/camera/rgb/camera_info", description="rosbag: sensor_msgs/CameraInfo (intrinsics)")
    points: str = Field("/camera/depth_registered/points", description="rosbag: organised XYZRGB PointCloud2, "
                        "used when colour or depth images are absent")
    tf: str = Field("/tf", description="rosbag: tf2_msgs/TFMessage with the body tracker's frames")
    tf_static: str = Field("/tf_static", description="rosbag: static transforms")


class FramesConfig(_Model):
    camera: str = Field("camera_rgb_optical_frame", description="tf frame of the colour camera (optical)")
    joint: str = Field("{joint}_{user}", description="tf frame name of a tracker joint: openni_tracker's "
                       "head_1, left_hand_1, ...")

    @model_validator(mode="after")
    def _placeholders(self) -> FramesConfig:
        if "{joint}" not in self.joint or "{user}" not in self.joint:
            raise ValueError("frames.joint needs both {joint} and {user}")
        return self


class SourceConfig(_Model):
    kind: Literal["synthetic", "replay", "rosbag", "camera"] = Field("synthetic", description="where frames "
                                                                     "come from")
    scenario: Literal["handover", "under_car", "arm_swap", "elbow_as_hand", "frozen_joint", "hand_near_face",
                      "skin_distractor", "lighting_drift", "fast_motion", "hand_leaves", "two_people",
                      "arm_handover"] = Field(
        "handover", description="synthetic scenario to render (see README, Scenarios)")
    resolution: Literal["vga", "qvga"] = Field("vga", description="synthetic frame size: 640x480 or 320x240")
    fps: float = Field(30.0, gt=0, le=1000, description="synthetic frame rate (Hz)")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="synthetic scene seed (deterministic)")
    shared_world: bool = Field(False, description="synthetic: render one world shared by several servers: "
                               "the world frame is the robot's base frame (z up, floor at z = 0, the person "
                               "ahead along +y), the camera stands at robot.base_from_camera and scene time is "
                               "wall-clock time, so servers with the same scenario and seed show the same "
                               "moment from their own cameras (stamps are the render moment)")
    path: str | None = Field(None, description="replay: the .npz recording; rosbag: the bag (file or ROS 2 "
                             "directory, .db3 or .mcap)")
    loop: bool = Field(True, description="replay/rosbag: start again at the end instead of stopping")
    realtime: bool = Field(True, description="replay/rosbag at the recorded pace (false: as fast as possible)")
    speed: float = Field(1.0, gt=0.0, le=100.0, description="replay/rosbag: N x the recorded pace")
    device: Literal["openni2", "realsense"] = Field("openni2", description="camera: OpenCV's OpenNI2 backend, "
                                                    "or Intel RealSense (pip install handtrack-rgbd[realsense])")
    topics: TopicsConfig = TopicsConfig()
    frames: FramesConfig = FramesConfig()

    @model_validator(mode="after")
    def _replay_needs_path(self) -> SourceConfig:
        if self.kind in ("replay", "rosbag") and not self.path:
            raise ValueError(f"source.kind '{self.kind}' needs source.path")
        return self


class BaseFromCamera(_Model):
    translation_m: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="the camera's position in "
                                                      "the robot's base frame, metres")
    rotation_xyzw: tuple[float, float, float, float] = Field((0.0, 0.0, 0.0, 1.0), description="the camera "
                                                             "(optical frame)'s orientation in the base frame, "
                                                             "a unit quaternion x, y, z, w")

    @model_validator(mode="after")
    def _unit(self) -> BaseFromCamera:
        n = sum(q * q for q in self.rotation_xyzw) ** 0.5
        if abs(n - 1.0) > 1e-3:
            raise ValueError(f"rotation_xyzw must be a unit quaternion (its norm is {n:.4f})")
        if any(abs(v) > 100 for v in self.translation_m):
            raise ValueError("translation_m must be within 100 m")
        return self


class RobotConfig(_Model):
    position_m: tuple[float, float, float] = Field(
        (0.5, 0.46, 0.49),
        description="robot (hand-over point) in the camera optical frame, metres",
    )
    position_frame: Literal["camera", "base"] = Field("camera", description="the frame position_m is given in: "
                                                      "the camera optical frame, or the robot's base frame "
                                                      "(through base_from_camera)")
    base_frame_id: str = Field("base_link", min_length=1, max_length=64, description="the robot's base frame "
                               "(output.frame base, /tf: base -> camera)")
    base_from_camera: BaseFromCamera = BaseFromCamera()

    @property
    def camera_position_m(self) -> tuple[float, float, float]:
        """The robot (hand-over point) in the camera optical frame, whichever frame it was given in."""
        if self.position_frame == "camera":
            return self.position_m
        b = self.base_from_camera
        p = quat_to_matrix(*b.rotation_xyzw).T @ (np.asarray(self.position_m) - np.asarray(b.translation_m))
        return (float(p[0]), float(p[1]), float(p[2]))  # p_camera = R^T (p_base - t)

    @model_validator(mode="after")
    def _bounded(self) -> RobotConfig:
        if any(abs(v) > 20 for v in self.camera_position_m):
            raise ValueError("robot.position_m must be within 20 m of the camera")
        return self


class DepthConfig(_Model):
    near_m: float = Field(0.5, ge=0.0, le=10.0, description="nearest depth kept by depth segmentation")
    far_m: float = Field(3.5, ge=0.0, le=10.0, description="farthest depth kept by depth segmentation")

    @model_validator(mode="after")
    def _near_below_far(self) -> DepthConfig:
        if not self.near_m < self.far_m:
            raise ValueError(f"near_m ({self.near_m}) must be below far_m ({self.far_m})")
        return self


class YCbCrConfig(_Model):
    y: Range = Field((30.0, 255.0), description="luma range (0-255)")
    cr: Range = Field((135.0, 180.0), description="red-difference chroma range (0-255)")
    cb: Range = Field((80.0, 135.0), description="blue-difference chroma range (0-255)")


class HSVConfig(_Model):
    h: Range = Field((0.0, 25.0), description="hue range, OpenCV units 0-180")
    s: Range = Field((40.0, 180.0), description="saturation range (0-255)")
    v: Range = Field((50.0, 255.0), description="value range (0-255)")


class NormRGConfig(_Model):
    r: Range = Field((0.36, 0.60), description="r = R/(R+G+B) range")
    g: Range = Field((0.24, 0.37), description="g = G/(R+G+B) range")


class SpaceLimits(_Model):
    """Hard limits for automatic threshold tuning: tuned ranges never leave these."""

    ycbcr: YCbCrConfig = YCbCrConfig(y=(20.0, 255.0), cr=(120.0, 200.0), cb=(60.0, 150.0))
    hsv: HSVConfig = HSVConfig(h=(0.0, 35.0), s=(15.0, 230.0), v=(20.0, 255.0))
    normrg: NormRGConfig = NormRGConfig(r=(0.30, 0.75), g=(0.18, 0.40))


class AdaptiveConfig(_Model):
    enabled: bool = Field(True, description="re-estimate the skin ranges each frame from inside the followed "
                          "hand's silhouette (on by default: it beats fixed ranges on the random suite)")
    rate: float = Field(0.25, gt=0.0, le=1.0, description="how fast tuned ranges follow (EMA weight per frame)")
    gate: float = Field(0.1, gt=0.0, le=0.5, description="accept pixels this far outside the current range "
                        "(fraction of the channel's full scale)")
    min_width: float = Field(0.08, gt=0.0, le=1.0, description="narrowest tuned range (fraction of full scale)")
    limits: SpaceLimits = SpaceLimits()


class ClusterConfig(_Model):
    voxel_m: float = Field(0.015, gt=0.0, le=0.1, description="voxel size of the downsampled cloud (half the "
                           "tolerance keeps the kd-tree small without merging separate blobs)")
    tolerance_m: float = Field(0.03, gt=0.0, le=0.5, description="Euclidean cluster tolerance")
    min_points: int = Field(30, ge=1, le=10_000_000, description="smallest cluster kept (sampled points)")
    min_points_depth_m: float = Field(0.0, ge=0.0, le=20.0, description="beyond this depth, a cluster is also "
                                      "kept when it covers as much surface as min_points samples at this depth "
                                      "(each point weighed (z / this)^2: a pixel's footprint grows with depth); "
                                      "0, the default: the count alone (1.5 measured on the random suite, not "
                                      "kept as the default: README, Random suite)")
    max_points: int = Field(50_000, ge=1, le=10_000_000, description="largest cluster kept (sampled points)")

    @model_validator(mode="after")
    def _min_below_max(self) -> ClusterConfig:
        if self.min_points > self.max_points:
            raise ValueError(f"min_points ({self.min_points}) is above max_points ({self.max_points})")
        return self


ColourSpace = Literal["ycbcr", "hsv", "normrg"]


class SkinModelConfig(_Model):
    threshold: float = Field(0.0, ge=-8.0, le=8.0, description="color_space=model: skin where the log-likelihood "
                             "ratio (nats) of the trained table is above this (0: as likely skin as not)")


class CalibrationConfig(_Model):
    """Per-person skin colour: learnt from the face and the followed hand, or fixed by the operator."""

    mode: Literal["off", "auto", "fixed"] = Field("off", description="off: the colour space alone; auto: learn "
                                                  "the person's skin from a vouched-for face, then the followed "
                                                  "hand; fixed: use crcb_mean and crcb_cov (set from the status "
                                                  "page)")
    crcb_mean: tuple[float, float] | None = Field(None, description="fixed: the person's mean chroma (Cr, Cb), 0-255")
    crcb_cov: tuple[float, float, float] | None = Field(None, description="fixed: its covariance (c_rr, c_rb, "
                                                         "c_bb)")
    max_distance: float = Field(3.0, gt=0.0, le=20.0, description="skin within this Mahalanobis distance of the "
                                "person's colour")
    min_llr: float = Field(-3.0, ge=-8.0, le=8.0, description="... and not ruled out by the trained model (its "
                           "log-likelihood ratio above this)")

    @model_validator(mode="after")
    def _fixed_needs_model(self) -> CalibrationConfig:
        if self.mode == "fixed" and (self.crcb_mean is None or self.crcb_cov is None):
            raise ValueError("calibration.mode 'fixed' needs crcb_mean and crcb_cov")
        if self.crcb_cov is not None:
            a, b, c = self.crcb_cov
            if a <= 0 or c <= 0 or a * c - b * b <= 0:
                raise ValueError("crcb_cov must be positive definite (c_rr > 0, c_bb > 0, c_rr*c_bb > c_rb^2)")
        return self


class SkinConfig(_Model):
    color_space: Literal["ycbcr", "hsv", "normrg", "combined", "model", "kovac"] = Field(
        "ycbcr", description="skin colour test: a box of thresholds in ycbcr, hsv or normrg; combined: where "
        "every space in `combined` agrees; model: the trained likelihood table (skin.model); kovac: the fixed "
        "RGB rule of Kovac et al. 2003, for comparison")
    combined: tuple[ColourSpace, ...] = Field(("ycbcr", "hsv", "normrg"), min_length=1,
                                              description="spaces that must agree for color_space=combined")
    white_balance: Literal["none", "grey_world"] = Field("none", description="take the light's colour "
                                                         "cast off before the colour test (and what the tuner and "
                                                         "the calibration learn): none, or grey_world (shades of "
                                                         "grey, p = 6, over the whole frame)")
    cast_fallback: bool = Field(True, description="when the colour test finds no skin (fewer points than "
                                "cluster.min_points) in a whole frame's depth band (depth_first), test that band "
                                "again with the light's colour cast taken off (grey world), and go on so until a "
                                "whole-frame search finds half as much skin without it as with it: a light so cool "
                                "or warm that not even the face passes")
    depth_first: bool = Field(True, description="depth segmentation before the colour test (false: the "
                              "original's slow path, colour on every pixel first; for benchmarks)")
    stride: int = Field(2, ge=1, le=8, description="pixel sampling step at 640 px width, scaled to the frame "
                        "width so that point counts do not depend on resolution (1 = every pixel)")
    depth: DepthConfig = DepthConfig()
    ycbcr: YCbCrConfig = YCbCrConfig()
    hsv: HSVConfig = HSVConfig()
    normrg: NormRGConfig = NormRGConfig()
    model: SkinModelConfig = SkinModelConfig()
    calibration: CalibrationConfig = CalibrationConfig()
    adaptive: AdaptiveConfig = AdaptiveConfig()
    cluster: ClusterConfig = ClusterConfig()
    palm_offset_m: float = Field(
        0.025, ge=0.0, le=0.1, description="palm centre lies this far behind the visible skin, along the ray"
    )
    depth_noise: Literal["auto"] | Annotated[float, Field(ge=0.0, le=5.0)] = Field(
        "auto", description="the depth sensor's noise against the Kinect-class model the shape rules take "
        "off, a number from 0 to 5 (1: as that model, 0: none), or auto: measured on the depth images (every "
        "half second, the median of the last five)")


class DetectorConfig(_Model):
    enabled: bool = Field(False, description="run OpenCV's Haar frontal-face cascade in its own node")
    every_n_frames: int = Field(6, ge=1, le=1000, description="detect on every n-th frame (30 Hz / 6 = 5 Hz)")
    scale_factor: float = Field(1.1, gt=1.0, le=2.0, description="cascade pyramid step")
    min_neighbors: int = Field(4, ge=0, le=50, description="cascade detections needed to accept a face")
    min_face_m: float = Field(0.12, gt=0.0, le=1.0, description="smallest face searched, metres at the head")
    max_age_s: float = Field(1.0, gt=0.0, le=60.0, description="oldest detection still used")
    overlap: float = Field(0.3, gt=0.0, le=1.0, description="cluster removed when this share of it is in a face box")


class HeadFinderConfig(_Model):
    """The head from depth and shape, for when there is no /head and no detector sees the face."""

    enabled: bool = Field(True, description="find heads as head-sized skin blobs on top of a silhouette "
                          "(nothing of the same depth above, shoulders below), keep them as tracks, remove them")
    min_width_m: float = Field(0.115, gt=0.0, le=1.0, description="narrowest face (silhouette width at the "
                               "blob's centre: the lower quartile of its rows within 4 cm)")
    max_width_m: float = Field(0.28, gt=0.0, le=2.0, description="widest face")
    shoulders_ratio: float = Field(1.6, ge=1.0, le=10.0, description="the silhouette below the head (shoulders) "
                                   "is at least this many times wider than the face")
    layer_m: float = Field(0.15, gt=0.0, le=1.0, description="depth of the silhouette layer around the blob "
                           "(what lies farther or nearer is another surface)")

    @model_validator(mode="after")
    def _widths(self) -> HeadFinderConfig:
        if not self.min_width_m < self.max_width_m:
            raise ValueError(f"min_width_m ({self.min_width_m}) must be below max_width_m ({self.max_width_m})")
        return self


class FaceConfig(_Model):
    remove_near_head: bool = Field(True, description="drop skin points near the /head joint (or the last face seen)")
    radius_m: float = Field(0.16, ge=0.0, le=1.0, description="radius around /head that is removed")
    head_max_age_s: float = Field(1.0, gt=0.0, le=60.0, description="oldest /head joint or face still used")
    drop_behind: bool = Field(True, description="drop skin on the far side of the person from the robot, "
                              "along the camera's depth: farther than the face + margin, or than the skeleton's "
                              "upper body (its live joints down to the hips) + 10 cm, whichever is farther (the "
                              "usual mount; the span the skeleton last showed is kept with its head's track "
                              "after the skeleton is lost); mirrored when the robot is farther than the face + "
                              "margin (a camera behind the person)")
    behind_margin_m: float = Field(0.3, ge=0.0, le=5.0, description="how far behind the face skin is still kept")
    detector: DetectorConfig = DetectorConfig()
    head: HeadFinderConfig = HeadFinderConfig()


class HandConfig(_Model):
    """What a hand candidate must look like, and how the followed hand keeps its identity."""

    min_size_m: float = Field(0.04, gt=0.0, le=1.0, description="smaller candidates (longest axis) are noise")
    max_size_m: float = Field(0.20, gt=0.0, le=2.0, description="a skin region longer than this is more than "
                              "a hand (a bare forearm, a skin-coloured sleeve or shirt): the hand is sought at "
                              "its extremities")
    min_width_m: float = Field(0.03, gt=0.0, le=1.0, description="a candidate narrower than this (second axis) "
                               "is a sliver (the top of a box seen edge-on, a pole), not a hand")
    max_width_m: float = Field(0.17, gt=0.0, le=2.0, description="a candidate wider than this (second axis) "
                               "is not a hand: a face, a box face, a torso")
    length_m: float = Field(0.16, gt=0.0, le=1.0, description="how much of an extremity, from its tip, is "
                            "taken as the hand (an adult hand with its fingers)")
    limb_width_m: float = Field(0.15, gt=0.0, le=1.0, description="an extremity narrower than this behind the "
                                "hand is a limb; wider, it is the edge of a surface (a torso, a box), not a hand")
    flat_ratio: float = Field(0.18, ge=0.0, le=1.0, description="a candidate whose thickness (after the sensor "
                              "noise) is below this share of its width is flat: a box face, a sheet, a wall")
    arm_gate_m: float = Field(0.18, gt=0.0, le=5.0, description="with a healthy skeleton, a candidate farther "
                              "than this from the end of both arms (the hand joint; within a forearm of the elbow "
                              "when the tracker put the hand there) is not a hand")
    acquire_frames: int = Field(2, ge=1, le=100, description="with no followed hand, a candidate is followed "
                                "after this many frames in a row as strong evidence (none of them weaker: patchy, "
                                "embedded, face-sized...; at once when a healthy skeleton hand agrees)")
    confirm_frames: int = Field(3, ge=1, le=100, description="a candidate away from the followed hand must be "
                                "seen in this many searches, in a row as strong evidence (none weaker: patchy, "
                                "embedded, face-sized...), before it can take over")
    gate_m: float = Field(0.10, gt=0.0, le=2.0, description="a candidate within this (plus 3 predicted "
                          "standard deviations) of the followed hand's prediction is that hand")
    switch_margin_m: float = Field(0.03, ge=0.0, le=2.0, description="a confirmed candidate nearer the robot by "
                                   "more than this takes over from the followed hand")
    border_px: int = Field(2, ge=0, le=100, description="a candidate this close to the image border is cut by "
                           "it: what is seen of it is the least it measures, so one that already reaches 60 % of a "
                           "hand's length is not a hand, and any other needs full confirmation to be taken up")
    attached: bool = Field(True, description="with no healthy skeleton, a candidate on no surface of the depth "
                           "image as wide as a body once the floor is taken off (a thing on a stand or on the "
                           "floor), looked at within 1 m of it, is weaker evidence: it never starts or takes over "
                           "a track (2-4 ms of CPU per candidate asked, only without a healthy skeleton; README, "
                           "Random suite, 'On a body')")

    @model_validator(mode="after")
    def _sizes(self) -> HandConfig:
        if not self.min_size_m < self.max_size_m:
            raise ValueError(f"min_size_m ({self.min_size_m}) must be below max_size_m ({self.max_size_m})")
        return self


class TrackConfig(_Model):
    kalman: bool = Field(True, description="constant-velocity Kalman filter (filterpy) on the skin hand")
    roi: bool = Field(True, description="search only a region around the predicted hand")
    accel_noise: float = Field(8.0, gt=0.0, le=1000.0, description="process noise: acceleration, m/s^2")
    measurement_noise_m: float = Field(0.01, gt=0.0, le=1.0, description="skin estimate noise at 1.5 m "
                                       "(grows with the square of distance)")
    roi_margin_m: float = Field(0.15, gt=0.0, le=2.0, description="region half-size around the predicted hand")
    roi_sigmas: float = Field(3.0, ge=0.0, le=10.0, description="plus this many predicted standard deviations")
    full_frame_every: int = Field(10, ge=1, le=10_000, description="search the whole frame every n frames")
    lost_after_s: float = Field(0.5, gt=0.0, le=60.0, description="forget the track after this long unseen")


class SkeletonConfig(_Model):
    hand: Literal["nearest", "left", "right"] = Field(
        "nearest", description="skeleton hand to compare: the one nearest the robot, or a fixed side"
    )
    source: Literal["frame", "rosbridge"] = Field("frame", description="joints from the frame (synthetic, "
                                                  "recording, bag) or from /tf of a body tracker over rosbridge")
    rosbridge_url: str = Field("ws://127.0.0.1:9090", description="rosbridge server of the body tracker "
                               "(reconnects by itself)")
    tf_topic: str = Field("/tf", description="topic of the tracker's tf2_msgs/TFMessage")


class FusionConfig(_Model):
    window: int = Field(6, ge=1, le=100, description="last n estimates (both branches) in the window")
    outlier_m: float = Field(0.08, gt=0.0, le=2.0, description="discard estimates this far from the median")


class SelectorConfig(_Model):
    mode: Literal["prox", "fusion"] = Field("prox", description="selection rule")
    switch_distance_m: float = Field(0.10, gt=0.0, le=2.0, description="prox: use skin when farther apart")
    skeleton_max_age_s: float = Field(0.2, gt=0.0, le=10.0, description="older skeleton counts as absent")
    frozen_frames: int = Field(3, ge=0, le=1000, description="a skeleton hand repeated exactly this many frames "
                               "is frozen and counts as absent (0: never)")
    skeleton_jitter_m: float = Field(0.015, ge=0.0, le=1.0, description="a skeleton hand whose measured jitter "
                                     "(robust standard deviation of its frame-to-frame noise over the last 15 frames, "
                                     "measured from the fifth on) exceeds this is not used in place of the skin "
                                     "hand it agrees with (0: never)")
    fusion: FusionConfig = FusionConfig()


class HealthConfig(_Model):
    wait_timeout_s: float = Field(0.5, gt=0.0, le=60.0, description="no skin hand this long: state waiting")


class ServerConfig(_Model):
    host: str = Field("127.0.0.1", description="bind address (override with --host)")
    port: int = Field(8000, ge=0, le=65535, description="port (override with --port)")
    client_queue: int = Field(8, ge=1, le=1000, description="messages queued per WebSocket client")
    client_timeout_s: float = Field(5.0, gt=0.0, le=600.0, description="a client that stops reading (no pong "
                                    "to a ping, or a send stuck this long) is disconnected")
    token: str | None = Field(None, min_length=8, max_length=256, description="when set, changing the config "
                              "needs `Authorization: Bearer TOKEN` (shown masked by GET /api/config)")
    protect_reads: bool = Field(False, description="with a token: reads (REST and WebSocket) need it too; "
                                "WebSockets take it as ?token=")
    allowed_origins: tuple[str, ...] = Field((), description="browser origins allowed on WebSockets besides the "
                                             "page's own (e.g. http://robot-panel:8080)")
    max_body_bytes: int = Field(65536, ge=1024, le=16 * 1024 * 1024, description="largest request body accepted")


class PredictConfig(_Model):
    max_horizon_s: float = Field(0.1, gt=0.0, le=2.0, description="no prediction further than this after the "
                                 "last real estimate")
    max_rate_hz: float = Field(1000.0, gt=0.0, le=1000.0, description="highest /ws/hand?rate= accepted")


class OutputConfig(_Model):
    frame: Literal["camera", "base"] = Field("camera", description="the frame of every published position: the "
                                             "camera optical frame (frame_id camera.frame_id) or the robot's base "
                                             "(robot.base_frame_id, through robot.base_from_camera)")


class RosbridgeConfig(_Model):
    ros_version: Literal[1, 2] = Field(1, description="message flavour: 1 (stamp secs/nsecs, header.seq) or 2 "
                                       "(sec/nanosec)")
    max_queue: int = Field(100, ge=1, le=10_000, description="largest queue_length a subscriber may ask for")


class FoxgloveConfig(_Model):
    enabled: bool = Field(False, description="a live Foxglove WebSocket server with the image, the depth-band "
                          "cloud, skeleton, candidates, hands and face regions (needs foxglove-sdk)")
    host: str = Field("127.0.0.1", min_length=1, max_length=255, description="address the Foxglove server "
                      "listens on")
    port: int = Field(8765, ge=0, le=65535, description="Foxglove server port (0: any free one)")
    cloud_stride: int = Field(4, ge=1, le=32, description="every n-th depth-band pixel (each way) in /cloud")
    image_width: int = Field(640, ge=64, le=4096, description="/camera/image at most this wide (JPEG)")
    jpeg_quality: int = Field(80, ge=10, le=100, description="JPEG quality of /camera/image")


class ZenohConfig(_Model):
    enabled: bool = Field(False, description="publish every topic on Zenoh: handtrack/<camera.name>/hand_followed, "
                          ".../object, .../skeleton_hand, .../joints/<name>, .../health (the WebSocket JSON)")
    mode: Literal["peer", "client"] = Field("peer", description="Zenoh session mode")
    connect: list[str] = Field(default_factory=list, max_length=32, description="endpoints to connect to, "
                               "e.g. tcp/127.0.0.1:7447 (a router, or peers)")
    listen: list[str] = Field(default_factory=list, max_length=32, description="endpoints to listen on, "
                              "e.g. tcp/0.0.0.0:7447")
    multicast_scouting: bool = Field(False, description="find peers by UDP multicast (off: only the endpoints)")
    health_period_s: float = Field(1.0, gt=0.0, le=60.0, description="how often .../health is published")

    @model_validator(mode="after")
    def _endpoints(self) -> ZenohConfig:
        for e in (*self.connect, *self.listen):
            proto, sep, rest = e.partition("/")
            if not sep or not rest or proto not in ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream"):
                raise ValueError(f"endpoint {e!r} is not <protocol>/<address>, e.g. tcp/127.0.0.1:7447")
        if self.enabled and self.mode == "client" and not self.connect:
            raise ValueError("mode client needs at least one connect endpoint")
        return self


class FuseCamera(_Model):
    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_-]+$", description="the camera's "
                      "camera.name (its outputs are handtrack/<name>/hand_followed)")
    base_from_camera: BaseFromCamera | None = Field(None, description="for a camera that publishes in its "
                                                    "own optical frame: its pose in the base frame (unneeded "
                                                    "when it publishes with output.frame: base)")


class FuseConfig(_Model):
    cameras: list[FuseCamera] = Field(default_factory=list, max_length=16, description="the cameras "
                                      "`handtrack fuse` subscribes to (a name, or {name, base_from_camera})")
    name: str = Field("fused", min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_-]+$", description="the "
                      "fused output's name: handtrack/<name>/hand_followed")
    max_age_s: float = Field(0.2, gt=0.0, le=5.0, description="a camera report older than this (by its "
                             "stamp, against the newest report) no longer contributes: stale")
    dead_s: float = Field(2.0, gt=0.0, le=60.0, description="no report at all for this long: the camera "
                          "is dead (it rejoins by itself when reports come again)")
    gate_m: float = Field(0.12, gt=0.0, le=2.0, description="a camera farther than this from the fused "
                          "track (or, with no track, from the other cameras) is an outlier, counted")
    track_timeout_s: float = Field(0.5, gt=0.0, le=10.0, description="the fused track is forgotten after this "
                                   "long without a fused position (then the cameras' consensus starts a new one)")
    sigma_m: float = Field(0.03, gt=0.0, le=1.0, description="position standard deviation assumed for a "
                           "report that carries no covariance")
    motion_sigma_m_s: float = Field(0.5, ge=0.0, le=10.0, description="how fast an older report's "
                                    "uncertainty grows while it is predicted to the fusion time")

    @field_validator("cameras", mode="before")
    @classmethod
    def _names(cls, v: Any) -> Any:
        return [{"name": c} if isinstance(c, str) else c for c in v] if isinstance(v, list) else v

    @model_validator(mode="after")
    def _unique(self) -> FuseConfig:
        names = [c.name for c in self.cameras]
        if len(set(names)) != len(names):
            raise ValueError(f"camera names must be unique: {names}")
        if self.name in names:
            raise ValueError(f"the fused output's name {self.name!r} is also a camera's")
        return self


class Config(_Model):
    """The whole running configuration."""

    camera: CameraConfig = CameraConfig()
    source: SourceConfig = SourceConfig()
    robot: RobotConfig = RobotConfig()
    skin: SkinConfig = SkinConfig()
    face: FaceConfig = FaceConfig()
    hand: HandConfig = HandConfig()
    track: TrackConfig = TrackConfig()
    skeleton: SkeletonConfig = SkeletonConfig()
    selector: SelectorConfig = SelectorConfig()
    health: HealthConfig = HealthConfig()
    predict: PredictConfig = PredictConfig()
    output: OutputConfig = OutputConfig()
    rosbridge: RosbridgeConfig = RosbridgeConfig()
    foxglove: FoxgloveConfig = FoxgloveConfig()
    zenoh: ZenohConfig = ZenohConfig()
    fuse: FuseConfig = FuseConfig()
    server: ServerConfig = ServerConfig()


class ConfigError(ValueError):
    """A configuration that cannot be used; ``errors`` lists each field path and reason."""

    def __init__(self, errors: list[dict[str, Any]], origin: str = "config"):
        self.errors = errors
        lines = "; ".join(f"{e['loc']}: {e['msg']}" for e in errors)
        super().__init__(f"{origin}: {lines}")


def _errors(exc: ValidationError) -> list[dict[str, Any]]:
    out = []
    for e in exc.errors(include_url=False):
        loc = ".".join(str(p) for p in e["loc"]) or "(root)"
        out.append({"loc": loc, "msg": e["msg"], "type": e["type"]})
    return out


def validate_config(data: Any, origin: str = "config") -> Config:
    """Validate a plain mapping as a whole ``Config``; raises ``ConfigError`` naming each bad field."""
    if not isinstance(data, dict):
        raise ConfigError([{"loc": "(root)", "msg": "must be a mapping", "type": "type_error"}], origin)
    try:
        return Config.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_errors(exc), origin) from None


def load_config(path: str | Path | None) -> Config:
    """Load ``config.yaml``; ``None`` gives the defaults. Errors name the file and the field."""
    if path is None:
        return Config()
    p = Path(path)
    origin = str(p)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError([{"loc": "(file)", "msg": f"cannot read: {exc.strerror}", "type": "os_error"}],
                          origin) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError([{"loc": "(file)", "msg": f"bad YAML: {exc}", "type": "yaml_error"}], origin) from None
    return validate_config({} if data is None else data, origin)


TOKEN_MASK = "********"


def public_dump(cfg: Config) -> dict[str, Any]:
    """The configuration as JSON for readers: the token is masked, never shown."""
    data = cfg.model_dump(mode="json")
    if data["server"]["token"] is not None:
        data["server"]["token"] = TOKEN_MASK
    return data


def strip_mask(patch: Any) -> Any:
    """A patch that sends the mask back (a GET, edited and PATCHed) keeps the current token."""
    if isinstance(patch, dict) and isinstance(patch.get("server"), dict) and patch["server"].get("token") == TOKEN_MASK:
        patch = {**patch, "server": {k: v for k, v in patch["server"].items() if k != "token"}}
    return patch


def save_config(cfg: Config, path: str | Path) -> None:
    """Write ``cfg`` to ``path`` atomically (temp file in the same directory, fsync, rename),
    keeping the file's comments and layout: only values that differ are rewritten."""
    import os
    import tempfile

    from ruamel.yaml import YAML
    from ruamel.yaml.comments import CommentedMap

    p = Path(path)
    ry = YAML()
    ry.preserve_quotes = True
    ry.representer.add_representer(type(None), lambda r, _: r.represent_scalar("tag:yaml.org,2002:null", "null"))
    doc: Any = CommentedMap()
    if p.is_file():
        loaded = ry.load(p.read_text(encoding="utf-8"))
        if isinstance(loaded, dict):
            doc = loaded

    def update(node: Any, new: dict[str, Any]) -> None:
        for key, value in new.items():
            if isinstance(value, dict):
                if not isinstance(node.get(key), dict):
                    node[key] = CommentedMap()
                update(node[key], value)
            elif key not in node or _plain(node[key]) != value:
                if isinstance(value, list) and isinstance(node.get(key), list):
                    seq = node[key]
                    seq[:] = value  # keep the flow style ([a, b]) and any comment on the line
                else:
                    node[key] = value

    update(doc, cfg.model_dump(mode="json"))
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=str(p.parent))
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            ry.dump(doc, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _plain(v: Any) -> Any:
    if isinstance(v, list):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    return v


def deep_merge(base: dict[str, Any], patch: dict[str, Any]) -> dict[str, Any]:
    """Return ``base`` with ``patch`` merged in: mappings merge key by key, anything else replaces."""
    out = copy.deepcopy(base)
    for key, value in patch.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def apply_patch(current: Config, patch: Any) -> Config:
    """Merge a partial mapping into ``current`` and re-validate the whole tree (all or nothing)."""
    if not isinstance(patch, dict):
        raise ConfigError([{"loc": "(root)", "msg": "patch must be a JSON object", "type": "type_error"}], "patch")
    merged = deep_merge(current.model_dump(mode="json"), patch)
    return validate_config(merged, "patch")


def _leaves(model: type[BaseModel], prefix: str = "") -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    for name, f in model.model_fields.items():
        ann = f.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            out += _leaves(ann, f"{prefix}{name}.")
        else:
            out.append((prefix + name, f))
    return out


def config_keys() -> list[str]:
    """Every leaf key of the configuration, dotted (``skin.depth.near_m``)."""
    return [k for k, _ in _leaves(Config)]


def reference_table() -> str:
    """The README's configuration reference, made from the model (so it cannot go stale)."""
    import typing

    defaults = Config().model_dump(mode="json")
    rows = ["| key | default | allowed | meaning |", "|---|---|---|---|"]
    for key, f in _leaves(Config):
        value: Any = defaults
        for part in key.split("."):
            value = value[part]
        allowed = []
        for m in f.metadata:
            for attr, sym in (("gt", ">"), ("ge", "≥"), ("lt", "<"), ("le", "≤")):
                bound = getattr(m, attr, None)
                if bound is not None:
                    allowed.append(f"{sym} {bound}")
        ann = f.annotation
        if typing.get_origin(ann) is typing.Literal:
            allowed.append(" \\| ".join(str(a) for a in typing.get_args(ann)))
        shown = yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()
        desc = (f.description or "").replace("|", "\\|")
        rows.append(f"| `{key}` | `{shown}` | {', '.join(allowed)} | {desc} |")
    return "\n".join(rows)
