"""The random scene suite: episodes drawn at random (domain randomisation), tuned to by nobody.

The named scenarios each test one failure; an episode here draws every condition independently
from its own seed (suite seed, episode index), so a rule that only holds for one scene fails here:

- the person: skin tone (light to dark, continuous), height, shirt, sleeve and trouser colours from
  a wide palette with skin-like colours (beige, tan, brown, pink, orange, red, dark red), folds in
  the cloth, sleeve length (long, short, rolled: bare forearms), hand shape (fist, open), bald;
- pose (standing, leaning towards the robot, crouching) and facing; the followed hand's motion
  (reach, rest beside the body, on the chest, in front of or beside the face), the other hand's;
- what the body tracker reports: correct, noisy, lost from the start, lost midway, arms swapped,
  elbow as hand, frozen joints;
- skin-coloured objects (wood, cardboard, tan plastic, a wall patch) beside the person, between the
  person and the robot, touching the person, or cut by the image border; a second person at a
  random place (farther from the robot than the followed person);
- light (brightness, colour temperature, direction), sensor noise, camera height, tilt and roll,
  wall distance and colour, and where the robot (the hand-over point) is.

Ground truth comes from the same render. The followed person is the one nearest the robot; the
followed hand is their visible hand nearest the robot (NaN when none is visible). Every pixel
knows which primitive it shows, so each frame also carries labelled 3D points of what is in view
(hand, face, the person's own body, another person, an object): the scorer tells on what a wrong
estimate landed.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from dataclasses import dataclass, field

import numpy as np

from pipeline.messages import Frame
from pipeline.sources.faces import face_bank
from pipeline.sources.render import Prim, Renderer, Room, box, ellipsoid
from pipeline.sources.scenes import (
    DISTRACTOR_COLOURS,
    MIN_VISIBLE_PX_VGA,
    SKIN_TONES,
    J,
    Person,
    _wood,
    body_prims,
    rise_hold_fall,
    two_link_elbow,
)

CLASSES = ("hand", "face", "body", "other_person", "object")
HAND, FACE, BODY, OTHER, OBJECT = range(5)

PALETTE: dict[str, tuple[float, float, float]] = {
    # skin-like
    "beige": (208, 182, 148), "tan": (186, 142, 102), "brown": (112, 76, 52), "pink": (232, 166, 172),
    "orange": (226, 128, 58), "red": (172, 36, 42), "dark_red": (112, 30, 34), "salmon": (228, 146, 118),
    "khaki": (172, 156, 112),
    # not
    "navy": (32, 42, 92), "blue": (52, 92, 172), "green": (42, 112, 72), "olive": (98, 100, 52),
    "grey": (122, 122, 128), "black": (26, 26, 30), "white": (226, 226, 222), "yellow": (222, 192, 62),
    "purple": (102, 52, 122), "denim": (72, 92, 132), "teal": (40, 120, 125),
}
SKIN_LIKE = ("beige", "tan", "brown", "pink", "orange", "red", "dark_red", "salmon", "khaki")
OTHER_COLOURS = tuple(k for k in PALETTE if k not in SKIN_LIKE)
WALLS = ((150, 160, 178), (200, 200, 195), (180, 170, 150), (120, 130, 120), (210, 190, 160), (90, 95, 110))
FLOORS = ((95, 98, 100), (120, 100, 80), (70, 70, 75), (140, 140, 135))
HAIRS = ((45, 32, 25), (25, 20, 18), (90, 60, 35), (60, 55, 50), (150, 120, 70), (170, 165, 160))
OBJECT_KINDS = ("wood", "cardboard", "tan_plastic", "wall_patch")
PLACEMENTS = ("beside", "between", "touching", "border")
MOTIONS = ("reach", "rest", "chest", "face_front", "face_beside", "behind_back", "leaves")
SKELETONS = ("ok", "noisy", "lost_start", "lost_mid", "swapped", "elbow", "frozen")
NEUTRAL = np.array([120.0, 122.0, 128.0])
LABEL_STRIDE = 2


def _rgb(c: tuple[int, int, int]) -> tuple[float, float, float]:
    return float(c[0]), float(c[1]), float(c[2])


def _bucket(x: float, edges: tuple[float, float], names: tuple[str, str, str]) -> str:
    return names[0] if x < edges[0] else names[2] if x > edges[1] else names[1]


def skin_tone(t: float, rng: np.random.Generator) -> np.ndarray:
    """A skin colour at ``t`` (0 = lightest, 1 = darkest) along the tone ramp, with a little jitter."""
    x = t * (len(SKIN_TONES) - 1)
    i = min(int(x), len(SKIN_TONES) - 2)
    f = x - i
    rgb = (1 - f) * SKIN_TONES[i] + f * SKIN_TONES[i + 1]
    return np.clip(rgb * rng.uniform(0.94, 1.06, 3), 0, 255)


def _colour(name: str, rng: np.random.Generator) -> np.ndarray:
    return np.clip(np.asarray(PALETTE[name], dtype=float) * rng.uniform(0.88, 1.12) * rng.uniform(0.95, 1.05, 3),
                   0, 255)


def _pick(rng: np.random.Generator, options: tuple[str, ...], p: tuple[float, ...] | None = None) -> str:
    return str(options[int(rng.choice(len(options), p=None if p is None else np.asarray(p) / sum(p)))])


def draw_look(rng: np.random.Generator, labelled_idx: int) -> tuple[Person, dict[str, str]]:
    """A person's random appearance, and the conditions it stands for."""
    t = float(rng.uniform(0, 1))
    skin = skin_tone(t, rng)
    shirt_name = _pick(rng, SKIN_LIKE) if rng.random() < 0.5 else _pick(rng, OTHER_COLOURS)
    sleeves = _pick(rng, ("long", "short", "rolled"), (0.45, 0.3, 0.25))
    sleeve_rgb = None
    if rng.random() < 0.2:  # a jacket or an undershirt: sleeves of another colour
        sleeve_rgb = _colour(_pick(rng, tuple(PALETTE)), rng)
    trousers_name = _pick(rng, tuple(PALETTE))
    bald = bool(rng.random() < 0.1)
    person = Person(
        height_m=float(rng.uniform(1.55, 1.95)), skin_rgb=skin, shirt_rgb=_colour(shirt_name, rng),
        trousers_rgb=_colour(trousers_name, rng) * 0.8, hair_rgb=np.asarray(HAIRS[rng.integers(len(HAIRS))], float),
        face=face_bank()[rng.integers(len(face_bank()))], sleeves=sleeves, sleeve_rgb=sleeve_rgb,
        hand=_pick(rng, ("fist", "open")), hand_scale=float(rng.uniform(0.9, 1.15)),
        palm_roll_rad=float(rng.uniform(-math.pi, math.pi)), folds=float(rng.uniform(0.0, 0.35)), bald=bald,
        labelled=True)
    cond = {
        "skin_tone": _bucket(t, (0.34, 0.67), ("light", "medium", "dark")),
        "shirt": "skin_like" if shirt_name in SKIN_LIKE else "other",
        "shirt_colour": shirt_name,
        "sleeves": sleeves,
        "hand_shape": person.hand,
        "trousers": "skin_like" if trousers_name in SKIN_LIKE else "other",
    }
    return person, cond


