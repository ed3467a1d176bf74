"""A small vectorised ray-caster for synthetic RGB-D frames, with a structured-light sensor model.

Primitives (ellipsoids and boxes) are ray-cast only inside their projected bounding boxes, so a
VGA frame of a person costs a few milliseconds. Each pixel also records which primitive it shows,
so ground truth (is the hand visible?) comes from the very same render.

Sensor model, like a Kinect: depth noise growing with the square of distance (Nguyen et al. 2012),
millimetre quantisation, a 0.5-4.5 m range, shadow holes on the far side of depth edges, holes on
very dark surfaces, and colour noise.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

CAMERA_HEIGHT_M = 1.74
CAMERA_TILT_DEG = 20.0
RANGE_M = (0.5, 4.5)
WALL_Y_M = 4.0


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


def camera_pose(tilt_deg: float = CAMERA_TILT_DEG, height_m: float = CAMERA_HEIGHT_M,
                roll_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (camera optical -> world) and camera centre; world: x right, y ahead, z up.
    The camera looks along +y, pitched down by ``tilt_deg`` and rolled by ``roll_deg`` about its axis."""
    th = math.radians(tilt_deg)
    x_c = np.array([1.0, 0.0, 0.0])
    y_c = np.array([0.0, -math.sin(th), -math.cos(th)])
    z_c = np.array([0.0, math.cos(th), -math.sin(th)])
    if roll_deg:
        r = math.radians(roll_deg)
        x_c, y_c = math.cos(r) * x_c + math.sin(r) * y_c, -math.sin(r) * x_c + math.cos(r) * y_c
    return np.stack([x_c, y_c, z_c], axis=1), np.array([0.0, 0.0, height_m])


