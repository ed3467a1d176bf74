"""The skin branch node: one frame in, ``/object`` (the followed skin hand) and its candidates out."""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, partial

import cv2
import numpy as np

from pipeline.config import JOINT_NAMES, Config, SkinConfig
from pipeline.geometry import dist, median
from pipeline.messages import Candidate, Frame, Joints, SkinResult, Vec3, vec3
from pipeline.select import FrozenJoints
from pipeline.skin.adaptive import ThresholdTuner
from pipeline.skin.attach import Bodies
from pipeline.skin.calibrate import PersonCalibrator, face_pixels, model_of
from pipeline.skin.clusters import euclidean_clusters
from pipeline.skin.colour import PersonModel, balance, person_mask, skin_mask, white_balance_gains
from pipeline.skin.depth import (
    back_project,
    covered_at,
    depth_candidates,
    hidden_at,
    in_image,
    noise_scale,
    pixels_at,
    project,
)
from pipeline.skin.face import outside_head
from pipeline.skin.facedetect import FaceBoxes
from pipeline.skin.head import HeadTracks, chroma, head_shape
from pipeline.skin.hypotheses import (
    CUT_LONG,
    OPEN_FLAT_M,
    UNLIKE_RG,
    BandGrid,
    GoesOn,
    Hypothesis,
    OpenOrFist,
    attached_points,
    beyond_locus,
    fingers_in_front,
    goes_behind,
    hypotheses,
    leads_into,
    palm_centre,
    shape_score,
    skeleton_splits,
    skin_cover,
)
from pipeline.skin.identity import HandIdentity, track_gate
from pipeline.skin.track import HandTrack, search_region

J = {n: i for i, n in enumerate(JOINT_NAMES)}
HEAD = J["head"]
HANDS = (J["left_hand"], J["right_hand"])
CUT_SAME_M = 0.01  # a cut candidate this much longer than the followed hand seen whole is still no longer
ARMS = tuple((J[f"{s}_shoulder"], J[f"{s}_elbow"], J[f"{s}_hand"]) for s in ("left", "right"))
# Where the person's hands can be, along the depth: the upper body and the hips (not the legs: seen
# from a high camera, the feet lie far beyond anything a hand reaches).
BODY_MARGIN_M = 0.1  # a hand's surface lies within this of its joint, along the depth
UPPER_BODY = np.array([J[n] for n in ("head", "neck", "torso", "left_shoulder", "right_shoulder", "left_elbow",
                                      "right_elbow", "left_hand", "right_hand", "left_hip", "right_hip")])
FACE_BOX_GROW = 0.15
# Too small, cut by the image border (or the depth band) where the followed hand is predicted (within
# the bare gate), where no other candidate is: the followed hand going out of view. It stays the
# followed hand while any of it shows, instead of leaving its place in the gate (grown by the miss)
# to the other hand beside it.
LEAVING_DETAIL = "cut by the border where the followed hand is: what still shows of it"
ON_HAND_M = 0.15  # a candidate this near a healthy skeleton's hand joint is that hand
NEARER_HINT_M = 0.05
FOREARM_M = 0.30  # when the tracker puts the hand on the elbow, the hand is within this of the elbow
HEAD_BEHIND_FACE_M = 0.06  # a head's centre lies this far behind its visible face
COLLAPSED_M = 0.12
# The forearm test: elbow -> hand joint is the forearm plus the wrist-to-palm-centre (about 25 + 8 cm
# for an adult), so the wrist lies at about 0.75 of it; a candidate's centre short of 0.6 is on the
# forearm, 4 cm and more behind the wrist. Within 6 cm of the segment (a forearm's radius plus the
# tracker's noise), and farther than 12 cm from every hand joint (a hand is never taken for this).
FOREARM_T = 0.6
FOREARM_RADIUS_M = 0.06
FOREARM_CLEAR_M = 0.12
CALIBRATE_EVERY = 5  # frames between calibration samples (auto mode)

__all__ = ["SkinNode", "palm_centre"]


def _fresh(cfg: Config, frame: Frame, joints: Joints | None) -> bool:
    """Is ``joints`` a skeleton of this frame's moment (within ``selector.skeleton_max_age_s``)?"""
    return joints is not None and abs(frame.stamp_s - joints.stamp_s) <= cfg.selector.skeleton_max_age_s


def in_boxes(u: np.ndarray, v: np.ndarray, boxes: tuple[tuple[int, int, int, int], ...]) -> np.ndarray:
    inside = np.zeros(u.shape, dtype=bool)
    for u0, v0, u1, v1 in boxes:
        gu, gv = FACE_BOX_GROW * (u1 - u0), FACE_BOX_GROW * (v1 - v0)
        inside |= (u >= u0 - gu) & (u <= u1 + gu) & (v >= v0 - gv) & (v <= v1 + gv)
    return inside


@dataclass
class Arms:
    """What a healthy skeleton says about where hands can be: its arm chains and hand joints."""

    chains: list[tuple[np.ndarray, np.ndarray, np.ndarray]]  # (shoulder, elbow, hand), hand may be collapsed
    hands: list[np.ndarray]  # hand joints that are believable (not frozen, not on the elbow)

    def distance(self, p: np.ndarray) -> float:
        """How far ``p`` is from where the skeleton's arms end: their hand joints, or, for an arm
        whose hand the tracker put on the elbow, anywhere within a forearm of that elbow."""
        best = np.inf
        for _, el, ha in self.chains:
            # a hand joint on the elbow: anywhere within a forearm of it
            d = max(dist(p, el) - FOREARM_M, 0.0) if dist(ha, el) < COLLAPSED_M else dist(p, ha)
            best = min(best, d)
        return float(best)

    def near_hand(self, pts: np.ndarray, radius_m: float) -> np.ndarray:
        """Boolean (M,) mask of the points within ``radius_m`` of a believable hand joint."""
        out = np.zeros(pts.shape[0], dtype=bool)
        for h in self.hands:
            out |= ~outside_head(pts, (float(h[0]), float(h[1]), float(h[2])), radius_m)
        return out

    def on_forearm(self, p: np.ndarray) -> float | None:
        """Where along a forearm ``p`` lies, as a share of elbow -> hand (0 at the elbow), when it is
        on one (within ``FOREARM_RADIUS_M`` of the segment, short of the hand by ``FOREARM_T``) and
        not near any hand joint; else None. A bare forearm whose hand is hidden (behind the back, in
        a pocket) is skin of a hand's size, but it lies behind the wrist."""
        if any(dist(p, h) < FOREARM_CLEAR_M for h in self.hands):
            return None
        for _, el, ha in self.chains:
            axis = ha - el
            n2 = float(axis @ axis)
            if n2 < COLLAPSED_M**2:
                continue
            t = float((p - el) @ axis) / n2
            off = dist(p, el + t * axis)
            if 0.0 <= t < FOREARM_T and off < FOREARM_RADIUS_M:
                return t
        return None


