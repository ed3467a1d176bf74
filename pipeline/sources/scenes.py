"""The scenario library: the failure modes the original authors met, each with exact ground truth.

A scene is a room, one or two people and maybe some objects, rendered by ``render.Renderer``.
Each scenario chooses how the followed person moves (world frame: x right, y ahead, z up, metres),
what the body tracker reports (the failures: lost, swapped arms, elbow as hand, frozen joints),
what else is in view, and how the light changes. Everything is drawn from the seed.

Ground truth per frame: ``hand_gt``, the palm centre of the followed person's visible hand nearest
the robot (NaN when no hand is visible), ``face_gt``, the followed person's head centre (NaN when
not visible), and ``faces_gt``, every person's head centre.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from dataclasses import dataclass

import numpy as np

from pipeline.config import JOINT_NAMES
from pipeline.geometry import quat_to_matrix
from pipeline.messages import Frame
from pipeline.sources.faces import face_bank, face_texture
from pipeline.sources.render import CAMERA_HEIGHT_M, Prim, Renderer, Texture, box, ellipsoid, frame_along, limb

J = {name: i for i, name in enumerate(JOINT_NAMES)}
ARM = {side: [J[f"{side}_shoulder"], J[f"{side}_elbow"], J[f"{side}_hand"]] for side in ("left", "right")}
CYCLE_S = 5.0
MIN_VISIBLE_PX_VGA = 40

SKIN_TONES = np.array(
    [[236, 196, 168], [224, 172, 140], [198, 145, 110], [170, 115, 80], [141, 90, 60], [105, 68, 45]], dtype=float
)
SHIRTS = np.array([[40, 70, 140], [30, 110, 70], [90, 90, 100], [60, 60, 160], [20, 20, 30], [120, 30, 40]],
                  dtype=float)
HAIR = np.array([[45, 32, 25], [25, 20, 18], [90, 60, 35], [60, 55, 50]], dtype=float)

SCENARIOS = ("handover", "under_car", "arm_swap", "elbow_as_hand", "frozen_joint", "hand_near_face",
             "skin_distractor", "lighting_drift", "fast_motion", "hand_leaves", "two_people")
# Scenes for several cameras on one world (``source.shared_world``): scored by ``handtrack eval
# --multicam`` against the union of the cameras' views, not in the single-camera table.
MULTI_CAMERA_SCENARIOS = ("arm_handover",)
ALL_SCENARIOS = SCENARIOS + MULTI_CAMERA_SCENARIOS


def smoothstep(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3 - 2 * x)


def rise_hold_fall(c: float, start: float, rise: float, hold: float, fall: float) -> float:
    """0 until ``start``, eased up to 1 over ``rise``, 1 for ``hold``, eased back over ``fall``."""
    if c < start:
        return 0.0
    if c < start + rise:
        return smoothstep((c - start) / rise)
    if c < start + rise + hold:
        return 1.0
    return 1.0 - smoothstep((c - start - rise - hold) / fall)


def two_link_elbow(s: np.ndarray, h: np.ndarray, l1: float, l2: float,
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


@dataclass(frozen=True, eq=False)
class Person:
    """A person's appearance and size, drawn from a seed.

    The fields after ``face`` are the random suite's (``episodes``): sleeve length and colour, hand
    shape, folds in the clothing, a bald head. Their defaults are the named scenarios' look.
    """

    height_m: float
    skin_rgb: np.ndarray
    shirt_rgb: np.ndarray
    trousers_rgb: np.ndarray
    hair_rgb: np.ndarray
    face: np.ndarray
    sleeves: str = "long"  # long | short | rolled (bare forearm)
    sleeve_rgb: np.ndarray | None = None  # None: the shirt's
    hand: str = "fist"  # fist: one ellipsoid; open: palm and fingers
    hand_scale: float = 1.0
    palm_roll_rad: float = 0.0
    folds: float = 0.0  # depth of the shading folds in the clothes (0: none)
    bald: bool = False
    # The arm's parts joined as a mesh renders a limb: the forearm runs on into the hand, and each
    # segment into the next at the elbow (and the sleeve's cut or cuff), where the suite's ellipsoids
    # taper to a waist with background between (the suite's ``--sensor joined``).
    joined_limbs: bool = False
    labelled: bool = False  # tag every body part as body:<idx> (the random suite scores what was hit)

    @staticmethod
    def draw(rng: np.random.Generator) -> Person:
        bank = face_bank()
        return Person(
            height_m=float(rng.uniform(1.60, 1.90)),
            skin_rgb=SKIN_TONES[rng.integers(len(SKIN_TONES))] * rng.uniform(0.95, 1.05, 3),
            shirt_rgb=SHIRTS[rng.integers(len(SHIRTS))] * rng.uniform(0.9, 1.1),
            trousers_rgb=np.array([35.0, 35.0, 45.0]) * rng.uniform(0.8, 1.3),
            hair_rgb=HAIR[rng.integers(len(HAIR))],
            face=bank[rng.integers(len(bank))],
        )

    @property
    def scale(self) -> float:
        return self.height_m / 1.75

    @property
    def arm(self) -> tuple[float, float]:
        return 0.30 * self.scale, 0.28 * self.scale


def folds_texture(depth: float, phase: float = 0.0) -> Texture:
    """Clothing folds: bands of shade along the garment, up to ``depth`` darker."""

    def texture(local: np.ndarray, colour: np.ndarray) -> np.ndarray:
        wave = 0.5 + 0.5 * np.sin(local[:, 2] * 9.0 + 2.5 * np.sin(local[:, 0] * 5.0 + phase) + phase)
        return colour * (1.0 - depth * wave**2)[:, None]

    return texture


# With ``Person.joined_limbs`` the forearm runs on to JOINED_WRIST_M short of the hand centre (its
# tapered end inside the hand: a fist's half-length along the forearm is 5 cm, an open palm's 5.2 cm),
# a wrist about 3 cm thick instead of a waist; and every arm segment runs on JOINED_OVERLAP_M past the
# joint it shares with the next (the elbow, the sleeve's cut or cuff), an elbow about 7 cm thick
# instead of 3.
JOINED_WRIST_M = 0.025
JOINED_OVERLAP_M = 0.04


def _arm_prims(p: Person, sh: np.ndarray, el: np.ndarray, ha: np.ndarray, idx: int, side: str,
               body: str) -> list[Prim]:
    """Upper arm, forearm (sleeved, or bare skin below the sleeve) and the hand."""
    s = p.scale
    fore = (ha - el) / np.linalg.norm(ha - el)
    wrist = ha - (JOINED_WRIST_M if p.joined_limbs else 0.065) * s * fore
    sleeve = p.shirt_rgb if p.sleeve_rgb is None else p.sleeve_rgb
    tex = folds_texture(p.folds, 1.7 if side == "left" else 0.4) if p.folds > 0 else None
    over = JOINED_OVERLAP_M * s if p.joined_limbs else 0.0

    def segment(a: np.ndarray, b: np.ndarray, radius: float, colour: np.ndarray) -> Prim:
        """A limb segment, run on past the joints it shares (not past the shoulder or the wrist)."""
        d = (b - a) / np.linalg.norm(b - a)
        return limb(a if a is sh else a - over * d, b if b is wrist else b + over * d, radius, colour, body)

    if p.sleeves == "short":
        cut = sh + 0.45 * (el - sh)
        prims = [segment(sh, cut, 0.052 * s, sleeve), segment(cut, el, 0.042 * s, p.skin_rgb),
                 segment(el, wrist, 0.036 * s, p.skin_rgb)]
    elif p.sleeves == "rolled":
        cuff = el + 0.3 * (wrist - el)
        prims = [segment(sh, el, 0.05 * s, sleeve), segment(el, cuff, 0.045 * s, sleeve),
                 segment(cuff, wrist, 0.036 * s, p.skin_rgb)]
    else:
        prims = [segment(sh, el, 0.05 * s, sleeve), segment(el, wrist, 0.042 * s, sleeve)]
    if tex is not None:
        prims = [dataclasses.replace(q, texture=tex) if q.colour is sleeve else q for q in prims]
    tag = f"hand:{idx}:{side}"
    hs = s * p.hand_scale
    if p.hand == "open":
        c, sn = math.cos(p.palm_roll_rad), math.sin(p.palm_roll_rad)
        rot = frame_along(fore, np.array([c, 0.0, sn]))
        prims += [ellipsoid(ha, rot, np.array([0.043, 0.017, 0.052]) * hs, p.skin_rgb, tag),
                  ellipsoid(ha + 0.085 * hs * fore, rot, np.array([0.039, 0.012, 0.045]) * hs, p.skin_rgb, tag)]
    else:
        prims.append(ellipsoid(ha, frame_along(fore), np.array([0.042, 0.035, 0.05]) * hs, p.skin_rgb, tag))
    return prims


def body_prims(p: Person, jt: np.ndarray, idx: int, head_rot: np.ndarray, torso_rot: np.ndarray) -> list[Prim]:
    """Ellipsoids for a body with joints ``jt`` (world); tags name the hands and head of person ``idx``
    (and, for labelled people, every other part as ``body:idx``)."""
    s = p.scale
    skin, shirt, trousers = p.skin_rgb, p.shirt_rgb, p.trousers_rgb
    head_texture = face_texture(p.face, skin, skin * 0.97 if p.bald else p.hair_rgb)
    up = jt[J["neck"]] - jt[J["torso"]]
    up /= np.linalg.norm(up)
    body = f"body:{idx}" if p.labelled else ""
    prims = [
        ellipsoid(jt[J["head"]], head_rot, np.array([0.078, 0.092, 0.112]) * s, skin, f"head:{idx}", head_texture),
        limb(jt[J["neck"]] - 0.03 * up, jt[J["head"]] - 0.06 * s * up, 0.05 * s, skin * 0.92, f"neck:{idx}"),
        ellipsoid(jt[J["torso"]] + 0.04 * s * up, torso_rot, np.array([0.17, 0.11, 0.27]) * s, shirt, body,
                  folds_texture(p.folds) if p.folds > 0 else None),
        ellipsoid((jt[J["left_hip"]] + jt[J["right_hip"]]) / 2, torso_rot, np.array([0.16, 0.10, 0.11]) * s,
                  trousers, body),
    ]
    for side in ("left", "right"):
        sh, el, ha = jt[J[f"{side}_shoulder"]], jt[J[f"{side}_elbow"]], jt[J[f"{side}_hand"]]
        prims += _arm_prims(p, sh, el, ha, idx, side, body)
        prims += [
            limb(jt[J[f"{side}_hip"]], jt[J[f"{side}_knee"]], 0.07 * s, trousers, body),
            limb(jt[J[f"{side}_knee"]], jt[J[f"{side}_foot"]], 0.055 * s, trousers, body),
        ]
    return prims


def standing_joints(p: Person, base: np.ndarray, left_hand: np.ndarray | None,
                    right_hand: np.ndarray | None) -> np.ndarray:
    """Joints (15,3) of a person standing at ``base`` facing the camera; hands at rest unless given."""
    s, h = p.scale, p.height_m
    jt = np.zeros((15, 3))
    jt[J["head"]] = base + [0, 0, h - 0.115 * s]
    jt[J["neck"]] = base + [0, 0, h - 0.23 * s]
    jt[J["torso"]] = base + [0, 0, h - 0.50 * s]
    for side, sx in (("left", 1.0), ("right", -1.0)):
        jt[J[f"{side}_shoulder"]] = base + [sx * 0.19 * s, 0, h - 0.29 * s]
        jt[J[f"{side}_hip"]] = base + [sx * 0.10 * s, 0, 0.53 * h]
        jt[J[f"{side}_knee"]] = base + [sx * 0.10 * s, -0.02, 0.29 * h]
        jt[J[f"{side}_foot"]] = base + [sx * 0.11 * s, -0.05, 0.06]
    l1, l2 = p.arm
    for side, sx, hand in (("left", 1.0, left_hand), ("right", -1.0, right_hand)):
        sh = jt[J[f"{side}_shoulder"]]
        target = sh + np.array([sx * 0.07, -0.12, -0.49]) * s if hand is None else hand
        elbow, hand_pos = two_link_elbow(sh, target, l1, l2, np.array([sx * 0.5, 0.3, -1.0]))
        jt[J[f"{side}_elbow"]], jt[J[f"{side}_hand"]] = elbow, hand_pos
    return jt


class Scenario:
    """Base scenario: a standing person reaching towards the robot, holding, withdrawing.

    Subclasses override the hooks: ``base`` (where the person stands), ``left_hand``
    (trajectory), ``tracker`` (what the body tracker reports), ``extras`` (other prims and people),
    ``light`` (colour gains) and ``blur_s`` (exposure time for motion blur).
    """

    name = "handover"
    distance_range_m = (0.9, 2.6)
    tracker_needs_sight = False  # the body tracker loses a hand this camera cannot see

    def __init__(self, rng: np.random.Generator, renderer: Renderer, robot_w: np.ndarray):
        self.rng = rng
        self.renderer = renderer
        self.robot_w = robot_w
        self.person = Person.draw(rng)
        self.distance_m = float(rng.uniform(*self.distance_range_m))
        self.lateral_m = float(rng.uniform(-0.25, 0.05))
        self.speed = float(rng.uniform(0.75, 1.35))
        self.blur_s = 0.0

    # -- hooks --------------------------------------------------------------------------------

    def base(self, t: float) -> np.ndarray:
        sway = 0.01 * math.sin(2 * math.pi * t / 3.7)
        return np.array([self.lateral_m + sway, self.distance_m, 0.0])

    def reach_phase(self, t: float) -> float:
        return rise_hold_fall((t * self.speed) % CYCLE_S, 1.0, 1.5, 1.0, 1.5)

    def reach_target(self, shoulder: np.ndarray) -> np.ndarray:
        l1, l2 = self.person.arm
        to_robot = self.robot_w - shoulder
        return shoulder + 0.85 * (l1 + l2) * to_robot / np.linalg.norm(to_robot)

    def left_hand(self, t: float, rest_jt: np.ndarray) -> np.ndarray:
        ls = rest_jt[J["left_shoulder"]]
        rest = rest_jt[J["left_hand"]]
        a = self.reach_phase(t)
        return rest + a * (self.reach_target(ls) - rest) + a * np.array([0, 0, 0.012 * math.sin(2 * math.pi * t)])

    def joints(self, t: float) -> np.ndarray:
        base = self.base(t)
        rest = standing_joints(self.person, base, None, None)
        return standing_joints(self.person, base, self.left_hand(t, rest), None)

    def prims(self, t: float, jt: np.ndarray) -> list[Prim]:
        return body_prims(self.person, jt, 0, np.eye(3), np.eye(3))

    def extras(self, t: float) -> list[Prim]:
        return []

    def other_heads(self, t: float) -> list[np.ndarray]:
        return []

    def tracker(self, t: float, true_c: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """What the body tracker reports (camera frame); default: the truth with 6 mm noise."""
        return true_c + rng.normal(0, 0.006, true_c.shape)

    def light(self, t: float) -> np.ndarray | None:
        """Per-channel colour gains (RGB), or None for steady light."""
        return None


def _periodic(t: float, period: float, start: float, end: float) -> bool:
    c = t % period
    return start <= c < end


class UnderCar(Scenario):
    """Lying on the floor under a car body: only the head and arms stick out. The tracker loses
    the person for long stretches, and is noisy when it has them."""

    name = "under_car"
    distance_range_m = (2.0, 2.6)  # nearer, the floor where the head lies is below the field of view

    def joints(self, t: float) -> np.ndarray:
        p, s = self.person, self.person.scale
        d, x0 = self.distance_m, self.lateral_m
        z0 = 0.11 * s
        jt = np.zeros((15, 3))
        jt[J["head"]] = [x0, d, z0]
        jt[J["neck"]] = [x0, d + 0.12 * s, z0 - 0.01]
        jt[J["torso"]] = [x0, d + 0.40 * s, z0]
        for side, sx in (("left", 1.0), ("right", -1.0)):
            jt[J[f"{side}_shoulder"]] = [x0 + sx * 0.19 * s, d + 0.20 * s, z0]
            jt[J[f"{side}_hip"]] = [x0 + sx * 0.10 * s, d + 0.75 * s, z0]
            jt[J[f"{side}_knee"]] = [x0 + sx * 0.10 * s, d + 1.20 * s, z0]
            jt[J[f"{side}_foot"]] = [x0 + sx * 0.11 * s, d + 1.62 * s, z0 + 0.05]
        l1, l2 = p.arm
        # Working hands: the left reaches up and out towards the robot and back, the right works
        # near the car's edge.
        ls, rs = jt[J["left_shoulder"]], jt[J["right_shoulder"]]
        a = self.reach_phase(t)
        rest = ls + np.array([0.25, -0.25, 0.12]) * s
        up = self.reach_target(ls)
        up[2] = min(up[2], ls[2] + 0.45 * s)
        lh = rest + a * (up - rest)
        rh = rs + np.array([-0.2, -0.3, 0.25 + 0.05 * math.sin(2 * math.pi * t / 1.7)]) * s
        for side, hand, bend in (("left", lh, [0.6, 0.3, 0.2]), ("right", rh, [-0.6, 0.3, 0.2])):
            el, ha = two_link_elbow(jt[J[f"{side}_shoulder"]], hand, l1, l2, np.array(bend))
            jt[J[f"{side}_elbow"]], jt[J[f"{side}_hand"]] = el, ha
        return jt

    def prims(self, t: float, jt: np.ndarray) -> list[Prim]:
        # Face up, top of the head towards the camera (right-handed: local x -> world -x).
        head_rot = np.array([[-1.0, 0, 0], [0, 0, -1.0], [0, -1.0, 0]])
        torso_rot = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # long axis along +y
        return body_prims(self.person, jt, 0, head_rot, torso_rot)

    def extras(self, t: float) -> list[Prim]:
        d, x0 = self.distance_m, self.lateral_m
        body = box(np.array([x0, d + 1.25, 0.85]), np.array([0.95, 1.05, 0.45]), np.array([150.0, 25.0, 30.0]))
        sill = box(np.array([x0, d + 0.22, 0.33]), np.array([0.95, 0.03, 0.03]), np.array([30.0, 30.0, 35.0]))
        return [body, sill]

    def tracker(self, t: float, true_c: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        if not _periodic(t, 4.0, 0.0, 1.3):
            return np.full_like(true_c, np.nan)
        return true_c + rng.normal(0, 0.02, true_c.shape)


class ArmSwap(Scenario):
    """The tracker exchanges left and right arm joints for stretches."""

    name = "arm_swap"

    def tracker(self, t: float, true_c: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        out = super().tracker(t, true_c, rng)
        if _periodic(t, 4.0, 1.0, 3.0):
            out[ARM["left"] + ARM["right"]] = out[ARM["right"] + ARM["left"]]
        return out


class ElbowAsHand(Scenario):
    """The tracker's hand joint sits on the elbow for stretches."""

    name = "elbow_as_hand"

    def tracker(self, t: float, true_c: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        out = super().tracker(t, true_c, rng)
        if _periodic(t, 4.0, 0.8, 3.4):
            out[J["left_hand"]] = out[J["left_elbow"]]
        return out


class FrozenJoint(Scenario):
    """Arm joints freeze at their last position (repeated exactly) while the real hand moves on."""

    name = "frozen_joint"

    def __init__(self, *args: object, **kw: object) -> None:
        super().__init__(*args, **kw)  # type: ignore[arg-type]
        self._frozen: np.ndarray | None = None

    def tracker(self, t: float, true_c: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        out = super().tracker(t, true_c, rng)
        c = (t * self.speed) % CYCLE_S
        if 0.9 <= c < 2.1 or 3.4 <= c < 4.6:
            if self._frozen is None:
                self._frozen = out[ARM["left"]].copy()
            out[ARM["left"]] = self._frozen
        else:
            self._frozen = None
        return out


class HandNearFace(Scenario):
    """The hand comes up in front of the face, then beside it on the far side from the robot, where
    the face is nearer to the robot than the hand."""

    name = "hand_near_face"
    distance_range_m = (1.0, 2.2)

    def left_hand(self, t: float, rest_jt: np.ndarray) -> np.ndarray:
        head = rest_jt[J["head"]]
        rest = rest_jt[J["left_hand"]]
        front = head + np.array([0.02, -0.24, -0.03])
        beside = head + np.array([-0.22, -0.08, -0.02])
        c = (t * self.speed) % CYCLE_S
        if c < 0.8:
            return rest
        if c < 1.8:
            return rest + smoothstep((c - 0.8) / 1.0) * (front - rest)
        if c < 2.6:
            return front + smoothstep((c - 1.8) / 0.8) * (beside - front)
        if c < 3.4:
            return beside
        if c < 4.2:
            return beside + smoothstep((c - 3.4) / 0.8) * (front - beside)
        return front + smoothstep((c - 4.2) / 0.8) * (rest - front)

    def joints(self, t: float) -> np.ndarray:
        base = self.base(t)
        rest = standing_joints(self.person, base, None, None)
        hand = self.left_hand(t, rest)
        jt = standing_joints(self.person, base, hand, None)
        # The left arm crosses the body: bend the elbow down and forward, not outward.
        el, ha = two_link_elbow(jt[J["left_shoulder"]], hand, *self.person.arm, np.array([0.1, -0.6, -1.0]))
        jt[J["left_elbow"]], jt[J["left_hand"]] = el, ha
        return jt


DISTRACTOR_COLOURS = {"wood": np.array([196.0, 140.0, 95.0]), "cardboard": np.array([205.0, 160.0, 118.0]),
                      "tan": np.array([215.0, 165.0, 125.0])}


def _wood(local: np.ndarray, colour: np.ndarray) -> np.ndarray:
    grain = 0.9 + 0.1 * np.sin(local[:, 0] * 40.0 + 3.0 * np.sin(local[:, 2] * 7.0))
    return colour * grain[:, None]


class SkinDistractor(Scenario):
    """Skin-coloured objects: a wooden box and a tan car part in the depth range, a cardboard sheet
    sliding in and out of it, all farther from the robot than the reaching hand or too big to be one."""

    name = "skin_distractor"

    def extras(self, t: float) -> list[Prim]:
        d, x0 = self.distance_m, self.lateral_m
        slide = 2.6 + 1.4 * (0.5 + 0.5 * math.sin(2 * math.pi * t / 6.0))  # 2.6 m .. 4.0 m
        return [
            box(np.array([x0 - 0.75, d + 0.3, 0.22]), np.array([0.22, 0.18, 0.22]), DISTRACTOR_COLOURS["wood"],
                "distractor", texture=_wood),
            box(np.array([x0 + 0.75, d + 0.5, 0.9]), np.array([0.22, 0.05, 0.08]), DISTRACTOR_COLOURS["tan"],
                "distractor"),
            box(np.array([x0 - 0.4, slide, 1.0]), np.array([0.28, 0.01, 0.22]), DISTRACTOR_COLOURS["cardboard"],
                "distractor"),
        ]


class LightingDrift(Scenario):
    """Brightness and white balance drift over the sequence (a day's light in a few seconds)."""

    name = "lighting_drift"

    def light(self, t: float) -> np.ndarray:
        ph = 2 * math.pi * t / 6.0
        brightness = 0.8 + 0.4 * math.sin(ph)  # 0.4 .. 1.2
        warm = 0.22 * math.cos(ph)  # white balance: tungsten-warm at 0 s, daylight-cool at 3 s
        return brightness * np.array([1.0 + warm, 1.0, 1.0 - warm])


class FastMotion(Scenario):
    """Quick reaches, up to 2 m/s at the hand, with motion blur."""

    name = "fast_motion"

    def __init__(self, *args: object, **kw: object) -> None:
        super().__init__(*args, **kw)  # type: ignore[arg-type]
        self.blur_s = 1.0 / 60.0

    def reach_phase(self, t: float) -> float:
        return rise_hold_fall(t % 1.2, 0.3, 0.3, 0.15, 0.3)


class HandLeaves(Scenario):
    """The person walks sideways out of view and comes back."""

    name = "hand_leaves"
    distance_range_m = (1.2, 2.2)

    def base(self, t: float) -> np.ndarray:
        c = t % 6.0
        out = 2.6
        if c < 1.5:
            x = 0.0
        elif c < 2.7:
            x = smoothstep((c - 1.5) / 1.2) * out
        elif c < 4.2:
            x = out
        elif c < 5.4:
            x = out * (1 - smoothstep((c - 4.2) / 1.2))
        else:
            x = 0.0
        return np.array([self.lateral_m + x, self.distance_m, 0.0])

    def tracker(self, t: float, true_c: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        out = super().tracker(t, true_c, rng)
        u, _ = self.renderer.project(true_c[J["torso"]])
        if not 0 <= u < self.renderer.width:
            out[:] = np.nan
        return out


class TwoPeople(Scenario):
    """A second person further away, waving: the followed person is the one nearest the robot."""

    name = "two_people"
    distance_range_m = (1.0, 1.8)

    def __init__(self, *args: object, **kw: object) -> None:
        super().__init__(*args, **kw)  # type: ignore[arg-type]
        self.other = Person.draw(self.rng)
        self.other_base = np.array([self.lateral_m - 0.75, self.distance_m + 1.3, 0.0])

    def _other_joints(self, t: float) -> np.ndarray:
        rest = standing_joints(self.other, self.other_base, None, None)
        rs = rest[J["right_shoulder"]]
        wave = rs + np.array([-0.25 + 0.1 * math.sin(2 * math.pi * t / 1.3), -0.15, 0.35]) * self.other.scale
        return standing_joints(self.other, self.other_base, None, wave)

    def extras(self, t: float) -> list[Prim]:
        return body_prims(self.other, self._other_joints(t), 1, np.eye(3), np.eye(3))

    def other_heads(self, t: float) -> list[np.ndarray]:
        return [self._other_joints(t)[J["head"]]]


ARM_GREY = np.array([172.0, 174.0, 180.0])
GRIPPER_GREY = np.array([55.0, 56.0, 62.0])
# The camera the arm hides the hand from: the default camera (world x = y = 0, CAMERA_HEIGHT_M up).
PRIMARY_EYE_W = np.array([0.0, 0.0, CAMERA_HEIGHT_M])


class ArmHandover(Scenario):
    """The robot's own arm at the hand-over: a grey pedestal and two links from beyond the
    hand-over point (``robot.position_m``), and a dark gripper that follows the person's reach
    and ends 10 cm in front of the palm on the line of sight of the primary camera (the default
    camera pose): in the last part of its approach it hides the hand from that camera, never
    from one beside the person. The body tracker of a camera loses a hand it cannot see (as a
    depth-based tracker does), so a single camera has nothing there; several cameras fuse.
    """

    name = "arm_handover"
    distance_range_m = (1.2, 1.8)
    tracker_needs_sight = True

    def __init__(self, rng: np.random.Generator, renderer: Renderer, robot_w: np.ndarray):
        super().__init__(rng, renderer, robot_w)
        away = robot_w - np.array([self.lateral_m, self.distance_m, robot_w[2]])
        away[2] = 0.0
        away /= np.linalg.norm(away)
        self.shoulder_w = robot_w + 0.32 * away + np.array([0.0, 0.0, 0.08])
        self.park_w = self.shoulder_w + np.array([0.0, 0.0, 0.22]) + 0.12 * away
        self.lag_s = float(rng.uniform(0.15, 0.35))  # the robot follows the person's reach

    def gripper(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Gripper centre and approach direction (unit, gripper -> palm) at ``t``."""
        palm = self.joints(t)[J["left_hand"]]
        to_eye = PRIMARY_EYE_W - palm
        target = palm + 0.10 * to_eye / np.linalg.norm(to_eye)
        s = self.reach_phase(max(t - self.lag_s, 0.0))
        g = self.park_w + s * (target - self.park_w)
        d = palm - g
        n = float(np.linalg.norm(d))
        return g, (d / n if n > 1e-6 else np.array([0.0, 1.0, 0.0]))

    def extras(self, t: float) -> list[Prim]:
        g, d = self.gripper(t)
        sh = self.shoulder_w
        wrist = g - 0.09 * d
        elbow, wrist = two_link_elbow(sh, wrist, 0.42, 0.42, np.array([0.0, 0.0, 1.0]))
        rot = frame_along(d, np.array([0.0, 0.0, 1.0]))
        return [
            limb(np.array([sh[0], sh[1], 0.0]), sh, 0.08, ARM_GREY * 0.9, "robot"),
            limb(sh, elbow, 0.055, ARM_GREY, "robot"),
            limb(elbow, wrist, 0.045, ARM_GREY, "robot"),
            box(g, np.array([0.07, 0.085, 0.04]), GRIPPER_GREY, "robot", rot=rot),
        ]


SCENARIO_CLASSES: dict[str, type[Scenario]] = {
    "handover": Scenario, "under_car": UnderCar, "arm_swap": ArmSwap, "elbow_as_hand": ElbowAsHand,
    "frozen_joint": FrozenJoint, "hand_near_face": HandNearFace, "skin_distractor": SkinDistractor,
    "lighting_drift": LightingDrift, "fast_motion": FastMotion, "hand_leaves": HandLeaves, "two_people": TwoPeople,
    "arm_handover": ArmHandover,
}
assert tuple(SCENARIO_CLASSES) == ALL_SCENARIOS


class SyntheticScene:
    """One scenario, rendered frame by frame: ``render(i)`` is frame i at time i / fps.

    ``robot_c`` is the robot's position in the camera optical frame (``robot.position_m``); the
    reaching hand is the person's left, on the robot's side. Deterministic for (scenario, seed);
    frames should be rendered in order (the frozen-joint tracker keeps state).
    """

    def __init__(self, scenario: str = "handover", resolution: str = "vga", seed: int = 0, fps: float = 30.0,
                 robot_c: tuple[float, float, float] = (0.5, 0.46, 0.49),
                 view: tuple[tuple[float, float, float], tuple[float, float, float, float]] | None = None):
        """``view``: the camera's pose in the world (translation, quaternion x, y, z, w), i.e.
        ``robot.base_from_camera`` when the world is the robot's base frame: cameras with the same
        scenario and seed render one world (``robot_c`` is then each camera's view of one point)."""
        if scenario not in SCENARIO_CLASSES:
            raise ValueError(f"unknown scenario {scenario!r}; one of {', '.join(ALL_SCENARIOS)}")
        self.name = scenario
        self.seed = seed
        self.fps = fps
        pose = None if view is None else (quat_to_matrix(*view[1]), np.asarray(view[0], float))
        self.renderer = Renderer(resolution, seed, pose=pose)
        self.K = self.renderer.K
        self.robot_w = self.renderer.to_world(np.asarray(robot_c, dtype=float))
        self.robot_c = np.asarray(robot_c, dtype=float)
        self.scenario = SCENARIO_CLASSES[scenario](np.random.default_rng([seed, 11]), self.renderer, self.robot_w)
        self._min_px = MIN_VISIBLE_PX_VGA * (self.renderer.width / 640) ** 2

    def joints_c(self, t: float) -> np.ndarray:
        """True joints (15,3) of the followed person in the camera frame at time ``t``."""
        return self.renderer.to_camera(self.scenario.joints(t))

    def _scene_prims(self, t: float) -> tuple[np.ndarray, list[Prim]]:
        jt = self.scenario.joints(t)
        return jt, self.scenario.prims(t, jt) + self.scenario.extras(t)

    def render(self, index: int, stamp_s: float | None = None) -> Frame:
        t = index / self.fps
        jt_w, prims = self._scene_prims(t)
        res = self.renderer.render(prims)
        if self.scenario.blur_s > 0:
            # Motion blur: average the colour over the exposure; depth stays the mid-exposure one.
            acc = res.rgb.copy()
            for dt in (-self.scenario.blur_s / 2, self.scenario.blur_s / 2):
                acc += self.renderer.render(self._scene_prims(t + dt)[1]).rgb
            res.rgb = acc / 3.0
        gains = self.scenario.light(t)
        if gains is not None:
            res.rgb = res.rgb * gains
        rgb, depth = self.renderer.sensor(res, index)

        joints_c = self.renderer.to_camera(jt_w)
        visible = res.counts
        seen = {p.tag: int(visible[i]) for i, p in enumerate(prims) if p.tag}
        self.seen = seen  # visible pixels per tag of the last frame (multi-camera ground truth)
        hands = [joints_c[J[f"{side}_hand"]] for side in ("left", "right")
                 if seen.get(f"hand:0:{side}", 0) >= self._min_px]
        hand_gt = (min(hands, key=lambda h: float(np.linalg.norm(h - self.robot_c))) if hands
                   else np.full(3, np.nan))
        face_gt = joints_c[J["head"]] if seen.get("head:0", 0) >= self._min_px else np.full(3, np.nan)
        heads = [joints_c[J["head"]]] + [self.renderer.to_camera(h) for h in self.scenario.other_heads(t)]
        rng = np.random.default_rng([self.seed, index, zlib.crc32(self.name.encode())])
        skeleton = self.scenario.tracker(t, joints_c, rng).astype(np.float32)
        if self.scenario.tracker_needs_sight:
            for side in ("left", "right"):
                if seen.get(f"hand:0:{side}", 0) < self._min_px:
                    skeleton[J[f"{side}_hand"]] = np.nan
        return Frame(
            seq=index,
            stamp_s=t if stamp_s is None else stamp_s,
            rgb=rgb,
            depth_mm=depth,
            K=self.K.copy(),
            skeleton_m=skeleton,
            hand_gt_m=np.asarray(hand_gt, dtype=np.float32),
            face_gt_m=np.asarray(face_gt, dtype=np.float32),
            faces_gt_m=np.asarray(heads, dtype=np.float32),
        )