def look_at(centre: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Rotation (camera optical -> world, z up) of a level camera at ``centre`` looking at ``target``:
    optical z towards the target, x to the right (horizontal), y down."""
    z = np.asarray(target, float) - np.asarray(centre, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, np.array([0.0, 0.0, 1.0]))
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def frame_along(axis: np.ndarray, hint: np.ndarray | None = None) -> np.ndarray:
    """A rotation whose third column is ``axis`` (unit) and whose first is near ``hint``."""
    z = axis / np.linalg.norm(axis)
    h = np.array([1.0, 0.0, 0.0]) if hint is None else hint
    if abs(float(np.dot(h, z))) > 0.95:
        h = np.array([0.0, 1.0, 0.0])
    x = h - np.dot(h, z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


# A texture maps local hit points (unit-shape coordinates, (M,3)) to RGB (M,3) before shading.
Texture = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True, eq=False)
class Prim:
    """An ellipsoid (``box=False``: unit sphere in local coordinates) or a box (unit cube)."""

    centre: np.ndarray  # world, metres
    rot: np.ndarray  # local -> world
    semi: np.ndarray  # semi-axes / half sizes, metres
    colour: np.ndarray  # RGB 0-255
    texture: Texture | None = None
    box: bool = False
    tag: str = ""  # e.g. "hand:0:left", "head:0": ground truth looks these up
    meta: dict[str, float] = field(default_factory=dict)


def ellipsoid(centre: np.ndarray, rot: np.ndarray, semi: np.ndarray, colour: np.ndarray, tag: str = "",
              texture: Texture | None = None) -> Prim:
    return Prim(np.asarray(centre, float), rot, np.asarray(semi, float), np.asarray(colour, float), texture,
                False, tag)


def limb(a: np.ndarray, b: np.ndarray, radius: float, colour: np.ndarray, tag: str = "") -> Prim:
    length = float(np.linalg.norm(b - a))
    return ellipsoid((a + b) / 2, frame_along(b - a), np.array([radius, radius, length / 2 + 0.2 * radius]), colour,
                     tag)


def box(centre: np.ndarray, half: np.ndarray, colour: np.ndarray, tag: str = "", rot: np.ndarray | None = None,
        texture: Texture | None = None) -> Prim:
    return Prim(np.asarray(centre, float), np.eye(3) if rot is None else rot, np.asarray(half, float),
                np.asarray(colour, float), texture, True, tag)


@dataclass
class RenderResult:
    z_m: np.ndarray  # (H,W) true depth, inf where nothing
    rgb: np.ndarray  # (H,W,3) float, before sensor noise
    ids: np.ndarray  # (H,W) int16 index into prims, -1 background
    counts: np.ndarray = field(default_factory=lambda: np.zeros(0, np.intp))  # visible pixels per prim


_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)


@dataclass(frozen=True)
class _Hit:
    """What the shading pass needs of a prim the depth pass drew."""

    bbox: tuple[int, int, int, int]
    o: np.ndarray  # camera centre in unit-shape coordinates
    m: np.ndarray  # camera offset -> unit-shape coordinates
    rot_c: np.ndarray  # local -> camera


@dataclass(frozen=True)
class Room:
    """The static room and sensor: camera pose, back wall, light and noise levels."""

    camera_height_m: float = CAMERA_HEIGHT_M
    camera_tilt_deg: float = CAMERA_TILT_DEG
    camera_roll_deg: float = 0.0
    wall_y_m: float = WALL_Y_M
    wall_rgb: tuple[float, float, float] = (150.0, 160.0, 178.0)
    floor_rgb: tuple[float, float, float] = (95.0, 98.0, 100.0)
    light_dir: tuple[float, float, float] = (-0.25, -0.55, -1.0)  # camera frame, towards the scene
    depth_noise: float = 1.0  # x the Kinect noise model
    colour_noise: float = 3.0  # standard deviation, 0-255 units


class Renderer:
    """Renders prims over a static room (floor, back wall) for one camera."""

    N_NOISE = 4

    def __init__(self, resolution: str, seed: int, room: Room | None = None,
                 pose: tuple[np.ndarray, np.ndarray] | None = None, focal_scale: float = 1.0):
        """``pose``: (rotation camera optical -> world, camera centre) instead of the room's camera
        (several cameras on one scene). ``focal_scale``: the focal length times this (another lens:
        below 1 a wider field of view, as a RealSense-class camera's)."""
        self.room = room = room or Room()
        self.K, self.width, self.height = intrinsics(resolution)
        if focal_scale != 1.0:
            self.K[0, 0] *= focal_scale
            self.K[1, 1] *= focal_scale
        if pose is None:
            self.R_wc, self.C = camera_pose(room.camera_tilt_deg, room.camera_height_m, room.camera_roll_deg)
        else:
            self.R_wc, self.C = np.asarray(pose[0], float), np.asarray(pose[1], float)
        light = np.asarray(room.light_dir, dtype=float)
        self._light = light / np.linalg.norm(light)
        u, v = np.meshgrid(np.arange(self.width, dtype=np.float64), np.arange(self.height, dtype=np.float64))
        # Rays with z = 1 in the camera frame: a hit at ray parameter t has depth z = t.
        self.rays = np.stack([(u - self.K[0, 2]) / self.K[0, 0], (v - self.K[1, 2]) / self.K[1, 1],
                              np.ones_like(u)], axis=-1)
        self._ray_x = (np.arange(self.width, dtype=np.float64) - self.K[0, 2]) / self.K[0, 0]
        self._ray_y = (np.arange(self.height, dtype=np.float64) - self.K[1, 2]) / self.K[1, 1]
        self._bg_z, self._bg_rgb = self._background()
        rng = np.random.default_rng([seed, 7])
        shape = (self.height, self.width)
        self._depth_noise = rng.standard_normal((self.N_NOISE, *shape), dtype=np.float32) * np.float32(room.depth_noise)
        self._colour_noise = rng.normal(0, room.colour_noise, (self.N_NOISE, *shape, 3)).astype(np.float32)
        self._dark_holes = rng.random((self.N_NOISE, *shape), dtype=np.float32) < 0.6

    def to_camera(self, p_w: np.ndarray) -> np.ndarray:
        return (np.asarray(p_w) - self.C) @ self.R_wc

    def to_world(self, p_c: np.ndarray) -> np.ndarray:
        return self.C + self.R_wc @ np.asarray(p_c, dtype=float)

    def project(self, p_c: np.ndarray) -> tuple[float, float]:
        return (float(self.K[0, 0] * p_c[0] / p_c[2] + self.K[0, 2]),
                float(self.K[1, 1] * p_c[1] / p_c[2] + self.K[1, 2]))

    def _background(self) -> tuple[np.ndarray, np.ndarray]:
        d_w = self.rays @ self.R_wc.T
        with np.errstate(divide="ignore", invalid="ignore"):
            t_floor = np.where(d_w[..., 2] < 0, -self.C[2] / d_w[..., 2], np.inf)
            t_wall = np.where(d_w[..., 1] > 0, (self.room.wall_y_m - self.C[1]) / d_w[..., 1], np.inf)
        floor = t_floor < t_wall
        z = np.minimum(t_floor, t_wall)
        # A ray that meets neither (a camera looking along the wall) sees nothing: no reading.
        hit = self.C + d_w * np.where(np.isfinite(z), z, 0.0)[..., None]
        rgb = np.empty((*z.shape, 3))
        checker = ((np.floor(hit[..., 0] / 0.5) + np.floor(hit[..., 1] / 0.5)) % 2)[..., None]
        rgb[:] = np.where(floor[..., None], np.asarray(self.room.floor_rgb) + 20 * checker,
                          np.asarray(self.room.wall_rgb) - 12 * (hit[..., 2:3] > 1.0))
        return z, rgb.astype(np.float32)

    def _bbox(self, centre_c: np.ndarray, rot_c: np.ndarray, semi: np.ndarray, box: bool,
              radius: float) -> tuple[int, int, int, int] | None:
        """Pixel bounds of a prim. An ellipsoid wholly in front of the camera: the exact bounds of
        its image (tangent lines of the projected dual quadric); a box: its corners projected;
        otherwise the bounds of its bounding sphere's cube, clamped near the camera."""
        signs = _SIGNS
        if not box and centre_c[2] - radius > 0.05:
            # Dual quadric of the ellipsoid, projected: C* = K [I|0] Q* [I|0]^T K^T. The lines
            # u = const tangent to the image ellipse solve C*00 - 2u C*02 + u^2 C*22 = 0.
            a_inv = (rot_c * semi**2) @ rot_c.T
            c_star = self.K @ (a_inv - np.outer(centre_c, centre_c)) @ self.K.T
            bounds = []
            for k in (0, 1):
                disc = c_star[k, 2] ** 2 - c_star[k, k] * c_star[2, 2]
                root = math.sqrt(max(disc, 0.0))
                bounds.append(((c_star[k, 2] - root) / c_star[2, 2], (c_star[k, 2] + root) / c_star[2, 2]))
            (ua, ub), (va, vb) = bounds
            u_lo, u_hi, v_lo, v_hi = min(ua, ub), max(ua, ub), min(va, vb), max(va, vb)
        else:
            cube = centre_c + radius * signs
            if cube[:, 2].max() <= 0.05:
                return None
            obb = centre_c + (signs * semi) @ rot_c.T
            corners = obb if box and obb[:, 2].min() > 0.05 else cube
            z = np.maximum(corners[:, 2], 0.05)
            u = self.K[0, 0] * corners[:, 0] / z + self.K[0, 2]
            v = self.K[1, 1] * corners[:, 1] / z + self.K[1, 2]
            u_lo, u_hi, v_lo, v_hi = u.min(), u.max(), v.min(), v.max()
        u0, u1 = max(int(u_lo), 0), min(math.ceil(u_hi) + 1, self.width)
        v0, v1 = max(int(v_lo), 0), min(math.ceil(v_hi) + 1, self.height)
        if u0 >= u1 or v0 >= v1:
            return None
        return u0, v0, u1, v1

    def _depth_pass(self, pid: int, prim: Prim, z_m: np.ndarray, ids: np.ndarray) -> _Hit | None:
        """Ray-cast one prim into the depth and id buffers (no shading: that is done once per
        visible pixel afterwards, not for every prim a later one hides)."""
        c = self.R_wc.T @ (prim.centre - self.C)
        rot_c = self.R_wc.T @ prim.rot
        radius = float(np.linalg.norm(prim.semi)) if prim.box else float(prim.semi.max())
        bb = self._bbox(c, rot_c, prim.semi, prim.box, radius)
        if bb is None:
            return None
        u0, v0, u1, v1 = bb
        m = (rot_c / prim.semi).T  # camera offset -> unit-shape coordinates (S^-1 R^T)
        o = m @ (-c)
        # A ray is (x, y, 1) with x depending on the column only and y on the row only, so every
        # per-pixel term is an outer sum of a row vector and a column vector (no (H,W,3) arrays).
        x = self._ray_x[u0:u1][None, :]
        y = self._ray_y[v0:v1][:, None]
        if prim.box:
            tmin = np.full((v1 - v0, u1 - u0), -np.inf)
            tmax = np.full((v1 - v0, u1 - u0), np.inf)
            with np.errstate(divide="ignore", invalid="ignore"):
                for k in range(3):
                    dk = x * m[k, 0] + y * m[k, 1] + m[k, 2]
                    t1 = (-1.0 - o[k]) / dk
                    t2 = (1.0 - o[k]) / dk
                    np.fmax(tmin, np.minimum(t1, t2), out=tmin)
                    np.fmin(tmax, np.maximum(t1, t2), out=tmax)
            t = tmin
            front = (tmax >= tmin) & (tmin > 0)
        else:
            q = m.T @ m  # |d|^2 = r^T Q r
            a = (q[0, 0] * x + 2.0 * q[0, 1] * y + 2.0 * q[0, 2]) * x + (q[1, 1] * y + 2.0 * q[1, 2]) * y + q[2, 2]
            om = o @ m
            b = 2.0 * (om[0] * x + om[1] * y + om[2])
            disc = b * b - 4.0 * a * (float(o @ o) - 1.0)
            front = disc > 0
            with np.errstate(invalid="ignore"):
                t = (-b - np.sqrt(disc)) / (2.0 * a)
            front &= t > 0
        zroi = z_m[v0:v1, u0:u1]
        front &= t < zroi
        if not front.any():
            return None
        np.copyto(zroi, t, where=front)
        np.copyto(ids[v0:v1, u0:u1], pid, where=front)
        return _Hit(bb, o, m, rot_c)

    def _shade_all(self, prims: list[Prim], hits: list[_Hit | None], out: RenderResult) -> None:
        """Shade every visible pixel once: Lambert over the prim's colour or texture.

        Visible pixels are sorted by prim id (a radix sort), so each prim's pixels are one
        contiguous run worked on with that prim's scalars: no per-pixel gathers of parameters.
        Lambert needs no camera-frame normal: for an ellipsoid with local hit point l (unit
        sphere), the normal is n = R S^-1 l, so n . L = l . (S^-1 R^T L) and |n|^2 = sum l_k^2 / s_k^2;
        for a box face it is the sign of the dominant axis times (R^T L) on that axis."""
        ids = out.ids.ravel()
        flat = np.flatnonzero(ids >= 0)
        out.counts = np.zeros(len(prims), np.intp)
        if flat.size == 0:
            return
        order = np.argsort(ids[flat], kind="stable")
        flat = flat[order]
        bounds = np.searchsorted(ids[flat], np.arange(len(prims) + 1))
        out.counts = np.diff(bounds)
        t_all = out.z_m.ravel()[flat]  # rays have z = 1: the ray parameter is the depth
        x_all = self._ray_x[flat % self.width]
        y_all = self._ray_y[flat // self.width]
        colour = np.empty((flat.size, 3))
        for i, (prim, hit) in enumerate(zip(prims, hits, strict=True)):
            a, b = bounds[i], bounds[i + 1]
            if hit is None or a == b:
                continue
            t, x, y, m = t_all[a:b], x_all[a:b], y_all[a:b], hit.m
            local = np.stack([hit.o[k] + t * (m[k, 0] * x + m[k, 1] * y + m[k, 2]) for k in range(3)], axis=1)
            w = hit.rot_c.T @ self._light
            if prim.box:
                axis = np.argmax(np.abs(local), axis=1)
                lambert = np.sign(local[np.arange(b - a), axis]) * w[axis]
            else:
                q = 1.0 / prim.semi
                lambert = (local @ (w * q)) / np.sqrt((local * local) @ (q * q))
            np.clip(lambert, 0.0, 1.0, out=lambert)
            base = prim.colour if prim.texture is None else prim.texture(local, prim.colour)
            np.multiply(base, (0.55 + 0.45 * lambert)[:, None], out=colour[a:b])
        # One channel at a time: a strided scatter of scalars is cheaper than one of 3-element rows.
        rgb = out.rgb.reshape(-1, 3)
        for k in range(3):
            rgb[:, k][flat] = colour[:, k]

    def render(self, prims: list[Prim]) -> RenderResult:
        out = RenderResult(self._bg_z.copy(), self._bg_rgb.copy(), np.full(self._bg_z.shape, -1, np.int16))
        hits = [self._depth_pass(pid, prim, out.z_m, out.ids) for pid, prim in enumerate(prims)]
        self._shade_all(prims, hits, out)
        return out

    def sensor(self, res: RenderResult, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Apply the sensor model: (rgb uint8, depth uint16 mm) from a noiseless render."""
        k = index % self.N_NOISE
        zbuf = res.z_m
        z = np.minimum(zbuf, 10.0).astype(np.float32)
        sigma = np.float32(0.0019) * (z - np.float32(0.4)) ** 2 + np.float32(0.0012)
        z += sigma * self._depth_noise[k]
        valid = (z >= RANGE_M[0]) & (z <= RANGE_M[1])
        # Shadow holes: the far side of a depth edge gets no reading (projector/camera baseline).
        edge = np.zeros_like(valid)
        with np.errstate(invalid="ignore"):  # inf - inf where nothing was hit: no edge
            edge[:, 1:] = (zbuf[:, 1:] - zbuf[:, :-1]) > 0.08
        edge[:, 2:] |= edge[:, 1:-1]
        # Very dark surfaces return too little infrared: many of their pixels have no reading.
        rgb = res.rgb.astype(np.float32, copy=False)
        dark = (rgb[..., 0] + rgb[..., 1] + rgb[..., 2]) < np.float32(3 * 28.0)  # not sum(axis=2): 10x slower
        holes = edge | (dark & self._dark_holes[k])
        depth = (z * np.float32(1000.0) + np.float32(0.5)).astype(np.uint16)
        depth[~valid | holes] = 0
        colour = rgb + self._colour_noise[k]
        np.clip(colour, 0, 255, out=colour)
        return colour.astype(np.uint8), depth
