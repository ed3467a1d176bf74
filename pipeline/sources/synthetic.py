"""A synthetic RGB-D scene: a person handing over to a robot, seen by a Kinect-class camera.

The camera stands 1.74 m high and looks down by 20 degrees, as in the original workplace. The
person is a set of ellipsoids (head with a face and hair, neck, torso, arms in sleeves, hands,
legs) in front of a wall, on a floor. Each frame is ray-cast per primitive inside the primitive's
projected bounding box, so a VGA frame costs a few milliseconds. Colour, depth, the 15 skeleton
joints and the ground truth all come from the same body model, and everything is deterministic
for a given seed and frame index.

Sensor model: depth noise growing with the square of distance (Kinect: Nguyen et al. 2012),
millimetre quantisation, a 0.5-4.5 m range, shadow holes at depth edges and colour noise.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from pipeline.config import JOINT_NAMES
from pipeline.messages import Frame

CAMERA_HEIGHT_M = 1.74
CAMERA_TILT_DEG = 20.0
RANGE_M = (0.5, 4.5)
WALL_Y_M = 4.0
CYCLE_S = 5.0  # rest, reach, hold, withdraw

J = {name: i for i, name in enumerate(JOINT_NAMES)}


def intrinsics(resolution: str) -> tuple[np.ndarray, int, int]:
    """Kinect-like pinhole intrinsics for 'vga' (640x480) or 'qvga' (320x240)."""
    if resolution == "vga":
        w, h, f = 640, 480, 525.0
    elif resolution == "qvga":
        w, h, f = 320, 240, 262.5
    else:
        raise ValueError(f"unknown resolution {resolution!r} (vga or qvga)")
    K = np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]])
    return K, w, h


def camera_pose(tilt_deg: float = CAMERA_TILT_DEG,
                height_m: float = CAMERA_HEIGHT_M) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (camera optical -> world) and camera centre; world: x right, y ahead, z up."""
    th = math.radians(tilt_deg)
    x_c = np.array([1.0, 0.0, 0.0])
    y_c = np.array([0.0, -math.sin(th), -math.cos(th)])
    z_c = np.array([0.0, math.cos(th), -math.sin(th)])
    return np.stack([x_c, y_c, z_c], axis=1), np.array([0.0, 0.0, height_m])