@dataclass
class Body:
    """One person in an episode: look, where they stand and face, pose, and what the hands do."""

    person: Person
    idx: int
    base: np.ndarray  # feet centre on the floor (world)
    yaw_rad: float
    lean_rad: float
    crouch: float
    motion: str  # the active hand's motion
    active: str  # "left" | "right": the hand that moves
    other_motion: str
    period_s: float
    phase_s: float
    reach_frac: float
    face_side: float  # +1 / -1: beside the face on the person's left / right
    wave: bool = False
    leave_side: float = 1.0  # "leaves": walks out of view to this side (+1: the person's left) and back

    def position(self, t: float) -> np.ndarray:
        """Where the person stands at ``t``: ``base``, or, when leaving, out of view for a while."""
        if self.motion != "leaves":
            return self.base
        c = (t + self.phase_s) % (2 * self.period_s)
        a = rise_hold_fall(c, 0.15 * self.period_s, 0.55 * self.period_s, 0.6 * self.period_s, 0.55 * self.period_s)
        return self.base + self.basis() @ np.array([self.leave_side * 2.8 * a, 0.0, 0.0])

    def basis(self) -> np.ndarray:
        """Columns: the person's left, back and up (world); the person faces -back."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])

    def upper_rot(self) -> np.ndarray:
        c, s = math.cos(self.lean_rad), math.sin(self.lean_rad)
        return self.basis() @ np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])

    def skeleton(self, t: float, robot_w: np.ndarray) -> np.ndarray:
        """Joints (15,3) in the world at time ``t``."""
        p, s, h = self.person, self.person.scale, self.person.height_m
        B, R = self.basis(), self.upper_rot()
        base = self.position(t)
        drop = self.crouch * 0.22 * h
        hip_c = np.array([0.0, 0.0, 0.53 * h - drop])
        local = np.zeros((15, 3))
        upper = {"head": [0, 0, h - 0.115 * s], "neck": [0, 0, h - 0.23 * s], "torso": [0, 0, h - 0.50 * s]}
        for side, sx in (("left", 1.0), ("right", -1.0)):
            upper[f"{side}_shoulder"] = [sx * 0.19 * s, 0, h - 0.29 * s]
            local[J[f"{side}_hip"]] = [sx * 0.10 * s, 0, 0.53 * h - drop]
            local[J[f"{side}_knee"]] = [sx * 0.10 * s, -0.02 - 0.22 * self.crouch, 0.29 * h - 0.08 * self.crouch * h]
            local[J[f"{side}_foot"]] = [sx * 0.11 * s, -0.05, 0.06]
        jt = np.zeros((15, 3))
        for name, off in upper.items():
            rel = np.asarray(off, float) - np.array([0.0, 0.0, 0.53 * h])
            jt[J[name]] = base + B @ hip_c + R @ rel
        for name in ("left_hip", "left_knee", "left_foot", "right_hip", "right_knee", "right_foot"):
            jt[J[name]] = base + B @ local[J[name]]
        l1, l2 = p.arm
        for side, sx in (("left", 1.0), ("right", -1.0)):
            sh = jt[J[f"{side}_shoulder"]]
            rest = sh + B @ (np.array([sx * 0.07, -0.12, -0.49]) * s) + B @ [0, 0, 0.01 * math.sin(2 * t + sx)]
            motion = self.motion if side == self.active or self.motion == "behind_back" else self.other_motion
            target, bend = self._target(motion, side, sx, t, sh, rest, jt, robot_w, B, R)
            elbow, hand = two_link_elbow(sh, target, l1, l2, B @ bend)
            jt[J[f"{side}_elbow"]], jt[J[f"{side}_hand"]] = elbow, hand
        return jt

    def _target(self, motion: str, side: str, sx: float, t: float, sh: np.ndarray, rest: np.ndarray,
                jt: np.ndarray, robot_w: np.ndarray, B: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = self.person.scale
        l1, l2 = self.person.arm
        c = (t + self.phase_s) % self.period_s
        a = rise_hold_fall(c, 0.1 * self.period_s, 0.3 * self.period_s, 0.3 * self.period_s, 0.25 * self.period_s)
        out_bend = np.array([sx * 0.5, 0.3, -1.0])
        if motion in ("rest", "leaves"):
            return rest, out_bend
        if motion == "behind_back":  # both hands go behind the back and stay there most of the time
            a = rise_hold_fall(c, 0.05 * self.period_s, 0.15 * self.period_s, 0.6 * self.period_s,
                               0.15 * self.period_s)
            goal = jt[J["torso"]] + R @ np.array([sx * 0.02, 0.11 * s + 0.07, -0.16 * s])
            return rest + a * (goal - rest), np.array([sx * 0.8, 0.6, -1.0])
        if motion == "reach":
            if self.wave:
                goal = sh + R @ (np.array([sx * 0.25 + 0.1 * math.sin(2 * math.pi * t / 1.3), -0.15, 0.35]) * s)
            else:
                to = robot_w - sh
                goal = sh + self.reach_frac * (l1 + l2) * to / np.linalg.norm(to)
            return rest + a * (goal - rest), out_bend
        if motion == "chest":
            goal = jt[J["torso"]] + R @ (np.array([-sx * 0.05, -(0.11 * s + 0.045), 0.10 * s]))
            return rest + max(a, 0.0) * (goal - rest), np.array([sx * 0.8, 0.2, -1.0])
        head = jt[J["head"]]
        if motion == "face_front":
            goal = head + R @ np.array([0.0, -0.23 * s, -0.04 * s])
            return rest + a * (goal - rest), np.array([sx * 0.1, -0.6, -1.0])
        # beside the face, on either side (across the body when it is the other side)
        goal = head + R @ np.array([self.face_side * 0.2 * s, -0.07 * s, -0.02])
        bend = np.array([sx * 0.6, -0.3, -1.0]) if self.face_side == sx else np.array([sx * 0.1, -0.6, -1.0])
        return rest + a * (goal - rest), bend

    def prims(self, jt: np.ndarray) -> list[Prim]:
        R = self.upper_rot()
        return body_prims(self.person, jt, self.idx, R, R)


@dataclass
class Truth:
    """What a frame shows, for the scorer: labelled 3D points (camera frame, ``CLASSES``), the
    followed person's two hands (NaN where not visible) and how many pixels of them are visible."""

    points: np.ndarray  # (M,3) float32
    classes: np.ndarray  # (M,) int8
    hands: np.ndarray  # (2,3): left, right palm centres
    hand_px: int


