"""The one configuration model: loaded from ``config.yaml`` and used to validate REST changes.

Every model forbids unknown keys, rejects NaN/inf, and is frozen, so a node that holds a snapshot
can never see it change under its feet; a new configuration is a new object swapped in whole.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, model_validator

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


class SourceConfig(_Model):
    kind: Literal["synthetic", "replay"] = Field("synthetic", description="where frames come from")
    scenario: Literal["handover"] = Field("handover", description="synthetic scene to render")
    resolution: Literal["vga", "qvga"] = Field("vga", description="synthetic frame size: 640x480 or 320x240")
    fps: float = Field(30.0, gt=0, le=1000, description="synthetic frame rate (Hz)")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="synthetic scene seed (deterministic)")
    path: str | None = Field(None, description="recording (.npz) for kind=replay")
    loop: bool = Field(True, description="replay: start again at the end instead of stopping")
    realtime: bool = Field(True, description="replay at the recorded speed (false: as fast as possible)")

    @model_validator(mode="after")
    def _replay_needs_path(self) -> SourceConfig:
        if self.kind == "replay" and not self.path:
            raise ValueError("source.kind 'replay' needs source.path")
        return self


class RobotConfig(_Model):
    position_m: tuple[float, float, float] = Field(
        (0.5, 0.46, 0.49),
        description="robot (hand-over point) in the camera optical frame, metres",
    )

    @model_validator(mode="after")
    def _bounded(self) -> RobotConfig:
        if any(abs(v) > 20 for v in self.position_m):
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


class ClusterConfig(_Model):
    voxel_m: float = Field(0.01, gt=0.0, le=0.1, description="voxel size of the downsampled cloud")
    tolerance_m: float = Field(0.03, gt=0.0, le=0.5, description="Euclidean cluster tolerance")
    min_points: int = Field(30, ge=1, le=10_000_000, description="smallest cluster kept (sampled points)")
    max_points: int = Field(50_000, ge=1, le=10_000_000, description="largest cluster kept (sampled points)")

    @model_validator(mode="after")
    def _min_below_max(self) -> ClusterConfig:
        if self.min_points > self.max_points:
            raise ValueError(f"min_points ({self.min_points}) is above max_points ({self.max_points})")
        return self


class SkinConfig(_Model):
    color_space: Literal["ycbcr", "hsv", "normrg"] = Field("ycbcr", description="skin colour space")
    stride: int = Field(2, ge=1, le=8, description="pixel sampling step (1 = every pixel)")
    depth: DepthConfig = DepthConfig()
    ycbcr: YCbCrConfig = YCbCrConfig()
    hsv: HSVConfig = HSVConfig()
    normrg: NormRGConfig = NormRGConfig()
    cluster: ClusterConfig = ClusterConfig()
    palm_offset_m: float = Field(
        0.025, ge=0.0, le=0.1, description="palm centre lies this far behind the visible skin, along the ray"
    )


class FaceConfig(_Model):
    remove_near_head: bool = Field(True, description="drop skin points near the /head joint")
    radius_m: float = Field(0.16, ge=0.0, le=1.0, description="radius around /head that is removed")
    head_max_age_s: float = Field(1.0, gt=0.0, le=60.0, description="oldest /head joint still used")


class SkeletonConfig(_Model):
    hand: Literal["nearest", "left", "right"] = Field(
        "nearest", description="skeleton hand to compare: the one nearest the robot, or a fixed side"
    )


class SelectorConfig(_Model):
    mode: Literal["prox"] = Field("prox", description="selection rule")
    switch_distance_m: float = Field(0.10, gt=0.0, le=2.0, description="prox: use skin when farther apart")
    skeleton_max_age_s: float = Field(0.2, gt=0.0, le=10.0, description="older skeleton counts as absent")


class HealthConfig(_Model):
    wait_timeout_s: float = Field(0.5, gt=0.0, le=60.0, description="no skin hand this long: state waiting")


class ServerConfig(_Model):
    host: str = Field("127.0.0.1", description="bind address (override with --host)")
    port: int = Field(8000, ge=0, le=65535, description="port (override with --port)")
    client_queue: int = Field(8, ge=1, le=1000, description="messages queued per WebSocket client")


class Config(_Model):
    """The whole running configuration."""

    camera: CameraConfig = CameraConfig()
    source: SourceConfig = SourceConfig()
    robot: RobotConfig = RobotConfig()
    skin: SkinConfig = SkinConfig()
    face: FaceConfig = FaceConfig()
    skeleton: SkeletonConfig = SkeletonConfig()
    selector: SelectorConfig = SelectorConfig()
    health: HealthConfig = HealthConfig()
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