def arm_verdict(arms: Arms, p: np.ndarray, distance_m: float, gate_m: float) -> tuple[str, str] | None:
    """A healthy skeleton's "no hand" on a candidate at ``p``, ``distance_m`` from where its arms end
    (``Arms.distance``), as (reason, detail), or None. On a forearm
    first: a piece of it near the elbow of a long forearm lies farther than the gate from the hand
    joint, but it is that arm's and moves with its hand ("on the forearm" is remembered only where it
    was given; "not on an arm" follows what moves: another person's hand, an object carried)."""
    along = arms.on_forearm(p)
    if along is not None:
        return "on the forearm", f"{100 * along:.0f} % of the way from elbow to hand joint: behind the wrist"
    if distance_m > gate_m:
        return "not on an arm", f"{100 * distance_m:.0f} cm from the nearer hand joint"
    return None


def _vouches(arms: Arms, hyps: list[Hypothesis], p: np.ndarray) -> bool:
    """Does a healthy skeleton hand joint vouch for the candidate at ``p``: within ``ON_HAND_M`` of
    it, and no other live candidate nearer that joint? A joint is one hand: the fingers of the other
    hand touching its own, 14 cm from it, are not what it vouches for."""
    live = [h.position for h in hyps if h.reason is None]
    for j in arms.hands:
        d = dist(j, p)
        if d <= ON_HAND_M and all(d <= dist(j, q) for q in live):
            return True
    return False


CAST_KEEP = 0.5  # the cast stays off until the raw pixels pass this share of the skin the balanced ones do
NOISE_EVERY_S = 0.5  # the depth noise is measured this often (it is the sensor's: it changes slowly if at all)
NOISE_KEEP = 5  # ... and the median of this many measurements used
# A skeleton hand joint (the palm centre) is seen as skin when a skin point of the search lies within
# this of it: half a palm's length (the finger roots lie 4-5 cm from its centre) and the tracker's error.
SEEN_SKIN_M = 0.06


def _no_skin_at(p: np.ndarray, s: _Search, frame: Frame) -> bool:
    """Did the search ``s`` look where ``p`` (camera frame) projects, or where the image border
    nearest it is (a palm centre just outside the image shows its fingers or wrist inside), and find
    no skin within ``SEEN_SKIN_M`` of it? (Not looked there, or no colour test: False, no evidence.)"""
    if s.raw_skin is None or p[2] <= 0.1:
        return False
    h, w = frame.shape
    u = min(max(frame.K[0, 0] * p[0] / p[2] + frame.K[0, 2], 0.0), w - 1.0)
    v = min(max(frame.K[1, 1] * p[1] / p[2] + frame.K[1, 2], 0.0), h - 1.0)
    u0, v0, u1, v1 = s.result.roi_px if s.result.roi_px is not None else (0, 0, w, h)
    if not (u0 <= u < u1 and v0 <= v < v1):
        return False
    d = s.raw_skin - p
    return not bool((np.einsum("ij,ij->i", d, d) <= SEEN_SKIN_M**2).any())


def _shown(s: _Search, frame: Frame, p: np.ndarray) -> bool:
    """Is the skeleton hand ``p`` seen in this frame: not hidden in the depth image and skin near it?"""
    return hidden_at(frame.depth_mm, frame.K, p) is None and not _no_skin_at(p, s, frame)


HAND_RG_KEEP_S = 5.0  # the followed hand's colour is forgotten this long after its last strong frame
HAND_RG_RATE = 0.2
HAND_RG_SETTLE = 5  # strong frames that agree before the colour judges anything (a sixth of a second)
UNLIKE_SPREAD = 4.0
# A remembered hand colour farther than this from every face seen is not trusted (suite seed 1, 60
# episodes: hand candidates 0.8 % beyond it from the nearest face, those on the body 41 %).
UNLIKE_FACE_RG = 0.05


def _rg_of(colours: np.ndarray, idx: np.ndarray) -> np.ndarray:
    return chroma(colours[idx])


@dataclass
class HandColour:
    """The followed hand's chromaticity (``head.chroma``): a running mean over its strong frames, the
    running mean of its squared change (this sensor's and this light's own spread), and when last seen."""

    rg: np.ndarray
    var: float
    stamp_s: float
    frames: int = 1  # strong frames in a row that agreed on it

    @property
    def settled(self) -> bool:
        return self.frames >= HAND_RG_SETTLE

    def fresh(self, stamp_s: float) -> bool:
        """Still remembered at ``stamp_s`` (``HAND_RG_KEEP_S`` after its last strong frame)."""
        return stamp_s - self.stamp_s <= HAND_RG_KEEP_S

    def limit(self) -> float:
        """``UNLIKE_RG``, or UNLIKE_SPREAD times the spread this colour shows from frame to frame where
        that is larger (a sensor or a light that moves it more)."""
        return max(UNLIKE_RG, UNLIKE_SPREAD * float(np.sqrt(self.var)))

    def near(self, d2: float) -> bool:
        """Is a colour ``d2`` (squared distance) from it within half the limit: near enough to teach
        it, or (a face's) to vouch for it?"""
        return d2 <= (0.5 * self.limit()) ** 2


def _unlike(rg_fn: Callable[[], np.ndarray], hand: HandColour) -> bool:
    return dist(rg_fn(), hand.rg) > hand.limit()


def _goes_behind(continues: Callable[[np.ndarray], GoesOn], hy: Hypothesis, labels: np.ndarray) -> bool:
    """``goes_behind`` of ``hy``, asked when needed (after ``leads_into`` and ``fingers_in_front``
    joined their pieces to it): with its joined limb, the one hand it is (its fingers or its forearm
    in front of it hide nothing of it)."""
    if not hy.joined:
        return goes_behind(continues(hy.idx))
    return goes_behind(continues(np.concatenate([hy.idx, np.flatnonzero(np.isin(labels, hy.joined))])))


def _apart(bodies: Bodies, pts: np.ndarray, idx: np.ndarray) -> bool:
    return bodies.apart(pts[idx])


def _off_locus(rg_fn: Callable[[], np.ndarray]) -> bool:
    return beyond_locus(rg_fn())


def _locus_judges(faces: list[np.ndarray]) -> bool:
    """Does the skin locus judge candidates? Not when a face seen is off it: this light or this
    camera puts skin off it (faces may only switch a colour rule off, as for ``HandColour``)."""
    return not any(beyond_locus(f) for f in faces)


def _unlike_every_face(rg: np.ndarray, faces: list[np.ndarray]) -> bool:
    return all(dist(rg, f) > UNLIKE_FACE_RG for f in faces)


def _like_a_face(hand: HandColour, faces: list[np.ndarray]) -> bool:
    """Is a face seen near the hand colour (``HandColour.near``: the margin within which a followed
    hand teaches the colour)?"""
    return any(hand.near(float(np.dot(f - hand.rg, f - hand.rg))) for f in faces)


def _cast_fallback(sc: SkinConfig) -> bool:
    """Does the configuration ask for the cast fallback (and leave it something to do)?"""
    return sc.cast_fallback and sc.depth_first and sc.white_balance == "none"