def _frame_along(axis: np.ndarray, hint: np.ndarray | None = None) -> np.ndarray:
    """A rotation whose third column is ``axis`` (unit) and whose first is near ``hint``."""
    z = axis / np.linalg.norm(axis)
    h = np.array([1.0, 0.0, 0.0]) if hint is None else hint
    if abs(float(np.dot(h, z))) > 0.95:
        h = np.array([0.0, 1.0, 0.0])
    x = h - np.dot(h, z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


@dataclass(frozen=True)
class Ellipsoid:
    centre: np.ndarray  # world, metres
    rot: np.ndarray  # local -> world
    semi: np.ndarray  # semi-axes, metres
    colour: np.ndarray  # RGB 0-255
    texture: str = "plain"  # plain | head


def _limb(a: np.ndarray, b: np.ndarray, radius: float, colour: np.ndarray) -> Ellipsoid:
    length = float(np.linalg.norm(b - a))
    return Ellipsoid((a + b) / 2, _frame_along(b - a), np.array([radius, radius, length / 2 + 0.2 * radius]), colour)


def _two_link_elbow(s: np.ndarray, h: np.ndarray, l1: float, l2: float,
                    bend: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Elbow of a two-link arm from shoulder ``s`` to hand ``h`` bending towards ``bend``; the hand
    is pulled in when out of reach. Returns (elbow, reachable hand)."""
    d_vec = h - s
    d = float(np.linalg.norm(d_vec))
    u = d_vec / d
    d = min(d, l1 + l2 - 1e-3)
    h = s + u * d
    a = (l1 * l1 - l2 * l2 + d * d) / (2 * d)
    r = math.sqrt(max(l1 * l1 - a * a, 0.0))
    b = bend - np.dot(bend, u) * u
    b /= np.linalg.norm(b)
    return s + a * u + r * b, h


def _smoothstep(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3 - 2 * x)


SKIN_TONES = np.array(
    [[233, 190, 160], [224, 172, 140], [198, 145, 110], [170, 115, 80], [141, 90, 60], [105, 68, 45]], dtype=float
)
SHIRTS = np.array([[40, 70, 140], [30, 110, 70], [90, 90, 100], [60, 60, 160], [20, 20, 30]], dtype=float)


@dataclass(frozen=True)
class SceneParams:
    distance_m: float
    lateral_m: float
    height_m: float
    skin_rgb: np.ndarray
    shirt_rgb: np.ndarray
    trousers_rgb: np.ndarray

    @staticmethod
    def draw(seed: int) -> SceneParams:
        rng = np.random.default_rng(seed)
        return SceneParams(
            distance_m=float(rng.uniform(1.4, 2.1)),
            lateral_m=float(rng.uniform(-0.25, 0.05)),
            height_m=float(rng.uniform(1.62, 1.88)),
            skin_rgb=SKIN_TONES[rng.integers(len(SKIN_TONES))] * rng.uniform(0.95, 1.05, 3),
            shirt_rgb=SHIRTS[rng.integers(len(SHIRTS))],
            trousers_rgb=np.array([35.0, 35.0, 45.0]) * rng.uniform(0.8, 1.2),
        )


class HandoverScene:
    """The ``handover`` scenario: a standing person reaches towards the robot, holds, withdraws.

    ``robot_c`` is the robot's position in the camera optical frame (the config's
    ``robot.position_m``); the reaching hand is the person's left, on the robot's side.
    """

    N_NOISE = 4

    def __init__(self, resolution: str = "vga", seed: int = 0, fps: float = 30.0,
                 robot_c: tuple[float, float, float] = (0.5, 0.46, 0.49)):
        self.seed = seed
        self.fps = fps
        self.K, self.width, self.height = intrinsics(resolution)
        self.R_wc, self.C = camera_pose()
        self.params = SceneParams.draw(seed)
        self.robot_w = self.C + self.R_wc @ np.asarray(robot_c, dtype=float)
        u, v = np.meshgrid(np.arange(self.width, dtype=np.float64), np.arange(self.height, dtype=np.float64))
        # Rays with z = 1 in the camera frame: a hit at ray parameter t has depth z = t.
        self.rays = np.stack([(u - self.K[0, 2]) / self.K[0, 0], (v - self.K[1, 2]) / self.K[1, 1],
                              np.ones_like(u)], axis=-1)
        self._bg_z, self._bg_rgb = self._background()
        rng = np.random.default_rng([seed, 7])
        shape = (self.height, self.width)
        self._depth_noise = rng.standard_normal((self.N_NOISE, *shape), dtype=np.float32)
        self._colour_noise = rng.normal(0, 3.0, (self.N_NOISE, *shape, 3)).astype(np.float32)

    # -- body model ---------------------------------------------------------------------------

    def reach_phase(self, t: float) -> float:
        c = t % CYCLE_S
        if c < 1.0:
            return 0.0
        if c < 2.5:
            return _smoothstep((c - 1.0) / 1.5)
        if c < 3.5:
            return 1.0
        return 1.0 - _smoothstep((c - 3.5) / 1.5)

    def body(self, t: float) -> tuple[np.ndarray, list[Ellipsoid]]:
        """Joints (15,3) and primitives in the world frame at time ``t`` seconds."""
        p = self.params
        s = p.height_m / 1.75
        px, d, h = p.lateral_m, p.distance_m, p.height_m
        sway = 0.01 * math.sin(2 * math.pi * t / 3.7)
        base = np.array([px + sway, d, 0.0])
        jt = np.zeros((15, 3))
        jt[J["head"]] = base + [0, 0, h - 0.115 * s]
        jt[J["neck"]] = base + [0, 0, h - 0.23 * s]
        jt[J["torso"]] = base + [0, 0, h - 0.50 * s]
        for side, sx in (("left", 1.0), ("right", -1.0)):
            jt[J[f"{side}_shoulder"]] = base + [sx * 0.19 * s, 0, h - 0.29 * s]
            jt[J[f"{side}_hip"]] = base + [sx * 0.10 * s, 0, 0.53 * h]
            jt[J[f"{side}_knee"]] = base + [sx * 0.10 * s, -0.02, 0.29 * h]
            jt[J[f"{side}_foot"]] = base + [sx * 0.11 * s, -0.05, 0.06]
        l1, l2 = 0.30 * s, 0.28 * s
        # Left (robot side) hand: from rest beside the hip towards the robot and back.
        ls = jt[J["left_shoulder"]]
        rest = ls + np.array([0.07, -0.12, -0.49]) * s
        to_robot = self.robot_w - ls
        target = ls + 0.85 * (l1 + l2) * to_robot / np.linalg.norm(to_robot)
        a = self.reach_phase(t)
        hand = rest + a * (target - rest) + a * np.array([0.0, 0.0, 0.012 * math.sin(2 * math.pi * t)])
        elbow, hand = _two_link_elbow(ls, hand, l1, l2, np.array([0.5, 0.3, -1.0]))
        jt[J["left_elbow"]], jt[J["left_hand"]] = elbow, hand
        rs = jt[J["right_shoulder"]]
        r_hand = rs + np.array([-0.06, -0.08, -0.50]) * s
        r_elbow, r_hand = _two_link_elbow(rs, r_hand, l1, l2, np.array([-0.5, 0.3, -1.0]))
        jt[J["right_elbow"]], jt[J["right_hand"]] = r_elbow, r_hand

        skin, shirt, trousers = p.skin_rgb, p.shirt_rgb, p.trousers_rgb
        eye = np.eye(3)
        prims = [
            Ellipsoid(jt[J["head"]], eye, np.array([0.078, 0.092, 0.112]) * s, skin, "head"),
            _limb(jt[J["neck"]] - [0, 0, 0.03], jt[J["head"]] - [0, 0, 0.06 * s], 0.05 * s, skin * 0.92),
            Ellipsoid(jt[J["torso"]] + [0, 0, 0.04 * s], eye, np.array([0.17, 0.11, 0.27]) * s, shirt),
            Ellipsoid((jt[J["left_hip"]] + jt[J["right_hip"]]) / 2, eye, np.array([0.16, 0.10, 0.11]) * s, trousers),
        ]
        for side in ("left", "right"):
            sh, el, ha = jt[J[f"{side}_shoulder"]], jt[J[f"{side}_elbow"]], jt[J[f"{side}_hand"]]
            fore = (ha - el) / np.linalg.norm(ha - el)
            wrist = ha - 0.065 * s * fore
            prims += [
                _limb(sh, el, 0.05 * s, shirt),
                _limb(el, wrist, 0.042 * s, shirt),
                Ellipsoid(ha, _frame_along(fore), np.array([0.042, 0.035, 0.05]) * s, skin),
                _limb(jt[J[f"{side}_hip"]], jt[J[f"{side}_knee"]], 0.07 * s, trousers),
                _limb(jt[J[f"{side}_knee"]], jt[J[f"{side}_foot"]], 0.055 * s, trousers),
            ]
        return jt, prims

    # -- rendering ----------------------------------------------------------------------------

    def _background(self) -> tuple[np.ndarray, np.ndarray]:
        d_w = self.rays @ self.R_wc.T
        with np.errstate(divide="ignore", invalid="ignore"):
            t_floor = np.where(d_w[..., 2] < 0, -self.C[2] / d_w[..., 2], np.inf)
            t_wall = np.where(d_w[..., 1] > 0, (WALL_Y_M - self.C[1]) / d_w[..., 1], np.inf)
        floor = t_floor < t_wall
        z = np.minimum(t_floor, t_wall)
        hit = self.C + d_w * z[..., None]
        rgb = np.empty((*z.shape, 3))
        checker = ((np.floor(hit[..., 0] / 0.5) + np.floor(hit[..., 1] / 0.5)) % 2)[..., None]
        rgb[:] = np.where(floor[..., None], np.array([95.0, 98.0, 100.0]) + 20 * checker,
                          np.array([150.0, 160.0, 178.0]) - 12 * (hit[..., 2:3] > 1.0))
        return z, rgb

    def _shade(self, prim: Ellipsoid, local: np.ndarray, normal_c: np.ndarray) -> np.ndarray:
        light = np.array([-0.25, -0.55, -1.0])
        light /= np.linalg.norm(light)
        lambert = np.clip(normal_c @ light, 0.0, 1.0)[:, None]
        colour = np.broadcast_to(prim.colour, local.shape).copy()
        if prim.texture == "head":
            x, y, z = local[:, 0], local[:, 1], local[:, 2]
            front = y < -0.2
            hair = (z > 0.45) | ((y > -0.15) & (z > -0.35))
            eyes = front & (np.minimum((x - 0.36) ** 2, (x + 0.36) ** 2) + (z - 0.18) ** 2 < 0.016)
            brows = front & (np.abs(np.abs(x) - 0.36) < 0.16) & (np.abs(z - 0.34) < 0.04)
            mouth = front & (np.abs(x) < 0.28) & (np.abs(z + 0.45) < 0.06)
            colour[hair | brows] = (45.0, 32.0, 25.0)
            colour[eyes] = (60.0, 45.0, 40.0)
            colour[mouth] = prim.colour * np.array([0.8, 0.5, 0.5])
        return colour * (0.55 + 0.45 * lambert)

    def _bbox(self, centre_c: np.ndarray, radius: float) -> tuple[int, int, int, int] | None:
        corners = centre_c + radius * np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        if corners[:, 2].max() <= 0.05:
            return None
        z = np.maximum(corners[:, 2], 0.05)
        u = self.K[0, 0] * corners[:, 0] / z + self.K[0, 2]
        v = self.K[1, 1] * corners[:, 1] / z + self.K[1, 2]
        u0, u1 = max(int(u.min()), 0), min(math.ceil(u.max()) + 1, self.width)
        v0, v1 = max(int(v.min()), 0), min(math.ceil(v.max()) + 1, self.height)
        if u0 >= u1 or v0 >= v1:
            return None
        return u0, v0, u1, v1

    def _raycast(self, prim: Ellipsoid, zbuf: np.ndarray, rgb: np.ndarray) -> None:
        c = self.R_wc.T @ (prim.centre - self.C)
        rot_c = self.R_wc.T @ prim.rot
        box = self._bbox(c, float(prim.semi.max()))
        if box is None:
            return
        u0, v0, u1, v1 = box
        m = (rot_c / prim.semi).T  # camera offset -> unit-sphere coordinates (S^-1 R^T)
        d = self.rays[v0:v1, u0:u1] @ m.T
        o = m @ (-c)
        a = np.einsum("ijk,ijk->ij", d, d)
        b = 2.0 * (d @ o)
        disc = b * b - 4.0 * a * (float(o @ o) - 1.0)
        hit = disc > 0
        t = np.full(a.shape, np.inf)
        t[hit] = (-b[hit] - np.sqrt(disc[hit])) / (2.0 * a[hit])
        zroi = zbuf[v0:v1, u0:u1]
        front = hit & (t > 0) & (t < zroi)
        if not front.any():
            return
        tf = t[front]
        local = o + tf[:, None] * d[front]
        normal = (local / prim.semi) @ rot_c.T
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        zroi[front] = tf
        rgb[v0:v1, u0:u1][front] = self._shade(prim, local, normal)

    def joints_c(self, t: float) -> np.ndarray:
        jt, _ = self.body(t)
        return (jt - self.C) @ self.R_wc

    def render(self, index: int, stamp_s: float | None = None) -> Frame:
        """Frame ``index`` of the scene (time index / fps), with skeleton and ground truth."""
        t = index / self.fps
        jt_w, prims = self.body(t)
        zbuf = self._bg_z.copy()
        rgb = self._bg_rgb.copy()
        for prim in prims:
            self._raycast(prim, zbuf, rgb)
        k = index % self.N_NOISE
        sigma = 0.0012 + 0.0019 * (np.minimum(zbuf, 10.0) - 0.4) ** 2
        z = zbuf + sigma * self._depth_noise[k]
        valid = (z >= RANGE_M[0]) & (z <= RANGE_M[1])
        # Shadow holes: the far side of a depth edge gets no reading (projector/camera baseline).
        edge = np.zeros_like(valid)
        edge[:, 1:] = (zbuf[:, 1:] - zbuf[:, :-1]) > 0.08
        edge[:, 2:] |= edge[:, 1:-1]
        depth = np.where(valid & ~edge, np.round(z * 1000.0), 0).astype(np.uint16)
        colour = np.clip(rgb + self._colour_noise[k], 0, 255).astype(np.uint8)

        joints_c = (jt_w - self.C) @ self.R_wc
        rng = np.random.default_rng([self.seed, index, 1])
        skeleton = (joints_c + rng.normal(0, 0.006, joints_c.shape)).astype(np.float32)
        return Frame(
            seq=index,
            stamp_s=t if stamp_s is None else stamp_s,
            rgb=colour,
            depth_mm=depth,
            K=self.K.copy(),
            skeleton_m=skeleton,
            hand_gt_m=joints_c[J["left_hand"]].astype(np.float32),
            face_gt_m=joints_c[J["head"]].astype(np.float32),
        )


class SyntheticSource:
    """Live source over a synthetic scene: frames at the configured rate, stamped with wall time."""

    name = "capture"

    def __init__(self, scenario: str = "handover", resolution: str = "vga", seed: int = 0, fps: float = 30.0,
                 robot_c: tuple[float, float, float] = (0.5, 0.46, 0.49)):
        if scenario != "handover":
            raise ValueError(f"unknown scenario {scenario!r}")
        self._args = (resolution, seed, fps, robot_c)
        self.fps = fps
        self.scene: HandoverScene | None = None
        self._index = 0

    def open(self) -> None:
        if self.scene is None:
            resolution, seed, fps, robot_c = self._args
            self.scene = HandoverScene(resolution, seed, fps, robot_c)

    def close(self) -> None:
        pass  # the scene is kept: re-opening after a failure resumes where it was

    def period_s(self) -> float | None:
        return 1.0 / self.fps

    def read(self) -> Frame:
        assert self.scene is not None, "open() first"
        frame = self.scene.render(self._index, stamp_s=time.time())
        self._index += 1
        return frame


def synth_recording(scenario: str = "handover", frames: int = 150, seed: int = 0, resolution: str = "vga",
                    fps: float = 30.0, robot_c: tuple[float, float, float] = (0.5, 0.46, 0.49)):
    """Render ``frames`` frames of a scenario into a ``Recording`` (stamps from 0 at ``fps``)."""
    from pipeline.recording import Recording

    if scenario != "handover":
        raise ValueError(f"unknown scenario {scenario!r}")
    scene = HandoverScene(resolution, seed, fps, robot_c)
    return Recording.from_frames([scene.render(i) for i in range(frames)])
