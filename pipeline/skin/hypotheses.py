"""Hand hypotheses: skin regions become hand candidates, each with its shape and, if rejected, why.

A skin region (a Euclidean cluster of skin points) is not yet a hand:

- a region no longer than a hand (``hand.max_size_m``) is one candidate;
- a longer one is a hand joined to something by skin-coloured pixels (a bare forearm, a sleeve or
  shirt of skin colour): the hand is sought at its extremities. Geodesic distances on the region's
  voxel graph from its middle give its tips (accumulative geodesic extrema). A tip where the region
  goes on beyond what was seen (a non-skin surface at the same depth lies beyond it, outwards: the
  sleeve, the hair; a nearer surface hides it; or the border of the image or the search region) is
  not an end; a surface touching it from the side (the thigh beside a hanging fist) does not count.
  At a true end, the ``hand.length_m`` of surface nearest the tip is a candidate, if what lies
  behind it is a limb (narrower than ``hand.limb_width_m``), not the edge of a wider surface (a
  torso, a box). A flat one is an open hand, half of whose length is fingers: its palm centre is
  three quarters of the way from the tip (``open_palm_surface``), not at the median of what is seen
  (a fist's palm centre), and one of a thickness between the two is weighted between them (``fist_weight``);
- a flat region (thickness, once the sensor's noise is taken off, below ``hand.flat_ratio`` of its
  width) is a box face, a sheet or a wall: never a hand, whatever its size or where it is cut;
- a region hidden at one end (by a nearer surface, or the image border) is as long as what is seen
  and more: one already 60 % of a hand's length there is more than a hand (an upper arm going
  behind a box); a region's own nearer part (the rim of a tilted palm) hides nothing of it;
- one wider than a palm that one or two planes hold (``is_box``: a box seen at its corner, thick
  as a whole) is flat too, where the sensor's noise is small enough to see a fist's curvature;
- a tip of a longer region that lies on the faces of the box or sheet the region is (``box_faces``:
  planes at right angles, each wider than a palm every way) is a corner of it, flat too, however
  narrow the tip (a hand touching the box is in the region; a fist on it stands off its faces);
- a candidate whose outline is mostly a non-skin surface at its depth or a nearer one
  (``GoesOn.embedded``: a shirt's shade fold, a face between hair and neck, a palm laid flat on the
  chest) is marked: the identity step lets it go on being the followed hand (within the bare gate)
  but never start or take over a track unless a healthy skeleton hand vouches for it; so is a
  patchy one (``skin_cover``: less than ``COVER_MIN`` of its image box, at its depth, passes the
  colour test: skin-coloured clothing passes only where lit or shaded, a hand nearly all over);
- a candidate whose outline lies next to a nearer surface by more than ``OCCLUDED_MAX`` (its own
  region's nearer parts counted: the torso of a person in a skin-coloured shirt) goes on behind it:
  a limb whose hand is hidden (an elbow, the forearm bent behind the back), weaker evidence as an
  embedded one is (``goes_behind``);
- a candidate as wide as a face (``face.head.min_width_m``) and not flat is a face the head finder
  missed more often than a hand: weaker evidence too (``FACE_SIZED_DETAIL``);
- a flat candidate less than ``SLIVER_M`` across on the image is a sliver of a surface seen at a
  grazing angle (a box's top), too small for a hand however long it is in depth;
- where a healthy skeleton puts a hand that no candidate stands for, the region reaching it is split
  there (``skeleton_splits``): the hand merged with a skin-coloured sleeve or thigh;
- a forearm whose tip leads into a hand-sized region just beyond it (``leads_into``), and the
  fingers of a hand pointing at the camera lying over their palm just behind them
  (``fingers_in_front``), are not the hand: a depth step split them from it, and the hand records
  them as its own limb (``joined``: its own nearer part, which hides nothing of it).

Assumptions, stated where they are used: an adult hand (4-24 cm long, at most 17 cm wide), the
Kinect-class depth noise model (standard deviation 1.2 mm + 1.9 mm x (z - 0.4 m)^2, Nguyen et al.
2012) scaled by ``noise``, the sensor's own noise against it (measured on its images by the skin
node, ``depth.noise_scale``: a noise-free sensor has none to take off), and points sampled on the
stride grid of the depth band. All work is vectorised per region;
a frame has a handful of regions.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.sparse.csgraph import dijkstra

from pipeline.config import HandConfig
from pipeline.geometry import dist, median
from pipeline.skin.clusters import Clusters
from pipeline.skin.depth import KINECT_SIGMA_A_M, KINECT_SIGMA_B_M, KINECT_SIGMA_Z0_M

# Tips looked for per region. A person joined into one region by a skin-coloured shirt sticks out at
# both hands, both shoulders and the head's stub, and an object touching them adds its corners: at 4
# a hand could be the fifth and never become a candidate (suite seed 1 episode 22: the hand below a
# box it reached behind was lost for 33 frames to the other hand).
MAX_TIPS = 6
BAND_CUT_M = 0.03  # this near the depth band's limits, a candidate is cut by the band
CUT_LONG = "cut, and already"  # that verdict's detail: the skin node takes it back for the followed hand
CUT_MAX = 0.6  # a candidate cut by the image border that shows this much of a hand's length is more than one
CONTINUES_MAX = 0.3  # a tip more than this much attached to what goes on is not the end of anything
ATTACH_DEPTH_M = 0.035  # a non-skin neighbour this close in depth is the same surface (sleeve, hair)
ATTACH_CELLS = 2  # ... when within this many sampling-grid cells (a rolled cuff stands off the skin)
# ... and when it is a surface: at least this many of its 8 grid neighbours are non-skin at its depth
# too. Single pixels that fail the colour test (sensor noise on skin near a range limit, the shaded
# rim of a fist) are speckle on the skin, not a sleeve it goes on into.
SURFACE_MIN = 3
PIECE_MIN_M = 0.14  # a region this long that goes on at both ends is a piece of a limb, not a hand
PIECE_END = 0.6  # ... at each end, this share of the points goes on
OCCLUDER_M = 0.05  # a neighbour this much nearer the camera hides where the region goes on
FLAT_MIN_WIDTH_M = 0.12  # narrower than this, a flat surface may be a palm: flatness is not judged
BEYOND_COS = 0.3  # a neighbour lies beyond an end when its direction is within ~70 degrees of outward
EMBEDDED_MIN = 0.6  # a candidate whose outline is more than this a surface at its depth or nearer is embedded
EMBEDDED_DETAIL = "its outline is a surface at its depth: only a healthy skeleton hand can vouch for it"
# A hand is skin all over: of the surface at its depth (within COVER_DEPTH_M of its nearest and
# farthest points) inside its image box, at least COVER_MIN passes the colour test (a sleeve at the
# wrist or the torso behind a diagonal hand take a share of the box). Skin-coloured clothing passes
# only in its lit or shaded parts: a patch of it sits on a surface of its own depth that is largely
# not skin. Such a patch is weaker evidence, as an embedded one is.
COVER_MIN = 0.75
COVER_DEPTH_M = 0.02
PATCHY_DETAIL = ("patchy: much of the surface at its depth in its box is not skin (clothing?): only a healthy "
                 "skeleton hand can vouch for it")
# The followed hand's own colour is the best sample of this person's skin in this light: its
# chromaticity (``head.chroma``) moves little from frame to frame or between the two hands, while a
# skin-coloured shirt's or sleeve's differs (suite seed 1, 60 episodes, before the rule, against the
# followed hand's remembered colour: beyond 0.03, no hand candidate with no skeleton and 0.5 % with
# one, 40 % of those on the body and 27 % of the objects with no skeleton; at 0.02 a dark fist
# turning under a dim cool light crossed it; dark skin against a tan shirt is 0.04). A candidate
# farther than UNLIKE_RG from it (``node.HandColour.limit``) is weaker evidence, as a patchy one is.
UNLIKE_RG = 0.03
UNLIKE_DETAIL = ("unlike the hand followed until now (another colour: clothing?): only a healthy skeleton "
                 "hand can vouch for it")
# A hand is a free end: its outline meets the air, or surfaces at or behind its depth (the chest it
# lies in front of). A limb whose hand is out of sight goes on behind a nearer surface (the elbow of
# an arm bent behind the back, its forearm hidden by the torso; an upper arm going behind a box): a
# share of its outline lies next to a surface more than OCCLUDER_M nearer, that candidate's own points
# left out and every other one counted, its own region's too (the torso of a person whose shirt is
# skin-coloured). Measured before the rule (suite seed 1, 60 episodes, every valid candidate with no
# skeleton): hands 1 % beyond a fifth of their outline (followed ones 0.2 %, their 99th percentile
# 0.03), candidates on the body 18 % (the followed ones, the false followers, 59 %). A candidate
# beyond OCCLUDED_MAX is weaker evidence, as a patchy one is.
OCCLUDED_MAX = 0.2
OCCLUDED_DETAIL = ("goes on behind a nearer surface (a limb whose hand is hidden?): only a healthy skeleton hand "
                   "can vouch for it")
# A head is a round solid as wide as a face; a hand is narrower (a fist 8-10 cm, an open palm 8-10 cm
# and flat). A face the head finder misses (seen from the side, its shoulders no wider than the
# head: a crouching or turning person) is otherwise a hand-sized candidate. Measured before the rule
# (suite seeds 1 and 2, 60 episodes each, every valid candidate): as wide as the narrowest face
# (``face.head.min_width_m``) and not flat, 0.6 % of the hand candidates, every one with a healthy
# skeleton there, and 23 of the 52 face candidates, none with one. Such a candidate is weaker evidence,
# as an embedded one is (``Hypothesis.face_sized``, set by the skin node).
FACE_SIZED_DETAIL = ("as wide as a face and not flat (a face seen from the side?): only a healthy skeleton "
                     "hand can vouch for it")
PIECE_DETAIL = "it goes on at both ends (no free end): only a healthy skeleton hand can vouch for it"
# On no surface as wide as a body once the floor is taken off (``attach.Bodies``): a thing on a stand or
# on the floor. Asked only with no healthy skeleton.
APART_DETAIL = ("on no surface as wide as a body, the floor taken off (a thing on a stand?): only a healthy "
                "skeleton hand can vouch for it")
# Skin's chromaticity lies in a narrow band, the skin locus, for every tone and under every common
# light from horizon sunlight to daylight: melanin and blood and the light's colour temperature all
# move it along the band, not out of it (Soriano, Martinkauppi, Huovinen and Laaksonen, "Adaptive
# skin color modeling using the skin locus for selecting training pixels", Pattern Recognition 36(3),
# 2003: g between two parabolas in r, measured from faces). A pixel colour test is a box in another
# space, and lets through a red shirt's shaded folds 0.03-0.07 below the band. The band was measured
# on one camera; the margin, LOCUS_MARGIN, allows for another's (suite seeds 1 and 4, 60 episodes
# each: no hand candidate without a skeleton beyond 0.02 of it, the largest 0.011; of the candidates
# on the body 8 and 27 % beyond 0.03; the ten tones of the Monk skin tone scale, lit 25 % warmer or
# cooler, within 0.015). A candidate farther than that is weaker evidence, as a patchy one is. A face
# seen off the band says this light or this camera puts skin off it: then it judges nothing
# (``node._locus_judges``).
LOCUS_UPPER = (-1.3767, 1.0743, 0.1452)  # g <= a r^2 + b r + c
LOCUS_LOWER = (-0.776, 0.5601, 0.1766)  # g >= ...
LOCUS_MARGIN = 0.03
LOCUS_DETAIL = ("off the skin locus: a colour skin does not take under any common light (clothing?): only a "
                "healthy skeleton hand can vouch for it")


def off_locus(rg: np.ndarray) -> float:
    """How far (in g) a chromaticity (r, g) lies outside the skin locus; 0 inside it."""
    r, g = float(rg[0]), float(rg[1])
    hi = (LOCUS_UPPER[0] * r + LOCUS_UPPER[1]) * r + LOCUS_UPPER[2]
    lo = (LOCUS_LOWER[0] * r + LOCUS_LOWER[1]) * r + LOCUS_LOWER[2]
    return max(lo - g, g - hi, 0.0)


def beyond_locus(rg: np.ndarray) -> bool:
    """Is a chromaticity farther off the skin locus than ``LOCUS_MARGIN``?"""
    return off_locus(rg) > LOCUS_MARGIN


def depth_sigma_m(z_m: float, noise: float = 1.0) -> float:
    """Kinect-class depth noise (standard deviation) at ``z_m``, times ``noise`` (the sensor's own
    against that model: ``depth.noise_scale``; 0 for a noise-free one)."""
    return noise * (KINECT_SIGMA_A_M + KINECT_SIGMA_B_M * max(z_m - KINECT_SIGMA_Z0_M, 0.0) ** 2)


@dataclass
class Hypothesis:
    """One hand candidate of a frame (mutable while the node scores it)."""

    idx: np.ndarray  # indices into the frame's skin points
    position: np.ndarray  # palm-centre estimate (3,)
    surface_z: float  # median depth of its visible surface
    size: np.ndarray  # extents along its principal axes, metres, largest first
    thickness_m: float  # smallest-axis spread after the sensor noise
    width_sd_m: float  # spread along the second axis
    bbox: tuple[int, int, int, int]
    cut: bool  # touches the image border or the depth band's limits: its true size is unknown
    extremity: bool  # the tip of a larger region
    region: int
    reason: str | None = None  # why it is not a hand (None: it may be)
    detail: str | None = None  # the reason in more words, for the operator
    head: bool = False
    track: int | None = None
    confirmed: bool = False
    arm_distance_m: float | None = None
    # A whole region judged a limb with its hand end out of sight (no free end, a piece going on at
    # both ends, or hidden at one end and already long), no wider than a limb: the identity step keeps
    # the verdict on what is later seen inside it (``identity.Limb``).
    limb: bool = False
    joined: tuple[int, ...] = ()  # regions of the limb that leads into it (``leads_into``): one limb with it
    # A tip's: how wide its region is just behind it (``Tip.width_behind_m``; None: not a tip, 0: not
    # measured, too little behind it). The identity step holds back a region's wider ends by it
    # (``identity.end_verdicts``: an elbow, a shirt's corner; the hand ends in a wrist).
    width_behind_m: float | None = None
    # Its outline is a surface at its depth or nearer: it may go on being followed, never start a
    # track. Asked only when the identity step needs it (``embedded_fn``, measured then).
    embedded_fn: Callable[[], str | None] | None = None  # why it is embedded (None: it is not)
    _embedded: bool | None = None
    _weakness: str | None = None
    # The skin share of the surface at its depth in its image box (``COVER_MIN``), measured when asked.
    cover_fn: Callable[[], float] | None = None
    _patchy: bool | None = None
    rg_fn: Callable[[], np.ndarray] | None = None  # its median chromaticity (``head.chroma``)
    # Is its colour off the skin locus (``LOCUS_MARGIN``)? None: not judged (a face seen off it).
    locus_fn: Callable[[], bool] | None = None
    # Is its colour unlike the followed hand's (``UNLIKE_RG``)? None: no hand's colour is known.
    unlike_fn: Callable[[], bool] | None = None
    # Does it go on behind a nearer surface (``OCCLUDED_MAX``)? None: not judged.
    behind_fn: Callable[[], bool] | None = None
    # Is it on no surface as wide as a body, the floor taken off (``attach.Bodies.apart``)? None: not
    # judged (a healthy skeleton says which arm is whose).
    apart_fn: Callable[[], bool] | None = None
    face_sized: bool = False  # as wide as a face and not flat (``FACE_SIZED_DETAIL``)
    # An extremity's two palm estimates, kept so that the followed hand's open-or-fist weight can be
    # taken over its last frames (``OpenOrFist``), not this one alone: the open hand's palm
    # (``open_palm_surface``), the median of what is seen (a fist's), and the variance that weighs them.
    open_position: np.ndarray | None = None
    fist_position: np.ndarray | None = None
    excess_var_m2: float = 0.0  # thinnest-axis variance less the sensor's (signed: noise can make it < 0)

    @property
    def patchy(self) -> bool:
        """Skin in parts only (``COVER_MIN``): clothing that passes the colour test where lit or shaded."""
        if self._patchy is None:
            self._patchy = self.cover_fn is not None and self.cover_fn() < COVER_MIN
        return self._patchy

    @patchy.setter
    def patchy(self, value: bool) -> None:
        self._patchy = value

    @property
    def embedded(self) -> bool:
        """Weaker evidence than a hand in the air: as wide as a face, patchy, off the skin locus, unlike
        the followed hand, going on behind a nearer surface, its outline a surface at its depth, or
        on no surface as wide as a body (``apart_fn``)."""
        if self._embedded is None:
            why = (FACE_SIZED_DETAIL if self.face_sized else PATCHY_DETAIL if self.patchy
                   else LOCUS_DETAIL if self.locus_fn is not None and self.locus_fn()
                   else UNLIKE_DETAIL if self.unlike_fn is not None and self.unlike_fn()
                   else OCCLUDED_DETAIL if self.behind_fn is not None and self.behind_fn()
                   else self.embedded_fn() if self.embedded_fn is not None else None)
            if why is None and self.apart_fn is not None and self.apart_fn():
                why = APART_DETAIL
            self._embedded, self._weakness = why is not None, why
            if why is not None and self.reason is None and self.detail is None:
                self.detail = why
        return self._embedded

    @embedded.setter
    def embedded(self, value: bool) -> None:
        self._embedded = value

    @property
    def weakness(self) -> str | None:
        """Why it is weaker evidence (the first of ``embedded``'s tests that holds, in words); None
        where it is not, or where it was only set so."""
        return self._weakness if self.embedded else None


def principal(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robust extents (5-95 % range) along the principal axes, the axes (columns) and the standard
    deviations along them; largest first."""
    q = points.astype(np.float64) - points.mean(axis=0)
    if q.shape[0] < 3:
        return np.zeros(3), np.eye(3), np.zeros(3)
    w, vecs = np.linalg.eigh(q.T @ q / q.shape[0])
    w, vecs = w[::-1], vecs[:, ::-1]
    return robust_extent(q @ vecs), vecs, np.sqrt(np.maximum(w, 0.0))


def robust_extent(a: np.ndarray) -> np.ndarray:
    """The 5-95 % range of ``a`` along its first axis (order statistics: cheaper than np.percentile)."""
    n = a.shape[0]
    k5, k95 = int(0.05 * (n - 1)), int(0.95 * (n - 1))
    part = np.partition(a, (k5, k95), axis=0)
    return part[k95] - part[k5]


def thickness(sd: np.ndarray, z_m: float, noise: float = 1.0) -> float:
    """Spread across the thinnest axis with the sensor's depth noise taken off."""
    return float(np.sqrt(max(sd[2] ** 2 - depth_sigma_m(z_m, noise) ** 2, 0.0)))


def is_flat(size: np.ndarray, sd: np.ndarray, z_m: float, cfg: HandConfig, noise: float = 1.0) -> bool:
    """A surface that is wide and, for its width, has no thickness: a box face, a sheet, a wall.
    An open palm is flat too, but never wider than ``FLAT_MIN_WIDTH_M``: below that nothing is judged."""
    width_sd = float(sd[1])
    if size[1] < FLAT_MIN_WIDTH_M or width_sd <= 0:
        return False
    return thickness(sd, z_m, noise) < cfg.flat_ratio * width_sd


PLANES_SHARE = 0.85  # two planes this much of a wide candidate's points lie on: the faces of a box
PLANE_TRIES = 48
BOX_FACES = 3  # a box seen from above at a corner shows three faces, at right angles to each other
SQUARE_COS = float(np.sin(np.radians(20.0)))  # two faces' normals: at most this |cos| (90 +- 20 degrees)
# A region split at the skeleton's hand is a box when faces at right angles hold at least this share
# of it: most of it, not all, as a hand or forearm touching the box joins it in one region.
BOX_REGION_SHARE = 0.5
BOX_MAX_TOL_M = 0.01  # beyond this noise (about 1.6 m away) a fist's curvature no longer shows to a plane fit


Plane = tuple[np.ndarray, np.ndarray]  # a point on it and its unit normal


def _best_plane(p: np.ndarray, tol: float, rng: np.random.Generator, square_to: Sequence[Plane] = ()) -> Plane | None:
    """The plane (RANSAC over random point triplets, all at once) through most of ``p``; with
    ``square_to``, the best of those at right angles (90 +- 20 degrees) to each of those planes."""
    tri = p[rng.integers(0, p.shape[0], (PLANE_TRIES, 3))]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1)
    ok = norm > 1e-9
    if not ok.any():
        return None
    n, tri = n[ok] / norm[ok, None], tri[ok]
    if square_to:
        sq = np.all(np.abs(n @ np.array([f[1] for f in square_to]).T) <= SQUARE_COS, axis=1)
        if not sq.any():
            return None
        n, tri = n[sq], tri[sq]
    sub = p[:: max(1, p.shape[0] // 400)]  # the planes are scored on a few hundred points
    d = np.abs((sub[None, :, :] - tri[:, None, 0, :]) @ n[:, :, None])[..., 0]  # (tries, M)
    best = int(np.argmax((d < tol).sum(axis=1)))
    return tri[best, 0], n[best]


def _on(p: np.ndarray, plane: Plane | None, tol: float) -> np.ndarray:
    if plane is None:
        return np.zeros(p.shape[0], dtype=bool)
    return np.abs((p - plane[0]) @ plane[1]) < tol


def _box_tol(z_m: float, noise: float = 1.0) -> float:
    return max(2.5 * depth_sigma_m(z_m, noise), 0.005)


def box_planes(p: np.ndarray, z_m: float, most: int = 2, square: bool = False,
               share: float = PLANES_SHARE, noise: float = 1.0) -> list[Plane] | None:
    """The planes (at most ``most``) that hold at least ``share`` of ``p`` (nearly all unless told),
    within the sensor's noise: the faces of a box seen at a corner; None when they do not (a fist or
    a palm is curved: each plane holds a band of it), or where the sensor's noise is too large
    (``BOX_MAX_TOL_M``) for a plane fit to see a fist's curvature. ``square``: each plane after the
    first is the best one at right angles (90 +- 20 degrees) to those found, and the search ends
    where there is none (a torso or a skin-coloured shirt can be held by a few planes too, but not
    by faces at right angles)."""
    tol = _box_tol(z_m, noise)
    if p.shape[0] < 30 or tol > BOX_MAX_TOL_M:
        return None
    q = p.astype(np.float64)
    rng = np.random.default_rng(p.shape[0])  # reproducible: the same points, the same verdict
    planes: list[Plane] = []
    rest, held = q, 0
    for _ in range(most):
        if rest.shape[0] < 3 or held >= PLANES_SHARE * q.shape[0]:
            break
        # Each further face at right angles to those found (a box's faces are): the best such plane,
        # not the best plane, which may be a patch of something else the region holds.
        plane = _best_plane(rest, tol, rng, planes if square else ())
        if square and plane is None:
            break  # nothing at right angles to the faces found: no further face of the same box
        on = _on(rest, plane, tol)
        held += int(on.sum())
        rest = rest[~on]
        if plane is not None:
            planes.append(plane)
    return planes if held >= share * q.shape[0] else None


CORNER_DETAIL = "on the faces of the box or sheet its region is: a corner of it"


def box_faces(p: np.ndarray, whole: Hypothesis, noise: float = 1.0) -> list[Plane]:
    """The faces of the box (or sheet) a region longer than a hand is, if it is one: planes at right
    angles that hold at least half of it (``BOX_REGION_SHARE``; a hand or an arm touching the box is
    in the same region), keeping only faces wider than a palm every way (``FLAT_MIN_WIDTH_M``), and
    at least two of them, or one where the region is flat as a whole (a sheet). A person's limbs
    and body joined in one skin-coloured region can be held by planes at right angles too, but
    strips of them (a forearm, a hand), not faces a palm wide both ways. Empty: not a box."""
    if whole.size[1] < FLAT_MIN_WIDTH_M:
        return []
    planes = box_planes(p, whole.surface_z, BOX_FACES, square=True, share=BOX_REGION_SHARE, noise=noise)
    if planes is None:
        return []
    q = p.astype(np.float64)
    tol = _box_tol(whole.surface_z, noise)
    faces = [pl for pl in planes if (on := _on(q, pl, tol)).sum() >= 3 and principal(q[on])[0][1] >= FLAT_MIN_WIDTH_M]
    return faces if len(faces) >= 2 or (len(faces) == 1 and whole.reason == "flat") else []


def is_box(p: np.ndarray, z_m: float, noise: float = 1.0) -> bool:
    """Do one or two planes hold nearly all of ``p`` (``box_planes``)? Judged only on candidates
    wider than a palm (``FLAT_MIN_WIDTH_M``), as flatness is."""
    return box_planes(p, z_m, noise=noise) is not None


def on_planes(p: np.ndarray, planes: list[Plane], z_m: float, noise: float = 1.0) -> float:
    """The share of ``p`` that lies on any of ``planes`` (within the sensor's noise at ``z_m``)."""
    tol = _box_tol(z_m, noise)
    q = p.astype(np.float64)
    on = np.zeros(q.shape[0], dtype=bool)
    for pl in planes:
        on |= _on(q, pl, tol)
    return float(on.mean()) if q.shape[0] else 0.0


@dataclass
class GoesOn:
    """Where a region goes on beyond what was seen, per point: ``edge`` (the image or search-region
    border, or a nearer surface hiding it: it may go on behind that in any direction) or
    ``attached`` to a non-skin surface at its depth, which lies towards ``offset`` (summed grid
    offsets of those neighbours, u and v). A same-depth surface makes an end go on only when it lies
    beyond that end, outwards: a cuff or the hair lies beyond the skin; a fist hanging beside the
    thigh touches the trousers from the side and is still a free end."""

    edge: np.ndarray
    attached: np.ndarray
    offset: np.ndarray  # (N, 2) float32
    boundary: np.ndarray | None = None  # on the region's outline (None: unknown, every point)
    occluded: np.ndarray | None = None  # a nearer surface beside it (None: unknown, nowhere)

    def embedded(self, sel: np.ndarray) -> bool:
        """Is the outline of the points ``sel`` mostly a non-skin surface at its depth or a nearer one:
        a patch of a surface (a shade fold of a shirt), the stub of an arm between its sleeve and the
        torso, a palm laid flat on the chest; not a hand standing free in the air?"""
        b = self.boundary[sel] if self.boundary is not None else np.ones(sel.size, dtype=bool)
        held = self.attached[sel] if self.occluded is None else self.attached[sel] | self.occluded[sel]
        return bool(b.sum() >= 4 and float(held[b].mean()) > EMBEDDED_MIN)

    @staticmethod
    def of(x: GoesOn | np.ndarray) -> GoesOn:
        if isinstance(x, GoesOn):
            return x
        b = np.asarray(x, dtype=bool)  # direction unknown: it goes on in every direction
        return GoesOn(b, b, np.zeros((b.size, 2), np.float32))

    def beyond(self, sel: np.ndarray, outward_uv: np.ndarray) -> np.ndarray:
        """Per point of ``sel``: does the region go on in the image direction ``outward_uv``?"""
        o = self.offset[sel]
        along = o @ outward_uv.astype(np.float32)
        return self.edge[sel] | (self.attached[sel] & (along > BEYOND_COS * np.linalg.norm(o, axis=1)))


def image_direction(p: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Unit image direction (u, v) of a small 3D displacement ``d`` at point ``p`` (pinhole, any
    focal length: only the direction is kept)."""
    z = max(float(p[2]), 1e-6)
    uv = np.array([d[0] - p[0] * d[2] / z, d[1] - p[1] * d[2] / z])
    n = float(np.linalg.norm(uv))
    return uv / n if n > 1e-9 else uv


@dataclass
class BandGrid:
    """The depth band on its sampling grid, built once per search over the searched rectangle: per
    cell, the depth of a non-skin pixel (0: none) and of any pixel (inf: none); padded by
    ``ATTACH_CELLS`` all round. Cell (cu, cv) of the image is ``[cv - ov + c, cu - ou + c]``."""

    other: np.ndarray
    near: np.ndarray
    stride: int
    ou: int = 0  # the grid's first cell column and row in the image
    ov: int = 0

    @staticmethod
    def of(band_u: np.ndarray, band_v: np.ndarray, band_z: np.ndarray, band_skin: np.ndarray,
           shape: tuple[int, int], stride: int, roi: tuple[int, int, int, int] | None = None) -> BandGrid:
        """``roi`` (u0, v0, u1, v1): the rectangle the band was sampled in (None: the whole image);
        nothing outside it is band, so the grid need not cover more."""
        c = ATTACH_CELLS
        u0, v0, u1, v1 = roi if roi is not None else (0, 0, shape[1], shape[0])
        ou, ov = u0 // stride, v0 // stride
        gh, gw = (v1 - 1) // stride - ov + 1 + 2 * c, (u1 - 1) // stride - ou + 1 + 2 * c
        # Flat cell indices (each band pixel has its own cell): cheaper than indexing on two axes.
        cell = (band_v // stride + (c - ov)) * gw + (band_u // stride + (c - ou))
        other = np.zeros((gh, gw), dtype=np.float32)
        ns = ~band_skin
        other.ravel()[cell[ns]] = band_z[ns]
        near = np.full((gh, gw), np.inf, dtype=np.float32)
        near.ravel()[cell] = band_z
        return BandGrid(other, near, stride, ou, ov)


def skin_cover(u: np.ndarray, v: np.ndarray, z: np.ndarray, band_u: np.ndarray, band_v: np.ndarray,
               band_z: np.ndarray, band_skin: np.ndarray) -> float:
    """The share of the depth band's pixels (``band_*``, in row-major order as sampled) inside the
    image box of the skin points (u, v, z), at their depth (``COVER_DEPTH_M`` beyond their nearest
    and farthest), that are skin (``COVER_MIN``). With ``skin.depth_first: false`` the band holds the
    skin pixels only: nothing is patchy then."""
    if u.size == 0:
        return 0.0
    # The band's pixels come in row-major order: the box's rows are one slice of them.
    a, b = np.searchsorted(band_v, (int(v.min()), int(v.max()) + 1))
    bu, bz = band_u[a:b], band_z[a:b]
    at = (bu >= int(u.min())) & (bu <= int(u.max())) & (bz >= float(z.min()) - COVER_DEPTH_M) \
        & (bz <= float(z.max()) + COVER_DEPTH_M)
    n = int(np.count_nonzero(at))
    return float(np.count_nonzero(at & band_skin[a:b])) / n if n else 0.0


def _surface(other: np.ndarray) -> np.ndarray:
    """``other`` (non-skin depth per grid cell, 0: none) keeping only the cells that are part of a
    surface: ``SURFACE_MIN`` of their 8 neighbours are non-skin within ``ATTACH_DEPTH_M`` of them."""
    h, w = other.shape
    p = np.zeros((h + 2, w + 2), dtype=other.dtype)  # np.pad(other, 1), without its generic set-up
    p[1:-1, 1:-1] = other
    support = np.zeros(other.shape, dtype=np.uint8)
    for dv in (-1, 0, 1):
        for du in (-1, 0, 1):
            if du or dv:
                n = p[1 + dv:1 + dv + h, 1 + du:1 + du + w]
                support += (n > 0) & (np.abs(n - other) < ATTACH_DEPTH_M)
    return np.where((other > 0) & (support >= SURFACE_MIN), other, 0.0).astype(np.float32)


_OFFSETS_DUV: dict[int, np.ndarray] = {}


def _offsets(c: int, width: int) -> np.ndarray:
    """Flat offsets, in a window ``width`` cells wide, of the neighbours within ``c`` cells (the
    centre left out); their (du, dv) in ``_OFFSETS_DUV[c]``."""
    if c not in _OFFSETS_DUV:
        _OFFSETS_DUV[c] = np.array([(du, dv) for dv in range(-c, c + 1) for du in range(-c, c + 1) if du or dv],
                                   dtype=np.float32)
    duv = _OFFSETS_DUV[c].astype(np.intp)
    return duv[:, 1] * width + duv[:, 0]


def attached_points(u: np.ndarray, v: np.ndarray, z: np.ndarray,
                    grid: BandGrid) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For each skin point (u, v, z) of a region: does the surface go on next to it (within
    ``ATTACH_CELLS`` on the sampling grid) beyond what the region shows, and towards where? Either a
    non-skin surface at the same depth (a sleeve, hair: the region continues in another colour) or a
    nearer one (an occluder: the region continues behind it, as a forearm whose hand is behind the
    back). Returns, per point, same-depth attachment, occlusion, the summed grid offsets (du, dv) of
    the same-depth neighbours, and whether it lies on the outline (a grid cell within
    ``ATTACH_CELLS`` holds none of the points)."""
    c, stride = ATTACH_CELLS, grid.stride
    if u.size == 0:
        z0 = np.zeros(0, dtype=bool)
        return z0, z0, np.zeros((0, 2), np.float32), z0
    # The window of the grid around the region (padded coordinates: cell + c).
    g0u, g0v = int(u.min()) // stride - grid.ou, int(v.min()) // stride - grid.ov
    g1u, g1v = int(u.max()) // stride - grid.ou + 2 * c + 1, int(v.max()) // stride - grid.ov + 2 * c + 1
    other = _surface(grid.other[g0v:g1v, g0u:g1u])
    near = grid.near[g0v:g1v, g0u:g1u].copy()
    gu, gv = u // stride - grid.ou - g0u + c, v // stride - grid.ov - g0v + c
    near[gv, gu] = np.inf  # the region's own nearer part (the rim of a tilted palm) hides nothing of it
    own = np.zeros(other.shape, dtype=np.uint8)
    own[gv, gu] = 1
    # Only the outline can touch anything: a cell of the region holds none of the band's other pixels.
    # (Single cells the colour test missed inside it are holes of speckle, not its outline: closed first.)
    closed = cv2.morphologyEx(own, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    outline = cv2.erode(closed, np.ones((2 * c + 1, 2 * c + 1), np.uint8))[gv, gu] == 0
    k = np.flatnonzero(outline)
    ku, kv, kz = gu[k], gv[k], z[k]
    # Every neighbour offset at once: (outline points, offsets) gathers on the flat window.
    cells = (kv * other.shape[1] + ku)[:, None] + _offsets(c, other.shape[1])[None, :]
    n = other.ravel()[cells]
    hit = (n > 0) & (np.abs(n - kz[:, None]) < ATTACH_DEPTH_M)
    k_same = hit.any(axis=1)
    k_off = hit.astype(np.float32) @ _OFFSETS_DUV[c]  # sums of small integers: exact in float32
    k_hidden = (near.ravel()[cells] < (kz - OCCLUDER_M)[:, None]).any(axis=1)
    same = np.zeros(u.shape, dtype=bool)
    hidden = np.zeros(u.shape, dtype=bool)
    off = np.zeros((u.size, 2), np.float32)
    same[k], hidden[k], off[k] = k_same, k_hidden, k_off
    return same, hidden, off, outline


@dataclass
class Tip:
    """An extremity of a region: the voxels within ``hand.length_m`` of its tip, how wide the region
    is behind that, and how much of the tip itself continues beyond what was seen."""

    voxels: np.ndarray  # global voxel indices
    width_behind_m: float
    continues: float  # share of the points at the tip that go on (a sleeve, hair, the border)


def extremities(cl: Clusters, k: int, goes_on: Callable[[np.ndarray, np.ndarray, np.ndarray], float],
                cfg: HandConfig) -> list[Tip]:
    """Tips of region ``k``: accumulative geodesic extrema (Plagemann et al. 2010) from the region's
    middle, on its voxel graph. ``goes_on(voxels, at, outward)`` is the share of the points of those
    (global) voxels where the region goes on beyond what was seen, outwards (the 3D direction
    ``outward`` at point ``at``)."""
    assert cl.centroids is not None and cl.voxel_points is not None
    assert cl.voxel_label is not None
    vox = np.flatnonzero(cl.voxel_label == k)
    g = cl.graph  # searched from the region's voxels, on the whole frame's graph: they reach only it
    n = vox.size
    if n < 3:
        return []
    cent = cl.centroids[vox]
    weight = cl.voxel_points[vox].astype(np.float64)
    mid = int(np.argmin(np.linalg.norm(cent - (weight[:, None] * cent).sum(axis=0) / weight.sum(), axis=1)))
    d = dijkstra(g, directed=True, indices=vox[mid])[vox]
    d = np.where(np.isfinite(d), d, 0.0)
    from_mid = d.copy()
    tips: list[Tip] = []
    L = cfg.length_m
    reach = min(L, 0.5 * float(from_mid.max()))
    for _ in range(2 * MAX_TIPS):
        t = int(np.argmax(d))
        # An extremity sticks out from the middle by a hand's length, or, in a region too short for
        # that (a forearm and its hand, 20-32 cm), by half the region's reach (its two ends); and it
        # is most of a hand's length from the tips already found.
        if len(tips) == MAX_TIPS or d[t] < 0.6 * L or from_mid[t] < reach:
            break
        # Searched no farther than d's largest value (d[t]), or the patch and the band behind it:
        # beyond that min(d, dt) is d and no test looks, so the answers are those of the full search
        # (a region of a skin-coloured shirt has thousands of voxels, searched a dozen times).
        dt = dijkstra(g, directed=True, indices=vox[t], limit=max(float(d[t]), L + 0.05))[vox]
        if from_mid[dt <= 0.03].max() > from_mid[t] + 0.005:
            # Not a geodesic extremum (the side of a limb, farther along it goes on): not a tip.
            d = np.minimum(d, np.where(np.isfinite(dt), dt, np.inf))
            continue
        patch = dt <= L
        behind = (dt > L) & (dt <= L + 0.05)
        at_tip = dt <= 0.04
        width = float(principal(cent[behind])[0][0]) if behind.sum() >= 3 else 0.0
        tip_c = (weight[at_tip, None] * cent[at_tip]).sum(axis=0) / max(weight[at_tip].sum(), 1.0)
        back = (dt > 0.04) & (dt <= L)
        outward = tip_c - cent[back].mean(axis=0) if back.any() else tip_c - cent[mid]
        cont = goes_on(vox[at_tip], tip_c, outward)
        tips.append(Tip(vox[patch], width, cont))
        d = np.minimum(d, np.where(np.isfinite(dt), dt, np.inf))
    return tips


OPEN_FLAT_M = 0.007  # a surface thinner than this (sensor noise taken off) is flat: an open hand or a plane
PALM_ALONG = 0.75  # an open hand's palm centre lies this share of its length from the fingertips
# Open or fist, from an extremity's thickness with the sensor noise taken off (``fist_weight``): at
# every distance measured, open hands' tips are 0-5 mm thick (median 3-5 mm), fists' 7-12 mm (10th
# percentile 7 mm, 6 mm beyond 2.3 m), so the classes meet near OPEN_AT_M. Where they overlap a
# hard limit puts the palm centre on the wrong estimate (3-5 cm off) for every candidate on the
# wrong side; the mean of the two estimates, weighted by where the thickness lies on a ramp
# OPEN_RAMP_M either side, is never more than half of that off (the estimate that minimises the
# expected error when both are equally likely).
OPEN_AT_M = 0.006
OPEN_RAMP_M = 0.002


def fist_weight(thickness_m: float) -> float:
    """How much of a fist (1) or an open hand (0) an extremity of this thickness is (``OPEN_AT_M``)."""
    return float(np.clip(0.5 + (thickness_m - OPEN_AT_M) / (2 * OPEN_RAMP_M), 0.0, 1.0))


def open_palm_surface(p: np.ndarray, body_m: np.ndarray) -> np.ndarray | None:
    """Where an open hand's palm is on its visible surface, for an extremity whose points are ``p``
    and whose region goes on towards ``body_m`` (the wrist side): half of an open hand's length is
    fingers, so the median of what is seen lies well ahead of the palm; the palm centre is
    ``PALM_ALONG`` of the way from the tip (the end away from the body). None for fewer than 3 points."""
    if p.shape[0] < 3:
        return None
    q = p.astype(np.float64)
    med = median(q)
    axis = principal(q)[1][:, 0]
    if float((body_m - med) @ axis) < 0:
        axis = -axis  # along the hand towards the wrist
    s = (q - med) @ axis
    return med + (float(s.min()) + PALM_ALONG * float(s.max() - s.min())) * axis


OPEN_WINDOW = 5  # the followed hand's open-or-fist weight pools its thickness over this many frames ...
OPEN_WINDOW_S = 0.3  # ... seen within this long (a hand opens or closes in a few tenths of a second)


class OpenOrFist:
    """How open the followed hand is, from the thickness of its last ``OPEN_WINDOW`` frames rather
    than this one's. Far away one frame's thickness is noisy (its variance is estimated from a few
    hundred points whose depth noise is most of it), and the palm centre would move frame to frame
    between the open and the fist estimate; the mean of the variances is the same test on more
    points. A new track starts afresh."""

    def __init__(self) -> None:
        self.track: int | None = None
        self.seen: list[tuple[float, float]] = []  # (stamp, excess variance) of the followed track

    def reset(self) -> None:
        self.track, self.seen = None, []

    def place(self, t: float, track: int | None, h: Hypothesis) -> np.ndarray:
        """The palm centre of ``h``, the followed hand of track ``track`` at ``t``."""
        if track != self.track:
            self.track, self.seen = track, []
        if h.open_position is None or h.fist_position is None:
            return h.position  # not an extremity (or no open estimate): its own estimate stands
        self.seen = [s for s in self.seen[-(OPEN_WINDOW - 1):] if t - s[0] <= OPEN_WINDOW_S] + [(t, h.excess_var_m2)]
        pooled = sum(v for _, v in self.seen) / len(self.seen)
        w = fist_weight(float(np.sqrt(max(pooled, 0.0))))
        return h.open_position + w * (h.fist_position - h.open_position)


def palm_centre(surface_m: np.ndarray, offset_m: float) -> np.ndarray:
    """Move a visible-surface point ``offset_m`` farther along its camera ray, to the palm centre."""
    n = float(np.linalg.norm(surface_m))
    return surface_m if n == 0 else surface_m * (1.0 + offset_m / n)


# Seen from any side, a hand is at least as thick as itself: edge-on, a flat hand is 2 cm or more across
# on the image. Less (at its depth, the sampling grid not counted) is a sliver of a surface seen at a
# grazing angle (the top of a box with the camera at its height), however long it is in depth; such a
# sliver is a patch of a plane, flat in 3D (thinner than OPEN_FLAT_M), and only flat ones are measured.
SLIVER_M = 0.01


def image_across_m(p: np.ndarray) -> float:
    """How wide points ``p`` (camera frame) are across on the image, in metres at their mean depth:
    the robust (5-95 %) extent of their image positions along the narrower image axis (the 2 x 2
    covariance's minor axis, in closed form)."""
    n = p.shape[0]
    if n < 3:
        return 0.0
    z = p[:, 2]
    scale = np.float32(z.mean()) / np.maximum(z, np.float32(1e-6))
    x, y = p[:, 0] * scale, p[:, 1] * scale  # the image plane, scaled to metres at their depth
    x, y = x - x.mean(), y - y.mean()
    sxx, syy, sxy = float(x @ x), float(y @ y), float(x @ y)
    theta = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)  # the wider axis
    return float(robust_extent(y * np.float32(np.cos(theta)) - x * np.float32(np.sin(theta))))  # across it


def _hypothesis(idx: np.ndarray, pts: np.ndarray, u: np.ndarray, v: np.ndarray, shape: tuple[int, int],
                region: int, extremity: bool, cfg: HandConfig, offset_m: float,
                band_m: tuple[float, float] = (0.0, np.inf), noise: float = 1.0) -> Hypothesis:
    p = pts[idx]
    size, _, sd = principal(p)
    surface = median(p).astype(np.float64)
    cu, cv = u[idx], v[idx]
    h, w = shape
    b = cfg.border_px
    bbox = (int(cu.min()), int(cv.min()), int(cu.max()), int(cv.max()))
    cut = bbox[0] <= b or bbox[1] <= b or bbox[2] >= w - 1 - b or bbox[3] >= h - 1 - b
    # The depth band cuts too: a floor or a wall at its far limit ends there, not where it ends.
    zs = p[:, 2]
    cut = cut or float(zs.max()) >= band_m[1] - BAND_CUT_M or float(zs.min()) <= band_m[0] + BAND_CUT_M
    z = float(surface[2])
    hyp = Hypothesis(idx, palm_centre(surface, offset_m), z, size, thickness(sd, z, noise), float(sd[1]), bbox,
                     bool(cut), extremity, region, excess_var_m2=float(sd[2] ** 2 - depth_sigma_m(z, noise) ** 2))
    if is_flat(size, sd, z, cfg, noise):
        hyp.reason, hyp.detail = "flat", f"{100 * hyp.thickness_m:.1f} cm thick over {100 * size[1]:.0f} cm"
    elif size[1] >= FLAT_MIN_WIDTH_M and size[0] <= cfg.max_size_m and is_box(p, z, noise):
        hyp.reason, hyp.detail = "flat", f"{PLANES_SHARE:.0%} of it on one or two planes: the faces of a box"
    elif size[0] < cfg.min_size_m or size[1] < cfg.min_width_m:
        hyp.reason, hyp.detail = "too small", f"{100 * size[0]:.0f} x {100 * size[1]:.0f} cm"
    elif hyp.thickness_m < OPEN_FLAT_M and (across := image_across_m(p)) < SLIVER_M:
        # (Asked of flat candidates only: a surface seen at a grazing angle is a patch of a plane.)
        hyp.reason, hyp.detail = "too small", f"a sliver: {100 * across:.1f} cm across on the image"
    elif size[1] > cfg.max_width_m or size[0] > cfg.max_size_m:
        hyp.reason, hyp.detail = "too big", f"{100 * size[0]:.0f} x {100 * size[1]:.0f} cm"
    elif cut and size[0] > CUT_MAX * cfg.max_size_m:
        # Cut by the border or the depth band, what is seen is the least it measures: more than a hand.
        hyp.reason, hyp.detail = "too big", f"{CUT_LONG} {100 * size[0]:.0f} cm long"
    return hyp


def shape_score(hyp: Hypothesis, cfg: HandConfig) -> float:
    """How hand-like a candidate's own shape is, 0-1: palm-sized (length and width within the hand's
    limits, falling off over 10 cm outside them) and not flat (thickness against its width)."""
    length, width = float(hyp.size[0]), float(hyp.size[1])
    s_len = np.clip(1.0 - max(length - cfg.max_size_m, cfg.min_size_m - length, 0.0) / 0.1, 0.0, 1.0)
    s_wid = np.clip(1.0 - max(width - cfg.max_width_m, 0.0) / 0.1, 0.0, 1.0)
    s_thk = 1.0 if width < FLAT_MIN_WIDTH_M else np.clip(hyp.thickness_m / max(2 * cfg.flat_ratio * hyp.width_sd_m,
                                                                               1e-6), 0.0, 1.0)
    return float(s_len * s_wid * s_thk)


Ends = tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def _ends(p: np.ndarray) -> Ends:
    """The two ends of a region's long axis: the points within 3 cm of each, and its outward image
    direction."""
    c = p.astype(np.float64).mean(axis=0)
    q = p.astype(np.float64) - c
    _, vecs = np.linalg.eigh(q.T @ q)
    axis = vecs[:, -1]
    s = q @ axis
    lo, hi = s <= s.min() + 0.03, s >= s.max() - 0.03
    return (np.flatnonzero(lo), image_direction(c, -axis)), (np.flatnonzero(hi), image_direction(c, axis))


def _goes_on_at_both_ends(ends: Ends, goes_on: GoesOn) -> bool:
    """Does a region continue beyond what was seen at both ends of its long axis (``_ends``),
    outwards at each?"""
    return all(goes_on.beyond(sel, out).mean() > PIECE_END for sel, out in ends)


def _hidden_at_an_end(ends: Ends, goes_on: GoesOn) -> bool:
    """Is one end of a region's long axis hidden (a nearer surface, the image or search-region
    border): it may go on behind, so what is seen is the least it measures."""
    return any(goes_on.edge[sel].mean() > CONTINUES_MAX for sel, _ in ends)


def goes_behind(g: GoesOn) -> bool:
    """Does the outline of the points of ``g`` (one candidate's, with its joined limb: none other
    left out) lie next to a nearer surface by more than ``OCCLUDED_MAX``?"""
    if g.occluded is None:
        return False
    b = g.boundary if g.boundary is not None else np.ones(g.occluded.size, dtype=bool)
    return bool(b.sum() >= 4 and float(g.occluded[b].mean()) > OCCLUDED_MAX)


def _embedded_fn(g: GoesOn | None, sel: np.ndarray,
                 continues: Callable[[np.ndarray], GoesOn | np.ndarray] | None = None,
                 ends: Callable[[], Ends] | None = None) -> Callable[[], str | None]:
    """Is the candidate of points ``sel`` embedded, asked when needed: of ``g`` (indices into it),
    or, with no ``g`` yet, of ``continues(sel)`` (indices into the frame's skin points). With
    ``ends`` (a whole region's, indices into ``sel``), one that goes on at both ends of its long
    axis is embedded too: a short piece of a limb (the upper arm between its sleeve and where it
    goes behind the back) has no free end."""
    def ask() -> str | None:
        if g is not None:
            gg, s = g, sel
        else:
            assert continues is not None
            gg, s = GoesOn.of(continues(sel)), np.arange(sel.size)
        if gg.embedded(s):
            return EMBEDDED_DETAIL
        if ends is not None and _goes_on_at_both_ends(ends(), gg):
            return PIECE_DETAIL
        return None
    return ask


def hypotheses(pts: np.ndarray, u: np.ndarray, v: np.ndarray, cl: Clusters,
               continues: Callable[[np.ndarray], GoesOn | np.ndarray], shape: tuple[int, int], cfg: HandConfig,
               offset_m: float, band_m: tuple[float, float] = (0.0, np.inf),
               coverage: Callable[[np.ndarray], float] | None = None, noise: float = 1.0) -> list[Hypothesis]:
    """Every region's candidates. ``continues(idx)`` says, for the points ``idx``, where the region
    goes on beyond what was seen (attached to a non-skin surface, or on the image or search-region
    border: a ``GoesOn``, or plain flags when the direction is unknown); it is asked only for
    regions longer than a hand or pieces of a limb. ``coverage(idx)``: the share of the surface at
    the depth of the points ``idx`` inside their image box that is skin (``COVER_MIN``), asked only
    when the identity step needs to know whether a candidate is embedded (None: not judged)."""

    def cover_of(sel: np.ndarray) -> Callable[[], float] | None:
        return None if coverage is None else (lambda: coverage(sel))

    out: list[Hypothesis] = []
    assert cl.voxel_of_point is not None and cl.voxel_label is not None
    for k in range(cl.count):
        idx = np.flatnonzero(cl.labels == k)
        whole = _hypothesis(idx, pts, u, v, shape, k, False, cfg, offset_m, band_m, noise)
        if whole.size[0] <= cfg.max_size_m:
            long_cut = whole.reason is None and whole.size[0] > CUT_MAX * cfg.max_size_m
            piece = whole.reason is None and whole.size[0] >= PIECE_MIN_M
            g = GoesOn.of(continues(idx)) if long_cut or piece else None
            ends = _ends(pts[idx]) if g is not None else None
            if whole.reason is None:
                def whole_ends(idx: np.ndarray = idx, e: Ends | None = ends) -> Ends:
                    return e if e is not None else _ends(pts[idx])  # asked only when needed
                whole.embedded_fn = _embedded_fn(g, np.arange(idx.size), ends=whole_ends) if g is not None else \
                    _embedded_fn(None, idx, continues, ends=whole_ends)
                whole.cover_fn = cover_of(idx)
            if piece and g is not None and ends is not None and _goes_on_at_both_ends(ends, g):
                # A piece of a limb (a bare forearm between its cuff and a hand hidden behind the back):
                # a hand has a free end.
                whole.reason, whole.detail = "too big", "goes on at both ends: a piece of a limb"
                whole.limb = bool(whole.size[1] <= cfg.limb_width_m)
            elif long_cut and g is not None and ends is not None and _hidden_at_an_end(ends, g):
                # Hidden by a nearer surface at one end, like cut by the image border: a limb going
                # behind a box is as long as what is seen and more.
                whole.cut = True
                whole.reason = "too big"
                whole.detail = f"hidden at one end, and already {100 * whole.size[0]:.0f} cm long"
                whole.limb = bool(whole.size[1] <= cfg.limb_width_m)
            out.append(whole)  # a hand, or flat, too wide or too small: judged whole
            continue
        # Longer than a hand: its extremities (a flat surface's are its corners, and flat again).
        vop = cl.voxel_of_point[idx]
        g = GoesOn.of(continues(idx))

        def tip_goes_on(voxels: np.ndarray, at: np.ndarray, outward: np.ndarray,
                        vop: np.ndarray = vop, g: GoesOn = g) -> float:
            sel = np.flatnonzero(np.isin(vop, voxels))
            return float(g.beyond(sel, image_direction(at, outward)).mean()) if sel.size else 0.0

        box: list[list[Plane]] = []  # the faces of the box the region is (none: not one), found when first asked

        def on_box(sel: np.ndarray, idx: np.ndarray = idx, whole: Hypothesis = whole,
                   box: list[list[Plane]] = box) -> bool:
            if not box:
                box.append(box_faces(pts[idx], whole, noise))
            return bool(box[0]) and on_planes(pts[sel], box[0], whole.surface_z, noise) >= PLANES_SHARE

        found = False
        for tip in extremities(cl, k, tip_goes_on, cfg):
            if tip.continues > CONTINUES_MAX:
                continue  # the region goes on there (a sleeve end, the hair, a border): not an end
            in_tip = np.isin(vop, tip.voxels)
            sel = idx[in_tip]
            if sel.size < 8:
                continue
            hyp = _hypothesis(sel, pts, u, v, shape, k, True, cfg, offset_m, band_m, noise)
            rest = idx[~in_tip]
            if hyp.reason is None and rest.size:
                surface = open_palm_surface(pts[sel], pts[rest].astype(np.float64).mean(axis=0))
                if surface is not None:
                    hyp.open_position, hyp.fist_position = palm_centre(surface, offset_m), hyp.position
                    w = fist_weight(hyp.thickness_m)
                    hyp.position = hyp.open_position + w * (hyp.fist_position - hyp.open_position)
            hyp.embedded_fn = _embedded_fn(g, np.flatnonzero(in_tip))
            hyp.cover_fn = cover_of(sel)
            hyp.width_behind_m = tip.width_behind_m
            if hyp.reason is None and tip.width_behind_m > cfg.limb_width_m:
                # The edge of a surface, not the end of a limb.
                hyp.reason, hyp.detail = "too big", f"{100 * tip.width_behind_m:.0f} cm wide behind its tip"
            elif hyp.reason is None and on_box(sel):
                # A corner of a box or a sheet: a tip narrower than a palm (so not judged flat on its
                # own) that lies on the region's faces. A fist on the box stands off them; an open
                # hand laid flat on one does not, and is lost with it (as in skeleton_splits).
                hyp.reason, hyp.detail = "flat", CORNER_DETAIL
            out.append(hyp)
            found = True
        if not found:
            whole.detail = f"{100 * whole.size[0]:.0f} x {100 * whole.size[1]:.0f} cm with no free end"
            whole.limb = whole.reason == "too big" and bool(whole.size[1] <= cfg.limb_width_m)
            out.append(whole)
    return out


SPLIT_REACH_M = 0.05  # a region comes this near a healthy skeleton's hand joint: the hand is in it


def skeleton_splits(hyps: list[Hypothesis], pts: np.ndarray, u: np.ndarray, v: np.ndarray, cl: Clusters,
                    hands: list[np.ndarray], shape: tuple[int, int], cfg: HandConfig, offset_m: float,
                    band_m: tuple[float, float] = (0.0, np.inf), robot_m: np.ndarray | None = None,
                    shoulders: Sequence[np.ndarray] = (), noise: float = 1.0) -> list[Hypothesis]:
    """Where a healthy skeleton puts a hand that no candidate stands for, the skin region that
    reaches it (a hand merged with a skin-coloured sleeve or thigh into one region with no free
    end) is split there: its points within half a hand's length of the joint are a candidate. The
    hand joint says where along the region the hand is; the skin says where exactly. Where only
    skin too little to be kept as a region reaches it, those points are the candidate. Where what
    reaches it is too small for a whole hand, it is that hand partly hidden, if it lies on the
    robot's side of the body (nearer ``robot_m`` than every one of the ``shoulders``): a hand going
    behind the back shows a sliver of wrist at the body's edge, on the far side."""
    out: list[Hypothesis] = []
    # How near the robot the body is (its nearer shoulder): a partly hidden hand must be nearer still.
    robot = None if robot_m is None else np.asarray(robot_m, dtype=np.float64)
    body_m = np.inf if robot is None else min((dist(np.asarray(s), robot) for s in shoulders),
                                              default=np.inf)
    for h in hands:
        if any(hy.reason is None and dist(hy.position, h) < 0.5 * cfg.length_m for hy in hyps):
            continue
        d = np.linalg.norm(pts - np.asarray(h, dtype=np.float32), axis=1)
        near = d < 0.5 * cfg.length_m
        labels = cl.labels[near]
        labels = labels[labels >= 0]
        if float(d.min()) > SPLIT_REACH_M:
            continue
        # The region that most of the hand's reach holds; with none, the pieces too small to be kept
        # (a hand seen end-on, pointing at the camera, breaks along the line of sight into pieces each
        # below the cluster minimum): the skeleton says they are one hand, a region of its own.
        label = int(np.bincount(labels).argmax()) if labels.size else -1
        sel = np.flatnonzero(near & (cl.labels == label))
        region = label if label >= 0 else cl.count + len(out)
        if sel.size < 8:
            continue
        hyp = _hypothesis(sel, pts, u, v, shape, region, True, cfg, offset_m, band_m, noise)
        if hyp.reason == "too big" and hyp.cut and hyp.size[0] <= cfg.max_size_m and hyp.size[1] <= cfg.max_width_m:
            # Cut by the border but no longer than a hand, where the skeleton puts one: the fingers are
            # what is cut off, not more arm.
            hyp.reason = None
            hyp.detail = "split from a larger region at the skeleton's hand"
        elif hyp.reason == "too small" and robot is not None and dist(hyp.position, robot) < body_m:
            # Less of it seen than of a whole hand, where the skeleton puts one: the rest is hidden
            # (behind a box, the robot's arm, the other hand); what is seen is that hand.
            hyp.reason, hyp.detail = None, "partly hidden: what is seen of a hand where the skeleton puts one"
        elif hyp.reason is None:
            hyp.detail = "split from a larger region at the skeleton's hand"
        whole = pts[cl.labels == label] if label >= 0 and hyp.reason is None else None
        # Judged, as flatness is, only on a region wider than a palm (a fist is never three planes' worth).
        planes = (box_planes(whole, hyp.surface_z, BOX_FACES, square=True, share=BOX_REGION_SHARE, noise=noise)
                  if whole is not None and principal(whole)[0][1] >= FLAT_MIN_WIDTH_M else None)
        if planes is not None and on_planes(pts[sel], planes, hyp.surface_z, noise) >= PLANES_SHARE:
            # The region is a box and the piece lies on its faces: a hand hidden behind the box, where
            # the skeleton still puts it, is not the box. A fist on the box stands off its faces; an
            # open hand laid flat on one does not, and is lost with it (the skeleton's other hand wins).
            hyp.reason, hyp.detail = "flat", "on the faces of the box it was split from, at the skeleton's hand"
        out.append(hyp)
    return out


LEADS_GAP_CELLS = 2  # a candidate this near (sampling-grid cells, in the image) to another's tip touches it
LEADS_COS = 0.5  # ... beyond the tip: within 60 degrees of the tip's outward direction
LEADS_DEPTH_M = 0.12  # ... and its nearest part no nearer than the tip and at most this much farther
LEADS_DETAIL = "its tip leads into a hand-sized skin region just beyond it: that is the hand, this the forearm"


def _touching(a: Hypothesis, b: Hypothesis, u: np.ndarray, v: np.ndarray, gap: int) -> tuple[int, int] | None:
    """The nearest pair of points (indices into ``a.idx`` and ``b.idx``) where ``a`` and ``b`` touch on
    the image (within ``gap`` pixels); None where they do not."""
    ab, bb = a.bbox, b.bbox
    if bb[0] > ab[2] + gap or ab[0] > bb[2] + gap or bb[1] > ab[3] + gap or ab[1] > bb[3] + gap:
        return None
    au, av = u[a.idx].astype(np.float32), v[a.idx].astype(np.float32)
    bu, bv = u[b.idx].astype(np.float32), v[b.idx].astype(np.float32)
    d2 = (au[:, None] - bu[None, :]) ** 2 + (av[:, None] - bv[None, :]) ** 2
    k = int(np.argmin(d2))
    if float(d2.flat[k]) > gap * gap:
        return None
    i, j = np.unravel_index(k, d2.shape)
    return int(i), int(j)


def leads_into(hyps: Sequence[Hypothesis], pts: np.ndarray, u: np.ndarray, v: np.ndarray, cl: Clusters,
               stride: int, on_hand: Callable[[np.ndarray], bool] | None = None) -> None:
    """Reject an extremity whose tip leads, in the image, into a whole hand-sized candidate of another
    region just beyond it, at or a little behind its depth: the forearm of a limb whose fist a depth
    step split off (an arm pointing away from the camera shows the fist's far side, behind the
    wrist). A free end is where a limb ends; this one goes on into the hand, which records the
    forearm's region as its own limb (``joined``). ``on_hand(p)``: does a healthy skeleton hand
    agree with ``p``? One that agrees with the tip and not with what lies beyond keeps the tip."""
    wholes = [h for h in hyps if h.reason is None and not h.extremity and not h.cut]
    if not wholes:
        return
    gap = LEADS_GAP_CELLS * stride
    for a in hyps:
        if a.reason is not None or not a.extremity or a.region >= cl.count:
            continue
        body = pts[cl.labels == a.region].astype(np.float64).mean(axis=0)
        tip = pts[a.idx].astype(np.float64).mean(axis=0)
        out_uv = image_direction(tip, tip - body)
        au, av = u[a.idx].astype(np.float32), v[a.idx].astype(np.float32)
        a_z = float(median(pts[a.idx, 2]))
        a_vouched = on_hand is not None and on_hand(a.position)
        for b in wholes:
            if b.region == a.region:
                continue
            pair = _touching(a, b, u, v, gap)
            if pair is None:
                continue
            bu, bv = u[b.idx].astype(np.float32), v[b.idx].astype(np.float32)
            step = np.array([bu.mean() - au.mean(), bv.mean() - av.mean()])
            n = float(np.linalg.norm(step))
            if n == 0 or float(step @ out_uv) / n < LEADS_COS:
                continue
            dz = float(pts[b.idx[pair[1]], 2] - pts[a.idx[pair[0]], 2])
            if a_vouched and on_hand is not None and not on_hand(b.position):
                continue
            if -0.02 <= dz <= LEADS_DEPTH_M and float(median(pts[b.idx, 2])) >= a_z:
                a.reason, a.detail = "leads into a hand", LEADS_DETAIL
                b.joined = (*b.joined, a.region)
                break


FINGERS_DETAIL = ("in front of the hand-sized skin region it touches, one hand with it: the near end of a hand "
                  "pointing at the camera, that region its palm")


def fingers_in_front(hyps: Sequence[Hypothesis], pts: np.ndarray, u: np.ndarray, v: np.ndarray, stride: int,
                     max_len_m: float, on_hand: Callable[[np.ndarray], bool] | None = None) -> None:
    """Reject a whole candidate that is the near end of a hand whose palm a depth step split off: a
    hand pointing at the camera (reaching for a robot beside it) shows its fingers end-on, their
    surface running along the line of sight, and the clustering breaks them from the palm behind.
    Such a candidate lies over a whole candidate of another region on the image (its centroid inside
    the other's image box), which lies behind it (at most ``LEADS_DEPTH_M`` farther where they
    touch), and the two together are no longer than a hand (``max_len_m``): one hand, whose palm is
    the piece behind, which records the front piece's region as its own (``joined``). Two hands, one
    behind the other, are longer together than one; a fist (``fist_weight`` 1) is a hand whatever
    lies behind it; a forearm running on behind a hand, away from the camera, shows beside it. One
    a healthy skeleton hand agrees with (``on_hand``), where nothing behind does, is kept."""
    wholes = [h for h in hyps if h.reason is None and not h.extremity and not h.cut]
    if len(wholes) < 2:
        return
    gap = LEADS_GAP_CELLS * stride
    for a in wholes:
        # A fist is a hand in its own right (its forearm may run on behind it, away from the camera):
        # fingers seen end-on are never as thick.
        if a.reason is not None or fist_weight(a.thickness_m) >= 1.0:
            continue
        au, av = float(u[a.idx].mean()), float(v[a.idx].mean())
        a_vouched: bool | None = None  # asked once, when a piece behind is found
        for b in wholes:
            # Fingers pointing at the camera lie over their palm on the image; a forearm running on
            # behind a hand, away from the camera, shows beside it.
            bb = b.bbox
            if (b is a or b.reason is not None or b.region == a.region
                    or not (bb[0] <= au <= bb[2] and bb[1] <= av <= bb[3])):
                continue
            pair = _touching(a, b, u, v, gap)
            if pair is None:
                continue
            dz = float(pts[b.idx[pair[1]], 2] - pts[a.idx[pair[0]], 2])
            if not (0.0 < dz <= LEADS_DEPTH_M and b.surface_z > a.surface_z):
                continue
            if principal(pts[np.concatenate([a.idx, b.idx])])[0][0] > max_len_m:
                continue
            if a_vouched is None:
                a_vouched = on_hand is not None and on_hand(a.position)
            if a_vouched and on_hand is not None and not on_hand(b.position):
                continue
            a.reason, a.detail = "leads into a hand", FINGERS_DETAIL
            b.joined = (*b.joined, a.region)
            break