@dataclass
class _Search:
    result: SkinResult  # without object and candidates until the identity step
    hyps: list[Hypothesis] = dataclasses.field(default_factory=list)
    covered: Callable[[np.ndarray], bool] = lambda p: True
    followed: Hypothesis | None = None
    cand: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # depth-band (u, v, z) searched
    skin: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # skin (u, v, z) after face removal
    # Every skin point the search found (camera frame, before any was erased with a face), None where
    # it never came to the colour test (no depth reading in the band).
    raw_skin: np.ndarray | None = None


class SkinNode:
    """Skin branch. Consumes a ``Frame``, the latest ``Joints`` and the latest ``FaceBoxes``;
    produces ``SkinResult``.

    Order of work, cheapest cut first: search region (Kalman prediction) -> depth band -> colour
    test on the surviving pixels -> back-projection -> removal of every known head (skeleton /head,
    detector faces, heads found from depth shape) and of skin behind the face -> clustering ->
    hand hypotheses (``hypotheses``: whole regions, or the extremities of longer ones; flat, too
    big or too small ones rejected) -> evidence (head shape, detector boxes, a healthy skeleton's
    arms, the image border) -> identity (``identity``: the followed hand, confirmation of new ones).
    ``/object`` is the followed hand's palm centre. CPU-bound: the engine runs it off the event loop.
    """

    name = "skin"

    def __init__(self) -> None:
        self.waiting_reason: str | None = None
        self.tuner = ThresholdTuner()
        self.track = HandTrack()
        self.identity = HandIdentity()
        self.shape = OpenOrFist()
        self.heads = HeadTracks()
        self.calibrator = PersonCalibrator()
        self._frozen = FrozenJoints()
        self._frozen_now: frozenset[int] = frozenset()  # this frame's frozen joints
        self._since_full = 0
        self._last_followed: tuple[np.ndarray, float] | None = None
        self._gains: tuple[Frame, bool, np.ndarray | None] | None = None  # this frame's white-balance gains
        self._bodies: tuple[Frame, Bodies] | None = None  # this frame's surfaces (``hand.attached``)
        # The light's cast is being taken off (``skin.cast_fallback``): the last whole-frame search
        # found no skin without it. Until a whole-frame search finds skin without it again.
        self.cast_off = False
        # The followed hand's length when last seen whole (not cut), with its track: a candidate the
        # border cuts where that hand is predicted, no longer than it was, is that hand, not an arm.
        self._whole_len: tuple[int | None, float] | None = None
        # The depth sensor's noise against the Kinect-class model (``skin.depth_noise: auto``): the
        # last few measurements (``depth.noise_scale``, every NOISE_EVERY_S) and when the last was taken.
        self._noise_seen: deque[float] = deque(maxlen=NOISE_KEEP)
        self._noise_t: float | None = None
        self._noise = 1.0  # this frame's
        # The followed hand's chromaticity (``head.chroma``, averaged over its strong frames) and when
        # it was last seen: this person's skin in this light.
        self._hand_rg: HandColour | None = None
        self._face_rgs: list[np.ndarray] = []  # the chromaticity of each head's face, as the last search saw them

    def open(self) -> None:
        self.waiting_reason = None
        self._last_followed = None
        self._whole_len = None
        self.track.reset()
        self.identity.reset()
        self.shape.reset()
        self.heads.reset()
        self.calibrator.reset()
        self.cast_off = False
        self._noise_seen.clear()
        self._noise_t = None
        self._hand_rg = None
        self._face_rgs = []

    def close(self) -> None:
        pass

    # -- inputs -------------------------------------------------------------------------------

    def _depth_noise(self, cfg: Config, frame: Frame) -> float:
        """The depth noise the shape rules take off, against the Kinect-class model: the configured
        value, or (auto) the median of the last measurements on this sensor's images; the model
        itself (1) until one is made."""
        if cfg.skin.depth_noise != "auto":
            return float(cfg.skin.depth_noise)
        t = self._noise_t
        if t is None or not 0.0 <= frame.stamp_s - t < NOISE_EVERY_S:  # (a replay that loops goes back)
            self._noise_t = frame.stamp_s
            measured = noise_scale(frame.depth_mm)
            if measured is not None:
                self._noise_seen.append(measured)
        return float(np.median(self._noise_seen)) if self._noise_seen else 1.0

    def _fresh_faces(self, cfg: Config, frame: Frame, faces: FaceBoxes | None) -> FaceBoxes | None:
        if faces is None or not cfg.face.detector.enabled:
            return None
        return faces if abs(frame.stamp_s - faces.stamp_s) <= cfg.face.detector.max_age_s else None

    def _update_heads(self, cfg: Config, frame: Frame, joints: Joints | None, faces: FaceBoxes | None) -> None:
        """The skeleton's /head and the detector's faces are heads; so were the shape-found ones."""
        if joints is not None and abs(frame.stamp_s - joints.stamp_s) <= cfg.face.head_max_age_s:
            head = joints.get(HEAD)
            if head is not None:
                self.heads.update(head, joints.stamp_s, "skeleton")
        if faces is not None:
            for c in faces.centres_m:
                if c is not None:
                    self.heads.update(c, faces.stamp_s, "detector")

    def _arms(self, cfg: Config, frame: Frame, joints: Joints | None) -> Arms | None:
        """A healthy skeleton's arms, or None when it tells nothing. Healthy: fresh, and both arms
        tracked and not frozen; with one arm missing or frozen, a hand could be at the end of that
        arm, so the skeleton cannot say where hands are not."""
        fresh = _fresh(cfg, frame, joints)
        frozen = self._frozen_now = self._frozen.update(joints if fresh else None, cfg.selector.frozen_frames)
        if not fresh or frozen:
            return None
        assert joints is not None
        chains, hands = [], []
        for sh_i, el_i, ha_i in ARMS:
            sh, el, ha = joints.get(sh_i), joints.get(el_i), joints.get(ha_i)
            if sh is None or el is None or ha is None:
                return None
            a = (np.asarray(sh), np.asarray(el), np.asarray(ha))
            chains.append(a)
            if dist(a[2], a[1]) >= COLLAPSED_M:
                hands.append(a[2])
        return Arms(chains, hands)

    @staticmethod
    def _skeleton_hand_nearer(cfg: Config, frame: Frame, joints: Joints | None, predicted: np.ndarray) -> bool:
        """Does the skeleton put a hand nearer the robot than the tracked one? Then the whole frame
        is searched: the hand nearest the robot may have changed (the region would miss it)."""
        if joints is None or not _fresh(cfg, frame, joints):
            return False
        robot = np.asarray(cfg.robot.camera_position_m)
        tracked = dist(predicted, robot)
        for j in HANDS:
            h = joints.get(j)
            if h is not None and dist(np.asarray(h), predicted) > cfg.track.roi_margin_m and (
                    dist(np.asarray(h), robot) < tracked - NEARER_HINT_M):
                return True
        return False

    def _bodies_of(self, frame: Frame) -> Bodies:
        """The frame's surfaces, one for every search of it (a region, then the whole frame)."""
        if self._bodies is None or self._bodies[0] is not frame:
            self._bodies = (frame, Bodies(frame.depth_mm, frame.K))
        return self._bodies[1]

    def _colour_first(self, cfg: Config, frame: Frame, sc: SkinConfig, stride: int,
                      roi: tuple[int, int, int, int] | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The original's order: the colour test on every sampled pixel, then the depth band."""
        h, w = frame.shape
        u0, v0, u1, v1 = roi if roi is not None else (0, 0, w, h)
        vv, uu = np.mgrid[-(-v0 // stride) * stride:v1:stride, -(-u0 // stride) * stride:u1:stride]
        uu, vv = uu.ravel(), vv.ravel()
        colour_ok = self._colour_test(cfg, frame, pixels_at(frame.rgb, uu, vv))
        uu, vv = uu[colour_ok], vv[colour_ok]
        d = frame.depth_mm[vv, uu]
        band = (d > 0) & (d >= sc.depth.near_m * 1000) & (d <= sc.depth.far_m * 1000)
        # Already skin: the caller's colour test passes them all again (the slow path pays twice).
        return uu[band], vv[band], d[band].astype(np.float32) * np.float32(0.001)

    # -- one search ---------------------------------------------------------------------------

    def people(self, cfg: Config, stamp_s: float) -> list[PersonModel]:
        """The person skin models in use: the operator's (fixed), the learnt one (auto), or none."""
        cal = cfg.skin.calibration
        if cal.mode == "fixed":
            m = model_of(cal.crcb_mean, cal.crcb_cov)
            return [m] if m is not None else []
        if cal.mode == "auto":
            m = self.calibrator.current(stamp_s)
            return [m] if m is not None else []
        return []

    def _cast(self, cfg: Config) -> bool:
        """Is the light's cast being taken off (``cast_off``, where the configuration still asks for it)?"""
        return self.cast_off and _cast_fallback(cfg.skin)

    def _balanced(self, cfg: Config, frame: Frame, pixels: np.ndarray, cast: bool | None = None) -> np.ndarray:
        """``pixels`` of ``frame`` with the configured white balance applied (grey world while the
        cast is taken off, or with ``cast`` True; None: as ``cast_off`` says): what the colour test
        classifies, and so also what the tuner and the calibration learn from (gains once per frame)."""
        cast = self._cast(cfg) if cast is None else cast
        if self._gains is None or self._gains[0] is not frame or self._gains[1] != cast:
            self._gains = (frame, cast, white_balance_gains(frame.rgb, cfg.skin, cast))
        return balance(pixels, self._gains[2])

    def _colour_test(self, cfg: Config, frame: Frame, pixels: np.ndarray, cast: bool | None = None) -> np.ndarray:
        """Skin or not for depth-band pixels: the person's own colour once calibrated, else the
        configured colour test (tuned ranges when adaptive), after the white balance if asked
        (``cast``: as in ``_balanced``)."""
        sc = cfg.skin
        px = self._balanced(cfg, frame, pixels, cast)
        people = self.people(cfg, frame.stamp_s)
        if people:
            return person_mask(px, people, sc.calibration.max_distance, sc.calibration.min_llr)
        return skin_mask(px, sc.color_space, sc, self.tuner.ranges(sc))

    def _drop_behind_head(self, cfg: Config, joints: Joints | None,
                          frame: Frame) -> tuple[np.ndarray, float, float] | None:
        """The followed person's head, for dropping skin behind the person, with the depth span of
        their upper body: the skeleton's (its tracked joints down to the hips, frozen ones left out:
        leaning towards the robot, the face is well in front of the hands at rest), else the known
        head nearest the robot, with the span its skeleton last showed about it (a person crouching or
        leaning keeps their hands at rest well behind the face after the skeleton is lost), else the
        head alone."""
        if joints is not None and abs(frame.stamp_s - joints.stamp_s) <= cfg.face.head_max_age_s:
            h = joints.get(HEAD)
            if h is not None:
                live = np.array([j for j in UPPER_BODY if j not in self._frozen_now], dtype=np.int64)
                z = joints.positions_m[live, 2]
                z = np.append(z[np.isfinite(z)], h[2])
                head = np.asarray(h)
                self.heads.remember_body(head, (float(z.min() - h[2]), float(z.max() - h[2])))
                return head, float(z.min()), float(z.max())
        tracks = self.heads.current(frame.stamp_s, cfg.face.head_max_age_s)
        if not tracks:
            return None
        robot = np.asarray(cfg.robot.camera_position_m)
        tr = min(tracks, key=lambda t: dist(t.position_m, robot))
        p = tr.position_m
        if tr.body_dz is not None:
            return p, float(p[2] + tr.body_dz[0]), float(p[2] + tr.body_dz[1])
        return p, float(p[2]), float(p[2])

    def _search(self, cfg: Config, frame: Frame, faces: FaceBoxes | None, joints: Joints | None,
                arms: Arms | None, pred: tuple[np.ndarray, np.ndarray] | None,
                roi: tuple[int, int, int, int] | None) -> _Search:
        sc = cfg.skin
        h, w = frame.shape
        stride = max(1, round(sc.stride * w / 640))
        searched = (roi[2] - roi[0]) * (roi[3] - roi[1]) if roi is not None else h * w
        heads = self.heads.current(frame.stamp_s, cfg.face.head_max_age_s)
        heads_m = tuple(vec3(t.position_m) or (0.0, 0.0, 0.0) for t in heads)

        raw: np.ndarray | None = None  # the skin points, once the colour test ran

        def empty(reason: str, depth_points: int = 0, skin_points: int = 0, face_removed_points: int = 0,
                  removed: int = 0, cands: tuple[Candidate, ...] = ()) -> _Search:
            return _Search(SkinResult(frame.seq, frame.stamp_s, None, cands, reason=reason, roi_px=roi,
                                      searched_px=searched, depth_points=depth_points, skin_points=skin_points,
                                      face_removed_points=face_removed_points, removed_clusters=removed,
                                      heads_m=heads_m), cand=cand, raw_skin=raw)

        u0, v0, u1, v1 = roi if roi is not None else (0, 0, w, h)

        def inside(p: np.ndarray, r: float) -> bool:
            if roi is None:
                return True
            px = project(frame.K, p)
            if px is None:
                return False
            pu, pv = px
            rp = frame.K[0, 0] * r / p[2]  # the image border cuts it for every search alike
            return bool(u0 <= max(pu - rp, 0) and min(pu + rp, w) <= u1
                        and v0 <= max(pv - rp, 0) and min(pv + rp, h) <= v1)

        def observe_heads(pts: np.ndarray, colours: np.ndarray | None = None) -> None:
            # Once per search, also one that found no skin: a head it looked at and did not see ages.
            self.heads.observe(frame.stamp_s, pts, cfg.face.radius_m, sc.cluster.min_points, inside, colours)

        if sc.depth_first:
            u, v, z = depth_candidates(frame.depth_mm, sc.depth.near_m, sc.depth.far_m, stride, roi)
        else:
            u, v, z = self._colour_first(cfg, frame, sc, stride, roi)
        cand: tuple[np.ndarray, np.ndarray, np.ndarray] | None = (u, v, z)
        n_depth = int(z.size)
        if n_depth == 0:
            where = " in the search region" if roi is not None else ""
            cand = None
            observe_heads(np.zeros((0, 3)))
            return empty(f"no depth reading in range {sc.depth.near_m}-{sc.depth.far_m} m{where}")
        band_px = pixels_at(frame.rgb, u, v)
        if roi is None and _cast_fallback(sc):
            # A whole-frame search decides whether the light's cast is taken off: when nothing in the
            # whole depth band is skin without it, not even a face, the light is so far from white
            # that the ranges miss everyone; the searches that follow keep that until a whole-frame
            # search finds, without it, at least CAST_KEEP of the skin it finds with it (under a
            # white light the two are about the same; a few specks passing are no sign of one).
            is_skin = self._colour_test(cfg, frame, band_px, cast=False)
            n_raw = int(np.count_nonzero(is_skin))
            cast = self.cast_off or n_raw < sc.cluster.min_points
            if cast:
                balanced = self._colour_test(cfg, frame, band_px, cast=True)
                cast = n_raw < sc.cluster.min_points or n_raw < CAST_KEEP * int(np.count_nonzero(balanced))
                if cast:
                    is_skin = balanced
            self.cast_off = cast
        else:
            is_skin = self._colour_test(cfg, frame, band_px)
        su, sv, sz = u[is_skin], v[is_skin], z[is_skin]
        n_skin = int(sz.size)
        if n_skin == 0:
            raw = np.zeros((0, 3))
            observe_heads(raw)
            return empty(f"no {sc.color_space} skin pixels in depth range", depth_points=n_depth)
        pts = raw = back_project(su, sv, sz, frame.K)

        skin_px = band_px[is_skin]
        observe_heads(pts, skin_px)
        keep = np.ones(n_skin, dtype=bool)
        if cfg.face.remove_near_head:
            # A head found by its shape alone is the weakest evidence: where a healthy skeleton puts a
            # hand, the hand wins (a look-alike head on a box beside the hand must not erase it).
            on_hand = (arms.near_hand(pts, ON_HAND_M) if arms is not None and any(hd.source == "shape" for hd in heads)
                       else None)
            for hd in heads:
                out = outside_head(pts, tuple(hd.position_m), cfg.face.radius_m)
                keep &= out | on_hand if on_hand is not None and hd.source == "shape" else out
        behind = self._drop_behind_head(cfg, joints, frame) if cfg.face.drop_behind else None
        if behind is not None:
            # The offered hand is on the robot's side of the person: not farther than their body
            # (+ margin) from a camera beside the robot (the usual mount, and the default whenever the
            # robot is not clearly beyond the face); not nearer than it from a camera behind the person
            # (the robot farther than the face + margin: another camera of several).
            head, z_near, z_far = behind
            margin = cfg.face.behind_margin_m
            hz = float(head[2])
            if cfg.robot.camera_position_m[2] > hz + margin:
                keep &= pts[:, 2] >= min(hz - margin, z_near - BODY_MARGIN_M)
            else:
                keep &= pts[:, 2] <= max(hz + margin, z_far + BODY_MARGIN_M)
        removed = int(n_skin - keep.sum())
        pts, su, sv, sz, skin_px = pts[keep], su[keep], sv[keep], sz[keep], skin_px[keep]
        if pts.shape[0] == 0:
            return empty("all skin points lie at the face", n_depth, n_skin, removed)

        cc = sc.cluster
        cl = euclidean_clusters(pts, cc.voxel_m, cc.tolerance_m, cc.min_points, cc.max_points, cc.min_points_depth_m)
        if cl.count == 0:
            far = (f" (or as much surface as {cc.min_points} at {cc.min_points_depth_m:g} m, beyond it)"
                   if cc.min_points_depth_m > 0 else "")
            return empty(f"no skin cluster of {cc.min_points}-{cc.max_points} points{far}", n_depth, n_skin, removed)
        # Where a region goes on beyond what was seen: a non-skin surface at the same depth (sleeve,
        # hair), a nearer one hiding it, or the border of the image or of the search region.
        grid: list[BandGrid] = []  # built on the first question, once per search
        # Answers by the points asked about (the array itself: a whole region is asked by the
        # hypotheses, its embedded test and the behind-a-nearer-surface test with the same one).
        asked: dict[int, tuple[np.ndarray, GoesOn]] = {}

        def continues(idx: np.ndarray) -> GoesOn:
            known = asked.get(id(idx))
            if known is not None and known[0] is idx:
                return known[1]
            pu, pv = su[idx], sv[idx]
            edge = (pu < u0 + 2 * stride) | (pu >= u1 - 2 * stride) | (pv < v0 + 2 * stride) | (pv >= v1 - 2 * stride)
            if not grid:
                grid.append(BandGrid.of(u, v, z, is_skin, frame.shape, stride, roi))
            same, hidden, off, outline = attached_points(pu, pv, sz[idx], grid[0])
            g = GoesOn(edge | hidden, same, off, outline, hidden)
            asked[id(idx)] = (idx, g)
            return g

        def coverage(idx: np.ndarray) -> float:
            return skin_cover(su[idx], sv[idx], sz[idx], u, v, z, is_skin)

        hyps = hypotheses(pts, su, sv, cl, continues, frame.shape, cfg.hand, sc.palm_offset_m,
                          (sc.depth.near_m, sc.depth.far_m), coverage, self._noise)
        if arms is not None:
            hyps += skeleton_splits(hyps, pts, su, sv, cl, arms.hands, frame.shape, cfg.hand, sc.palm_offset_m,
                                    (sc.depth.near_m, sc.depth.far_m), np.asarray(cfg.robot.camera_position_m),
                                    [c[0] for c in arms.chains], self._noise)
        known = self._hand_rg if self._hand_rg is not None and self._hand_rg.fresh(frame.stamp_s) else None
        # The faces seen may only switch the rule off, never make a candidate weak: a face and a hand
        # of one person can differ far more than one hand from frame to frame (a face lit by another
        # light, made up, or a photograph's texture on a rendered body), and a head found by shape
        # may be a patch of shirt. A remembered colour unlike every face seen is not trusted: it may
        # have been learnt on the first thing followed, a tan box or a shirt, and would keep the hand out.
        self._face_rgs = [hd.face_rg for hd in heads if hd.face_rg is not None]
        if known is not None and self._face_rgs and _unlike_every_face(known.rg, self._face_rgs):
            known = self._hand_rg = None
        locus = _locus_judges(self._face_rgs)
        # With no healthy skeleton to say which arm is whose, the surface a candidate is on says whether
        # it is on somebody's body (built on the first question only).
        bodies = self._bodies_of(frame) if arms is None and cfg.hand.attached else None
        for hy in hyps:
            # Asked by the locus and unlike tests, again by the learning step for the followed hand: once.
            hy.rg_fn = cache(partial(_rg_of, skin_px, hy.idx))
            if locus:
                hy.locus_fn = partial(_off_locus, hy.rg_fn)
            if known is not None and known.settled:
                hy.unlike_fn = partial(_unlike, hy.rg_fn, known)
            # Its own points only (with its joined limb's: one hand), so that its own region's nearer
            # parts (a torso) count as occluders.
            hy.behind_fn = partial(_goes_behind, continues, hy, cl.labels)
            hy.face_sized = bool(hy.size[1] >= cfg.face.head.min_width_m and hy.thickness_m >= OPEN_FLAT_M)
            if bodies is not None:
                hy.apart_fn = partial(_apart, bodies, pts, hy.idx)
        self._evidence(cfg, frame, hyps, heads, faces, arms, pts, su, sv, pred)
        vouched = None if arms is None else partial(_vouches, arms, hyps)
        leads_into(hyps, pts, su, sv, cl, stride, vouched)
        fingers_in_front(hyps, pts, su, sv, stride, cfg.hand.max_size_m, vouched)

        def covered(p: np.ndarray) -> bool:
            px = project(frame.K, p)
            return px is not None and bool(u0 <= px[0] < u1 and v0 <= px[1] < v1)

        return _Search(SkinResult(frame.seq, frame.stamp_s, None, roi_px=roi, searched_px=searched,
                                  depth_points=n_depth, skin_points=n_skin, face_removed_points=removed,
                                  heads_m=heads_m), hyps, covered, None, cand, (su, sv, sz), raw)

    @staticmethod
    def _followed_in(s: _Search, pred: tuple[np.ndarray, np.ndarray] | None, cfg: Config) -> bool:
        """Did this search see a candidate where the followed hand is predicted?"""
        if pred is None:
            return False
        gate = track_gate(pred, cfg.hand)
        return any(h.reason is None and dist(h.position, pred[0]) <= gate for h in s.hyps)

    def _decide(self, cfg: Config, frame: Frame, s: _Search, arms: Arms | None,
                pred: tuple[np.ndarray, np.ndarray] | None) -> _Search:
        """The identity step: which candidate is the followed hand; the result with its candidates."""
        robot = np.asarray(cfg.robot.camera_position_m)
        hidden = partial(covered_at, frame.depth_mm, frame.K)
        chosen = self.identity.choose(frame.stamp_s, s.hyps, pred, robot, arms.hands if arms is not None else [],
                                      s.covered, cfg.hand, cfg.track.lost_after_s, hidden,
                                      partial(_shown, s, frame), 2 * cfg.skin.cluster.voxel_m)
        if chosen is not None:
            chosen.position = self.shape.place(frame.stamp_s, self.identity.followed_id, chosen)
        cands = self._candidates(cfg, s.hyps, chosen, robot)
        rejected = sum(1 for c in cands if c.status == "rejected")
        if chosen is None and not s.hyps:
            return s  # nothing to choose from: the search's own reason stands
        if chosen is None:
            reasons = sorted({c.reason for c in cands if c.reason})
            why = "no hand among the skin candidates" + (f" ({', '.join(reasons)})" if reasons else "")
            res = dataclasses.replace(s.result, candidates=cands, reason=why, removed_clusters=rejected)
        else:
            res = dataclasses.replace(s.result, object_m=vec3(chosen.position), candidates=cands, reason=None,
                                      removed_clusters=rejected)
        return dataclasses.replace(s, result=res, followed=chosen)

    def _evidence(self, cfg: Config, frame: Frame, hyps: list[Hypothesis], heads: list, faces: FaceBoxes | None,
                  arms: Arms | None, pts: np.ndarray, su: np.ndarray, sv: np.ndarray,
                  pred: tuple[np.ndarray, np.ndarray] | None) -> None:
        """Reasons from outside the candidate's own shape: heads, detector boxes, head shape, the skeleton."""
        face_boxes = faces.boxes_px if faces is not None else ()
        hf = cfg.face.head
        whole = self._whole_len
        known = (whole[1] if whole is not None and pred is not None and whole[0] == self.identity.followed_id
                 else None)
        leaving: list[tuple[Hypothesis, str | None]] = []
        for hyp in hyps:
            if (hyp.reason == "too small" and hyp.cut and pred is not None and self.identity.followed_id is not None
                    and dist(hyp.position, pred[0]) <= cfg.hand.gate_m):
                leaving.append((hyp, hyp.detail))
                hyp.reason, hyp.detail = None, LEAVING_DETAIL
            if hyp.reason not in (None, "too big"):
                continue
            # Cut by the border where the followed hand is predicted, and no longer than that hand was
            # seen whole (an open hand is longer than the cut rule allows a hand to show): that hand,
            # partly out of the image, not more of an arm.
            if (known is not None and pred is not None and hyp.cut and hyp.reason == "too big"
                    and str(hyp.detail).startswith(CUT_LONG) and hyp.size[0] <= known + CUT_SAME_M
                    and dist(hyp.position, pred[0]) <= cfg.hand.gate_m):
                hyp.reason, hyp.detail = None, "cut by the border, no longer than the followed hand seen whole"
            # A candidate a healthy skeleton hand agrees with is that hand, whatever its shape.
            on_hand = arms is not None and bool(arms.near_hand(hyp.position[None, :], ON_HAND_M)[0])
            near_head = any(dist(hyp.position, t.position_m) < cfg.face.radius_m
                            and not (on_hand and t.source == "shape") for t in heads)
            if near_head and cfg.face.remove_near_head:
                hyp.reason, hyp.detail = "face", "at a known head"
                continue
            if face_boxes and float(in_boxes(su[hyp.idx], sv[hyp.idx], face_boxes).mean()) >= cfg.face.detector.overlap:
                hyp.reason, hyp.detail = "face", "in a face detector box"
                continue
            # Else a face-sized one, even one already too big or going on at both ends (hair above, the
            # neck below), is tested for a head: a head found is kept as a track and removed from then on.
            if hf.enabled and not on_hand and 0.08 <= hyp.size[0] <= 0.34 and hyp.size[1] <= hf.max_width_m:
                shape = head_shape(frame.depth_mm, frame.K, pts[hyp.idx].mean(axis=0).astype(np.float64),
                                   int(sv[hyp.idx].min()), hyp.surface_z, hf)
                if shape.head:
                    hyp.reason, hyp.head = "face", True
                    hyp.detail = (f"head-shaped: {100 * shape.face_w_m:.0f} cm wide, shoulders "
                                  f"{100 * (shape.shoulders_w_m or 0):.0f} cm below")
                    centre = palm_centre(median(pts[hyp.idx]).astype(np.float64), HEAD_BEHIND_FACE_M)
                    self.heads.update(centre, frame.stamp_s, "shape")
                    continue
            if hyp.reason is not None:
                continue
            if arms is not None:
                hyp.arm_distance_m = arms.distance(hyp.position)
                verdict = arm_verdict(arms, hyp.position, hyp.arm_distance_m, cfg.hand.arm_gate_m)
                if verdict is not None:
                    hyp.reason, hyp.detail = verdict
                    continue
        # What still shows of a hand going out of view stands for it only where no other candidate does
        # (a fist at the border with its fingers cut off beside it is the fist).
        promoted = {id(h) for h, _ in leaving}
        if pred is not None and promoted and any(
                h.reason is None and id(h) not in promoted
                and dist(h.position, pred[0]) <= cfg.hand.gate_m for h in hyps):
            for h, detail in leaving:
                if h.reason is None:
                    h.reason, h.detail = "too small", detail

    @staticmethod
    def _candidates(cfg: Config, hyps: list[Hypothesis], chosen: Hypothesis | None,
                    robot: np.ndarray) -> tuple[Candidate, ...]:
        out = []
        for hyp in hyps:
            if hyp is chosen:
                status, reason = "followed", None
            elif hyp.reason is None and hyp.confirmed:
                status, reason = "hand", None
            else:
                status, reason = "rejected", hyp.reason or "new and unconfirmed"
            # Hand-likeness for the operator: its own shape, times what the skeleton and time say.
            score = shape_score(hyp, cfg.hand)
            if hyp.arm_distance_m is not None:
                score *= float(np.exp(-max(hyp.arm_distance_m - 0.05, 0.0) / 0.15))
            if reason == "face":
                score = 0.0
            elif not hyp.confirmed:
                score *= 0.5
            out.append(Candidate(
                position_m=vec3(hyp.position) or (0.0, 0.0, 0.0), points=int(hyp.idx.size), bbox_px=hyp.bbox,
                distance_to_robot_m=dist(hyp.position, robot),
                size_m=(float(hyp.size[0]), float(hyp.size[1]), float(hyp.size[2])), status=status,  # type: ignore[arg-type]
                reason=reason, score=round(score, 3), track=hyp.track, extremity=hyp.extremity, detail=hyp.detail,
                arm_distance_m=None if hyp.arm_distance_m is None else round(hyp.arm_distance_m, 3)))
        return tuple(out)

    # -- the frame ----------------------------------------------------------------------------

    def process(self, cfg: Config, frame: Frame, joints: Joints | None = None,
                faces: FaceBoxes | None = None) -> SkinResult:
        tc = cfg.track
        faces = self._fresh_faces(cfg, frame, faces)
        self._noise = self._depth_noise(cfg, frame)
        self._update_heads(cfg, frame, joints, faces)
        arms = self._arms(cfg, frame, joints)
        if tc.kalman:
            pred = self.track.predict(frame.stamp_s, tc)
        else:  # no filter: the last position stands for the prediction (identity needs one)
            last = self._last_followed
            pred = None if last is None or frame.stamp_s - last[1] > tc.lost_after_s else (
                last[0], np.eye(3) * tc.measurement_noise_m**2)
        roi = None
        robot = np.asarray(cfg.robot.camera_position_m)
        if (pred is not None and tc.roi and self._since_full + 1 < tc.full_frame_every
                and not self._skeleton_hand_nearer(cfg, frame, joints, pred[0])
                and not self.identity.nearer_pending(frame.stamp_s, pred[0], robot, cfg.hand)):
            roi = search_region(pred[0], pred[1], frame.K, frame.shape, tc)
        s = self._search(cfg, frame, faces, joints, arms, pred, roi)
        searched = s.result.searched_px
        if roi is not None and not self._followed_in(s, pred, cfg):
            s = self._search(cfg, frame, faces, joints, arms, pred, None)  # lost in the region: the whole frame
            searched += s.result.searched_px
        s = self._decide(cfg, frame, s, arms, pred)
        self._since_full = 0 if s.result.roi_px is None else self._since_full + 1
        if s.followed is not None and not s.followed.cut:
            self._whole_len = (self.identity.followed_id, float(s.followed.size[0]))
        self._forget_clothing_colour(s.hyps)
        self._learn_hand_colour(frame, s.followed)

        res = s.result
        if res.object_m is not None:
            self._last_followed = (np.asarray(res.object_m), frame.stamp_s)
            if tc.kalman:
                if self.identity.switched:
                    self.track.reset()  # another hand: a new track, not a jump of the old one
                self.track.update(frame.stamp_s, res.object_m, tc)
        self.heads.end_frame(frame.stamp_s)
        self._adapt(cfg, frame, s, arms)
        self._calibrate(cfg, frame, s, arms, joints)
        filtered = cov = vel = None
        if self.track.active:
            filtered = vec3(self.track.position())
            vel = vec3(self.track.velocity())
            cov = tuple(float(x) for x in self.track.covariance().ravel())
        self.waiting_reason = res.reason if res.object_m is None else None
        # Every hand joint where no skin hand was found; else only those the selector weighs against
        # the skin hand (nearer the robot than it by the switch distance): the others are not asked.
        hidden = self._hidden_hands(cfg, frame, joints, s, res.object_m)
        return dataclasses.replace(res, filtered_m=filtered, covariance_m2=cov, velocity_m_s=vel, searched_px=searched,
                                   hidden_hands_m=hidden, cast_off=self._cast(cfg), depth_noise=round(self._noise, 3))

    def _forget_clothing_colour(self, hyps: list[Hypothesis]) -> None:
        """What was followed and is let go as clothing (patchy) leaves its colour behind: it is no
        hand's. Unless a face seen now has that colour, as closely as a followed hand must match it to
        teach it (``_like_a_face``): then it is this person's skin, the hand gone patchy in a dim light
        or at the border, and the memory keeps another person's hand, a shade off, from taking the
        track next (suite seed 3 episode 65)."""
        if any(h.reason == "patchy" for h in hyps) and not (
                self._hand_rg is not None and _like_a_face(self._hand_rg, self._face_rgs)):
            self._hand_rg = None

    def _learn_hand_colour(self, frame: Frame, hyp: Hypothesis | None) -> None:
        """Remember the followed hand's colour: its mean and its spread from frame to frame. It is
        started and settled only from frames where the hand is strong evidence (confirmed, not
        patchy, embedded or unlike), and judges nothing until HAND_RG_SETTLE frames in a row agreed on
        it (one odd first frame must not stand for the hand). Once settled, the colour itself is the
        gate: a followed hand within half the limit of it teaches it (what the outline says is not
        asked: it costs more than the colour), one farther (taken up on other evidence: another
        person's hand a shade off) teaches it nothing, so that the memory does not drift from one
        thing to the next."""
        if hyp is None or hyp.rg_fn is None or not hyp.confirmed:
            return
        rg = hyp.rg_fn()
        old = self._hand_rg
        fresh = old is not None and old.fresh(frame.stamp_s)
        d2 = float(np.dot(rg - old.rg, rg - old.rg)) if old is not None else 0.0
        near = old is not None and old.near(d2)
        if old is None or not fresh or not old.settled:
            if hyp.embedded:
                return
            if old is None or not fresh or not near:
                # A first sample only from what is like a face seen, when one is: the first thing
                # followed may be a shirt or an object, and its colour would then keep the hand out.
                if not self._face_rgs or not _unlike_every_face(rg, self._face_rgs):
                    self._hand_rg = HandColour(rg, 0.0, frame.stamp_s)
                return
        elif not near:
            return
        assert old is not None
        self._hand_rg = HandColour((1 - HAND_RG_RATE) * old.rg + HAND_RG_RATE * rg,
                                   (1 - HAND_RG_RATE) * old.var + HAND_RG_RATE * d2, frame.stamp_s, old.frames + 1)

    @staticmethod
    def _hidden_hands(cfg: Config, frame: Frame, joints: Joints | None, s: _Search,
                      skin_m: Vec3 | None = None) -> tuple[Vec3, ...]:
        """The fresh skeleton's hand joints not seen in this frame (the selector then publishes no
        skeleton hand in their place, and does not hold one against the skin hand): hidden in the
        depth image (``depth.hidden_at``), beyond the image border (``depth.in_image``), or inside
        the searched region with no skin point of the search within ``SEEN_SKIN_M`` of them (what
        lies there at the hand's depth is a sleeve, a thigh, the stub of a forearm whose hand is
        behind the back; or the colour test missed the hand: not seen either). With a skin hand
        ``skin_m``, only the joints nearer the robot than it by ``selector.switch_distance_m`` are
        asked (``select.nearer_other_hand``)."""
        if joints is None or not _fresh(cfg, frame, joints):
            return ()
        robot = np.asarray(cfg.robot.camera_position_m)
        limit = None if skin_m is None else dist(np.asarray(skin_m), robot) - cfg.selector.switch_distance_m
        out = []
        for j in HANDS:
            h = joints.get(j)
            if h is None or (limit is not None and dist(np.asarray(h), robot) >= limit):
                continue
            p = np.asarray(h, dtype=np.float64)
            # Its palm centre beyond the image border is not seen, whatever shows at the border beside
            # it (the wrist, a sleeve, fingertips): published, it would be the tracker's word alone.
            # (``_shown`` is kinder, for the identity step: skin there must still make a candidate.)
            if not in_image(frame.K, frame.shape, p) or not _shown(s, frame, p):
                out.append(h)
        return tuple(out)

    def _calibrate(self, cfg: Config, frame: Frame, s: _Search, arms: Arms | None, joints: Joints | None) -> None:
        """``calibration.mode: auto``: learn the person's skin from a vouched-for face (full-frame
        searches, every ``CALIBRATE_EVERY`` frames), then from the followed hand when it is a whole,
        confirmed hand on a healthy arm."""
        if cfg.skin.calibration.mode != "auto" or s.cand is None or frame.seq % CALIBRATE_EVERY:
            return
        hyp = s.followed
        if (hyp is not None and s.skin is not None and not hyp.extremity and hyp.confirmed
                and (arms is None or (hyp.arm_distance_m or 0.0) <= 0.15)):
            su, sv, _ = s.skin
            hand = pixels_at(frame.rgb, su[hyp.idx], sv[hyp.idx])
            self.calibrator.learn(self._balanced(cfg, frame, hand), frame.stamp_s, "hand")
        if s.result.roi_px is not None:
            return
        behind = self._drop_behind_head(cfg, joints, frame)  # the followed person's: skeleton, else nearest
        if behind is None:
            return
        head = behind[0]
        vouched = any(dist(t.position_m, head) < 0.1 for t in
                      self.heads.current(frame.stamp_s, cfg.face.head_max_age_s))
        if vouched:
            u, v, z = s.cand
            face = face_pixels(frame.rgb, frame.K, np.asarray(head), u, v, z)
            self.calibrator.learn(self._balanced(cfg, frame, face), frame.stamp_s, "face")

    def _adapt(self, cfg: Config, frame: Frame, s: _Search, arms: Arms | None) -> None:
        """Tune the colour ranges only from inside the followed hand's own silhouette (its skin pixels
        and the holes between them, at its depth: a hand whose colour drifts), when it is a whole hand
        (not the tip of a region that may be a sleeve), confirmed, and on an arm when the skeleton can
        tell; before that, from a face the skeleton or the head finder vouches for. Never from
        clothing, an object or another person: those are outside the silhouette."""
        sc = cfg.skin
        # The face is sought among the depth band's pixels, not the skin ones: under a light that puts
        # the whole person outside the ranges (cool, dim) no skin is found at all, and that is when
        # the face must seed them.
        if not sc.adaptive.enabled or s.cand is None:
            return
        hyp = s.followed
        if hyp is not None and s.skin is not None:
            su, sv, _ = s.skin
            if hyp.extremity or not hyp.confirmed or (arms is not None and (hyp.arm_distance_m or 0.0) > 0.15):
                return
            stride = max(1, round(sc.stride * frame.shape[1] / 640))
            u0, v0, u1, v1 = hyp.bbox
            grid = np.zeros(((v1 - v0) // stride + 1, (u1 - u0) // stride + 1), np.uint8)
            grid[(sv[hyp.idx] - v0) // stride, (su[hyp.idx] - u0) // stride] = 1
            closed = cv2.morphologyEx(grid, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))  # the holes, not beyond
            u, v, z = s.cand
            # The band's pixels come in row-major order: the box's rows are one slice of them.
            a, b = np.searchsorted(v, (v0, v1 + 1))
            u, v, z = u[a:b], v[a:b], z[a:b]
            box = (u >= u0) & (u <= u1) & (np.abs(z - hyp.surface_z) < 0.05)
            bu, bv = u[box], v[box]
            inside = closed[(bv - v0) // stride, (bu - u0) // stride] > 0
            self.tuner.update(sc, self._balanced(cfg, frame, pixels_at(frame.rgb, bu[inside], bv[inside])))
            return
        if self.tuner.hand_updates > 0:
            return  # the hand's own colour, once learnt, is the better sample: the face only seeds
        heads = [t for t in self.heads.current(frame.stamp_s, cfg.face.head_max_age_s)
                 if t.source in ("skeleton", "shape") and t.position_m[2] > 0.3]
        if not heads:
            return
        head = heads[0].position_m
        r_px = frame.K[0, 0] * 0.06 / head[2]
        hu = frame.K[0, 0] * head[0] / head[2] + frame.K[0, 2]
        hv = frame.K[1, 1] * head[1] / head[2] + frame.K[1, 2]
        if s.cand is None:
            return
        u, v, z = s.cand
        sel = (np.abs(u - hu) < r_px) & (np.abs(v - hv) < r_px) & (np.abs(z - (head[2] - 0.08)) < 0.06)
        self.tuner.update(sc, self._balanced(cfg, frame, pixels_at(frame.rgb, u[sel], v[sel])), gate_scale=2.5,
                          pcts=(15.0, 85.0), source="face")