@dataclass
class Thing:
    kind: str
    placement: str
    prims: list[Prim] = field(default_factory=list)


class Episode:
    """One random episode: ``render(i)`` gives frame i (at ``fps``) and its labelled points.

    ``conditions`` names what was drawn (for the per-condition figures); ``robot_c`` is where the
    robot is in this camera's optical frame (the episode's ``robot.position_m``).
    """

    def __init__(self, seed: int, index: int, resolution: str = "vga", fps: float = 30.0,
                 focal_scale: float = 1.0, noise_scale: float = 1.0, joined_limbs: bool = False):
        """``focal_scale``: the camera's focal length times this (``render.Renderer``): the same scene,
        drawn (framed, objects cut by the border) for the default lens, seen through another.
        ``noise_scale``: the sensor's depth and colour noise times this (0: a noise-free sensor, as
        another renderer would give), the scene the same. ``joined_limbs``: the arms' parts joined as a
        mesh renders them, at the wrist and the elbow (``scenes.Person.joined_limbs``), the scene
        otherwise the same."""
        self.seed, self.index, self.fps = seed, index, fps
        rng = np.random.default_rng([seed, index, 1201])
        self.rng = rng
        self.conditions: dict[str, str] = {}
        kinds = self._draw_things_kinds(rng)
        wall_patch = "wall_patch" in kinds
        wall_y = float(rng.uniform(2.8, 3.4) if wall_patch else rng.uniform(3.0, 5.0))
        distance = float(rng.uniform(0.9, min(2.6, wall_y - 0.6)))
        height = float(rng.uniform(1.1, 2.1))
        # The camera is aimed at the person's chest (as someone setting up a hand-over cell would), give
        # or take: the person may still be cut by the image border.
        tilt = math.degrees(math.atan2(height - 1.2, distance)) + float(rng.normal(0, 6))
        room = Room(
            camera_height_m=height, camera_tilt_deg=float(np.clip(tilt, -5.0, 45.0)),
            camera_roll_deg=float(rng.uniform(-3.0, 3.0)), wall_y_m=wall_y,
            wall_rgb=_rgb(WALLS[rng.integers(len(WALLS))]), floor_rgb=_rgb(FLOORS[rng.integers(len(FLOORS))]),
            light_dir=(float(rng.uniform(-0.6, 0.6)), float(rng.uniform(-0.8, -0.2)), -1.0),
            depth_noise=noise_scale * float(rng.uniform(0.7, 1.6)),
            colour_noise=noise_scale * float(rng.uniform(2.0, 5.0)))
        self.renderer = Renderer(resolution, seed * 1009 + index, room)
        self.K = self.renderer.K
        self._min_px = MIN_VISIBLE_PX_VGA * (self.renderer.width / 640) ** 2
        self.conditions["camera_height"] = _bucket(room.camera_height_m, (1.4, 1.8), ("low", "mid", "high"))
        self.conditions["tilt"] = _bucket(room.camera_tilt_deg, (14.0, 24.0), ("shallow", "medium", "steep"))
        brightness, warm = float(rng.uniform(0.45, 1.3)), float(rng.uniform(-0.25, 0.25))
        self.gains = brightness * np.array([1.0 + warm, 1.0 + 0.1 * warm * rng.uniform(-1, 1), 1.0 - warm])
        self.conditions["brightness"] = _bucket(brightness, (0.7, 1.05), ("dim", "normal", "bright"))
        self.conditions["colour_temperature"] = _bucket(-warm, (-0.08, 0.08), ("warm", "neutral", "cool"))

        self.primary, look = self._draw_primary(rng, distance)
        self.conditions.update(look)
        self.robot_w = self._draw_robot(rng)
        self.robot_c = tuple(float(v) for v in self.renderer.to_camera(self.robot_w))
        self._face_robot(self.primary, rng, 0.6)
        self.primary.active = self._robot_side(self.primary)
        self.skeleton_mode = _pick(rng, SKELETONS, (0.3, 0.12, 0.12, 0.12, 0.12, 0.11, 0.11))
        self.conditions["skeleton"] = self.skeleton_mode
        self._skel_rng_key = zlib.crc32(f"{seed}:{index}".encode())
        self._lost_at_s = float(rng.uniform(0.8, 2.0))
        self._stretch = (float(rng.uniform(1.5, 3.0)), float(rng.uniform(0.3, 0.7)))  # period, duty
        self._noise_m = 0.006 if self.skeleton_mode != "noisy" else float(rng.uniform(0.02, 0.04))
        self._frozen: np.ndarray | None = None

        self.others: list[Body] = []
        if rng.random() < 0.35:
            other = self._draw_other(rng)
            if other is not None:
                self.others.append(other)
        self.conditions["second_person"] = "present" if self.others else "none"
        self.things = [self._draw_thing(rng, k) for k in kinds]
        self.conditions["objects"] = str(len(self.things))
        self.conditions["object"] = ",".join(sorted({t.kind for t in self.things})) or "none"
        self.conditions["placement"] = ",".join(sorted({t.placement for t in self.things})) or "none"
        if joined_limbs:  # drawn as before (the same random draws), rendered with joined limbs
            for b in (self.primary, *self.others):
                b.person = dataclasses.replace(b.person, joined_limbs=True)
        if focal_scale != 1.0:  # drawn for the default lens above; rendered through this one
            self.renderer = Renderer(resolution, seed * 1009 + index, room, focal_scale=focal_scale)
            self.K = self.renderer.K

    # -- drawing ------------------------------------------------------------------------------

    @staticmethod
    def _draw_things_kinds(rng: np.random.Generator) -> list[str]:
        n = int(rng.choice(3, p=[0.35, 0.45, 0.2]))
        return [_pick(rng, OBJECT_KINDS, (0.3, 0.3, 0.25, 0.15)) for _ in range(n)]

    def _in_view(self, p_w: np.ndarray, margin_px: float = 0.0) -> bool:
        c = self.renderer.to_camera(p_w)
        if c[2] < 0.6:
            return False
        u, v = self.renderer.project(c)
        return bool(-margin_px <= u < self.renderer.width + margin_px and -margin_px <= v < self.renderer.height
                    + margin_px)

    def _draw_primary(self, rng: np.random.Generator, distance: float) -> tuple[Body, dict[str, str]]:
        person, look = draw_look(rng, 0)
        pose = _pick(rng, ("standing", "leaning", "crouching"), (0.5, 0.3, 0.2))
        motion = _pick(rng, MOTIONS, (0.34, 0.12, 0.12, 0.12, 0.12, 0.09, 0.09))
        look.update(pose=pose, motion=motion)
        lean = math.radians(rng.uniform(15, 35)) if pose == "leaning" else 0.0
        crouch = float(rng.uniform(0.4, 1.0)) if pose == "crouching" else 0.0
        lean += crouch * math.radians(15)
        body = None
        for _ in range(30):
            x = float(rng.uniform(-0.45, 0.45)) * distance * 0.6
            body = Body(person, 0, np.array([x, distance, 0.0]), 0.0, lean, crouch, motion, "left",
                        _pick(rng, ("rest", "rest", "chest", "reach")), float(rng.uniform(2.2, 3.6)),
                        float(rng.uniform(0, 3.6)), float(rng.uniform(0.6, 0.9)), float(rng.choice([-1.0, 1.0])),
                        leave_side=-1.0 if x > 0 else 1.0)
            if motion == "leaves":  # out of view (and back) within an episode of a few seconds
                body.period_s, body.phase_s = float(rng.uniform(1.3, 1.8)), 0.0
            jt = body.skeleton(0.0, np.array([0.0, 0.6, 1.0]))
            if self._in_view(jt[J["torso"]]) and (self._in_view(jt[J["head"]], 20) or rng.random() < 0.1):
                break
        assert body is not None
        look["distance"] = _bucket(distance, (1.4, 2.0), ("near", "mid", "far"))
        return body, look

    def _draw_robot(self, rng: np.random.Generator) -> np.ndarray:
        b = self.primary.base
        side = float(rng.choice([-1.0, 1.0]))
        return np.array([b[0] + side * rng.uniform(0.25, 0.7), float(rng.uniform(0.3, 0.7)) * b[1],
                         float(rng.uniform(0.8, 1.4))])

    def _face_robot(self, body: Body, rng: np.random.Generator, w: float) -> None:
        def yaw_to(p: np.ndarray) -> float:
            d = p[:2] - body.base[:2]
            return math.atan2(-d[0], -d[1])

        yaw = w * yaw_to(self.robot_w) + (1 - w) * yaw_to(np.array([0.0, 0.0])) + rng.normal(0, math.radians(8))
        body.yaw_rad = float(np.clip(yaw, -math.radians(50), math.radians(50)))

    def _robot_side(self, body: Body) -> str:
        jt = body.skeleton(0.0, self.robot_w)
        dl = np.linalg.norm(jt[J["left_shoulder"]] - self.robot_w)
        dr = np.linalg.norm(jt[J["right_shoulder"]] - self.robot_w)
        return "left" if dl <= dr else "right"

    def _draw_other(self, rng: np.random.Generator) -> Body | None:
        person, _ = draw_look(rng, 1)
        prim_torso = self.primary.skeleton(0.0, self.robot_w)[J["torso"]]
        d0 = float(np.linalg.norm(prim_torso - self.robot_w))
        wall = self.renderer.room.wall_y_m
        for _ in range(40):
            base = self.primary.base + np.array([rng.uniform(-1.5, 1.5), rng.uniform(-0.3, 1.6), 0.0])
            if base[1] < 0.9 or base[1] > wall - 0.5 or np.linalg.norm(base[:2] - self.primary.base[:2]) < 0.65:
                continue
            body = Body(person, 1, base, 0.0, 0.0, 0.0, _pick(rng, ("reach", "rest", "chest")),
                        _pick(rng, ("left", "right")), "rest", float(rng.uniform(1.5, 3.0)), float(rng.uniform(0, 3)),
                        float(rng.uniform(0.5, 0.9)), 1.0, wave=bool(rng.random() < 0.5))
            body.yaw_rad = float(rng.uniform(-0.6, 0.6))
            torso = body.skeleton(0.0, self.robot_w)[J["torso"]]
            if np.linalg.norm(torso - self.robot_w) >= d0 + 0.4:
                return body
        return None

    def _pedestal(self, centre: np.ndarray, half: np.ndarray) -> Prim | None:
        bottom = centre[2] - half[2]
        if bottom < 0.05:
            return None
        w = min(0.8 * min(half[0], half[1]), 0.12)
        return box(np.array([centre[0], centre[1], bottom / 2]), np.array([w, w, bottom / 2]), NEUTRAL)

    def _draw_thing(self, rng: np.random.Generator, kind: str) -> Thing:
        skin = self.primary.person.skin_rgb
        rot = None
        yaw = float(rng.uniform(-0.8, 0.8))
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        round_ = False
        if kind == "wood":
            half = rng.uniform(0.05, 0.3, 3)
            colour = DISTRACTOR_COLOURS["wood"] * rng.uniform(0.8, 1.15) * rng.uniform(0.95, 1.05, 3)
        elif kind == "cardboard":
            half = rng.uniform(0.08, 0.3, 3)
            if rng.random() < 0.5:
                half[int(rng.integers(3))] = 0.006  # a sheet
            colour = DISTRACTOR_COLOURS["cardboard"] * rng.uniform(0.85, 1.1) * rng.uniform(0.95, 1.05, 3)
        elif kind == "tan_plastic":
            round_ = bool(rng.random() < 0.5)
            half = rng.uniform(0.04, 0.10, 3) if round_ else rng.uniform(0.04, 0.12, 3)
            base = skin if rng.random() < 0.3 else DISTRACTOR_COLOURS["tan"]
            colour = base * rng.uniform(0.9, 1.1) * rng.uniform(0.96, 1.04, 3)
        else:
            half = np.array([rng.uniform(0.1, 0.5), 0.004, rng.uniform(0.1, 0.4)])
            colour = skin * rng.uniform(0.85, 1.1) * rng.uniform(0.95, 1.05, 3)
            wall = self.renderer.room.wall_y_m
            centre = np.array([self.primary.base[0] + rng.uniform(-1.2, 1.2), wall - 0.005,
                               float(rng.uniform(0.4, 1.8))])
            return Thing(kind, "wall", [box(centre, half, np.clip(colour, 0, 255), "object")])
        colour = np.clip(colour, 0, 255)
        placement = _pick(rng, PLACEMENTS)
        jt = self.primary.skeleton(0.0, self.robot_w)
        torso = jt[J["torso"]]
        B = self.primary.basis()
        if placement == "beside":
            side = float(rng.choice([-1.0, 1.0]))
            centre = self.primary.base + B @ np.array([side * rng.uniform(0.45, 1.0), rng.uniform(-0.4, 0.4), 0.0])
            centre[2] = half[2] if rng.random() < 0.4 else float(rng.uniform(0.6, 1.0))
        elif placement == "between":
            u = float(rng.uniform(0.35, 0.75))
            centre = torso + u * (self.robot_w - torso)
            lateral = np.cross(self.robot_w - torso, [0.0, 0.0, 1.0])
            lateral /= max(np.linalg.norm(lateral), 1e-6)
            centre = centre + lateral * rng.uniform(0.1, 0.3) * rng.choice([-1.0, 1.0])
            centre[2] = float(np.clip(centre[2] + rng.uniform(-0.3, 0.1), 0.5, 1.4))
        elif placement == "touching":
            side = float(rng.choice([-1.0, 1.0]))
            s = self.primary.person.scale
            if rng.random() < 0.5:  # against the side of the body
                centre = torso + B @ np.array([side * (0.17 * s + half[0] * 0.9), 0.0, rng.uniform(-0.35, 0.0)])
                rot = B
            else:  # in front of the legs
                centre = self.primary.base + B @ np.array([0.0, -(0.1 + half[1] * 0.95), 0.0])
                centre[2] = float(rng.uniform(half[2], 0.8))
                rot = B
        else:  # cut by the image border
            r = self.renderer
            z = float(rng.uniform(0.9, 2.4))
            edge = _pick(rng, ("left", "right", "bottom"))
            hx_px = r.K[0, 0] * float(half.max()) / z
            cut = float(rng.uniform(0.2, 0.7)) * hx_px
            if edge == "left":
                u, v = -hx_px + 2 * cut, float(rng.uniform(0.3, 0.95)) * r.height
            elif edge == "right":
                u, v = r.width + hx_px - 2 * cut, float(rng.uniform(0.3, 0.95)) * r.height
            else:
                u, v = float(rng.uniform(0.05, 0.95)) * r.width, r.height + hx_px - 2 * cut
            p_c = np.array([(u - r.K[0, 2]) * z / r.K[0, 0], (v - r.K[1, 2]) * z / r.K[1, 1], z])
            centre = r.to_world(p_c)
            centre[2] = max(centre[2], float(half[2]))
        prims: list[Prim] = []
        texture = _wood if kind == "wood" else None
        if round_:
            prims.append(ellipsoid(centre, rot, half, colour, "object"))
        else:
            prims.append(box(centre, half, colour, "object", rot=rot, texture=texture))
        if placement != "touching":
            ped = self._pedestal(centre, half)
            if ped is not None:
                prims.append(ped)
        return Thing(kind, placement, prims)

    # -- frames -------------------------------------------------------------------------------

    def tracker(self, t: float, true_c: np.ndarray, index: int) -> np.ndarray:
        """What the body tracker reports for the followed person (camera frame)."""
        rng = np.random.default_rng([self._skel_rng_key, index])
        out = true_c + rng.normal(0, self._noise_m, true_c.shape)
        mode = self.skeleton_mode
        period, duty = self._stretch
        on = (t % period) >= (1 - duty) * period
        arm = [J[f"{self.primary.active}_{j}"] for j in ("shoulder", "elbow", "hand")]
        if mode == "lost_start" or (mode == "lost_mid" and t >= self._lost_at_s):
            out[:] = np.nan
        elif mode == "swapped" and on:
            left = [J[f"left_{j}"] for j in ("shoulder", "elbow", "hand")]
            right = [J[f"right_{j}"] for j in ("shoulder", "elbow", "hand")]
            out[left + right] = out[right + left]
        elif mode == "elbow" and on:
            out[arm[2]] = out[arm[1]]
        elif mode == "frozen":
            if on:
                if self._frozen is None:
                    self._frozen = out[arm].copy()
                out[arm] = self._frozen
            else:
                self._frozen = None
        return out

    def render(self, index: int) -> tuple[Frame, Truth]:
        """Frame ``index`` and what is in it (labelled points, both hands)."""
        t = index / self.fps
        r = self.renderer
        jt = self.primary.skeleton(t, self.robot_w)
        prims = self.primary.prims(jt)
        heads = [jt[J["head"]]]
        for o in self.others:
            ojt = o.skeleton(t, self.robot_w)
            prims += o.prims(ojt)
            heads.append(ojt[J["head"]])
        for th in self.things:
            prims += th.prims
        res = r.render(prims)
        res.rgb = res.rgb * self.gains
        rgb, depth = r.sensor(res, index)

        cls = np.full(len(prims) + 1, -1, dtype=np.int8)  # index 0: background
        tags = []
        for i, p in enumerate(prims):
            kind, _, rest = p.tag.partition(":")
            idx = rest.split(":")[0] if rest else ""
            tags.append(p.tag)
            if kind == "hand":
                cls[i + 1] = HAND if idx == "0" else OTHER
            elif kind in ("head", "neck"):
                cls[i + 1] = FACE
            elif kind == "body":
                cls[i + 1] = BODY if idx == "0" else OTHER
            elif kind == "object":
                cls[i + 1] = OBJECT
        counts = res.counts
        seen: dict[str, int] = {}
        for tag, n in zip(tags, counts, strict=True):
            if tag:
                seen[tag] = seen.get(tag, 0) + int(n)
        jt_c = r.to_camera(jt)
        robot_c = np.asarray(self.robot_c)
        both = np.array([jt_c[J[f"{side}_hand"]] if seen.get(f"hand:0:{side}", 0) >= self._min_px else
                         np.full(3, np.nan) for side in ("left", "right")])
        hands = [h for h in both if np.isfinite(h).all()]
        hand_gt = min(hands, key=lambda h: float(np.linalg.norm(h - robot_c))) if hands else np.full(3, np.nan)
        any_px = seen.get("hand:0:left", 0) + seen.get("hand:0:right", 0)
        face_gt = jt_c[J["head"]] if seen.get("head:0", 0) >= self._min_px else np.full(3, np.nan)

        ids = res.ids[::LABEL_STRIDE, ::LABEL_STRIDE]
        c = cls[ids.astype(np.int64) + 1]
        keep = c >= 0
        z = res.z_m[::LABEL_STRIDE, ::LABEL_STRIDE][keep]
        pts = (r.rays[::LABEL_STRIDE, ::LABEL_STRIDE][keep] * z[:, None]).astype(np.float32)

        skeleton = self.tracker(t, jt_c, index).astype(np.float32)
        frame = Frame(seq=index, stamp_s=t, rgb=rgb, depth_mm=depth, K=self.K.copy(), skeleton_m=skeleton,
                      hand_gt_m=np.asarray(hand_gt, np.float32), face_gt_m=np.asarray(face_gt, np.float32),
                      faces_gt_m=np.asarray([r.to_camera(h) for h in heads], np.float32))
        return frame, Truth(pts, c[keep], both, any_px)
