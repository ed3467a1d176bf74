"""Which candidate is the followed hand: identity over time, as a multi-target tracker would keep it.

The followed hand is a Kalman track (``track.HandTrack``). Each frame:

1. a candidate within the gate of its prediction (``hand.gate_m`` plus three predicted standard
   deviations) is that hand (the nearest to the prediction);
2. every other candidate is matched to a tentative track (nearest within ``TENTATIVE_GATE_M``) or
   starts one; a tentative track is *confirmed* once seen in ``hand.confirm_frames`` searches (a
   search that covered its place and missed it takes one back);
3. a confirmed track nearer the robot than the followed hand by ``hand.switch_margin_m`` takes
   over (the person's other hand came nearer), as does any confirmed track when the followed hand
   is not seen (at once if a healthy skeleton hand agrees with it, unless another healthy skeleton
   hand is still within the followed track's gate: then the followed hand may only be hidden, by
   the robot's arm or an object, and the other waits as many searches as a new hand needs).
   With no followed hand at all, a candidate seen ``hand.acquire_frames`` frames in a row, or one
   that a healthy skeleton hand agrees with, is taken up. Of several tips of one skin region only
   the one narrowest behind its tip may start or take over a track (``end_verdicts``: a hand at the
   end of its forearm, not the elbow or a shirt's corner).

So an object or another person that shows up far from the followed hand has to earn it over several
frames and can never take over in a one-frame jump; what a healthy skeleton put away from both arms
(``DENIED``) stays no hand once the skeleton is lost or frozen, as long as it has not jumped (its
image box overlaps the one it was last seen with by half, at that depth: ``Denial``) or, moving
faster, is still the same thing: seen in every search since,
never farther than a tentative track's gate from where it was (another person's hand the skeleton
said is not on the followed person's arms stays another person's hand). It neither continues,
starts nor takes over a track; a candidate embedded in a surface at its depth or a nearer one
(``Hypothesis.embedded``) can go on being the followed hand (within the bare gate) but never start
or take over without a healthy skeleton hand agreeing, nor earn the hand by persistence (with no
followed hand, a candidate is taken up after ``hand.acquire_frames`` frames in a row as strong
evidence), and a followed hand that stays patchy (``Hypothesis.patchy``: skin in parts only) for
``hand.confirm_frames`` searches with no skeleton hand on it is let go. A followed hand that goes
out of sight behind a nearer surface is hidden there, not gone: what is left in view beside it (its
own elbow) is not taken for it or for a new hand for a while (``Hidden``). The original's "nearest
the robot" choice is kept among the hands that did.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from pipeline.config import HandConfig
from pipeline.geometry import dist
from pipeline.skin.hypotheses import PATCHY_DETAIL, Hypothesis

TENTATIVE_GATE_M = 0.15
FOREARM_M = 0.35  # elbow to hand: two candidates of one skin region this close are one limb
AGREE_M = 0.10  # a skeleton hand this close to a candidate agrees with it
# What a healthy skeleton said of a candidate still holds once it is lost or frozen, as long as the
# candidate has not moved: a box it put away from both arms stays no hand (a hand that comes nearer
# moves). "Not moved": its image box overlaps the one judged by SAME_IOU and its depth is within
# STILL_M (the box, not the centroid: a hand passing in front of the box moves its centroid).
SAME_IOU = 0.5
STILL_M = 0.05
DENIAL_KEEP_S = 2.0  # a verdict not matched for this long is forgotten
FOLLOW_GAP_S = 0.2  # a verdict follows a moving candidate only if matched this recently (identity over time)
DENIED = ("not on an arm", "on the forearm")  # the skeleton's verdicts
# ... of which this one follows a thing that moves: far from both arms, another person's hand or an
# object. The forearm moves with the hand it leads to, and once the skeleton is gone the two cannot
# be told apart: that verdict holds only where it was given.
FOLLOWED_VERDICT = "not on an arm"
DENIED_DETAIL = "a healthy skeleton said it is no hand, and it has been seen since without a jump"


def _area_px(b: tuple[int, int, int, int]) -> int:
    return (b[2] - b[0] + 1) * (b[3] - b[1] + 1)


def _overlap_px(bbox: tuple[int, int, int, int], z_m: float, h: Hypothesis) -> int:
    """Pixels of ``h``'s image box inside ``bbox``; 0 where they do not meet or ``h`` is not within
    ``STILL_M`` of the depth ``z_m``."""
    iw = min(bbox[2], h.bbox[2]) - max(bbox[0], h.bbox[0]) + 1
    ih = min(bbox[3], h.bbox[3]) - max(bbox[1], h.bbox[1]) + 1
    if iw <= 0 or ih <= 0 or abs(h.surface_z - z_m) >= STILL_M:
        return 0
    return iw * ih


@dataclass
class Denial:
    """A healthy skeleton's "no hand" on a candidate: where it was (image box, depth) and when last seen."""

    bbox: tuple[int, int, int, int]
    z_m: float
    last_t: float
    position_m: np.ndarray
    verdict: str  # which of ``DENIED``: only ``FOLLOWED_VERDICT`` follows a thing that moves

    def follows(self, h: Hypothesis, t: float) -> bool:
        """Is ``h`` the thing this verdict was on, moved since: matched in the last ``FOLLOW_GAP_S``
        and within a tentative track's gate of where it was then?"""
        return (self.verdict == FOLLOWED_VERDICT and 0.0 < t - self.last_t <= FOLLOW_GAP_S
                and dist(h.position, self.position_m) <= TENTATIVE_GATE_M)

    def seen(self, h: Hypothesis, t: float) -> None:
        self.bbox, self.z_m, self.last_t, self.position_m = h.bbox, h.surface_z, t, h.position.copy()

    def same(self, h: Hypothesis) -> bool:
        inter = _overlap_px(self.bbox, self.z_m, h)
        return inter > 0 and inter / (_area_px(self.bbox) + _area_px(h.bbox) - inter) >= SAME_IOU


# A region judged a limb whose hand end is out of sight (``Hypothesis.limb``) stays one: a candidate
# later seen inside its image box (LIMB_INSIDE of the candidate's box), at its depth (STILL_M), is a
# piece of that limb, not a hand (the upper arm's stub once the hand went behind the back). The verdict
# lasts while such pieces keep being seen there, at most DENIAL_KEEP_S unseen. A hand that moves out of
# the box, the tip of a larger region (a free end) and one a healthy skeleton hand agrees with are
# not held by it.
LIMB_INSIDE = 0.8
# Two voxels of the default clustering grid (``skin.cluster.voxel_m``, 1.5 cm): a tip's width behind
# it is measured on voxel centroids, each edge to within a voxel (the node passes its own grid's).
WIDTH_RESOLUTION_M = 0.03
WIDER_END_DETAIL = "an end of a skin region that another of its ends is narrower behind (an elbow, a shirt's corner)"
LIMB_DETAIL = "inside a limb seen whole a moment ago with no hand end in sight: a piece of it"


# The followed hand gone out of sight where a nearer surface now covers its predicted place
# (``depth.covered_at``: most of a palm-sized patch there 5 cm or more in front of it) is hidden
# there (behind the back, the body, an object), not moved away: what is still seen beside it is its
# own arm (the elbow of an arm bent behind the back), coloured like it and ending in a free end like
# it. So while it is hidden where predicted, its track does not stretch its grown gate (only
# ``hand.gate_m`` round the prediction counts); and if it was so in the first frame it was missed,
# for DENIAL_KEEP_S from then a candidate within HIDDEN_ARM_M of that place, beyond ``hand.gate_m``
# of it, continues, starts or takes over no track unless a healthy skeleton hand agrees with it. The
# hand coming back out near where it went in, and a hand farther off, are not held.
# Palm centre to the middle of the elbow's stub: an adult forearm (26-29 cm, elbow to wrist), the
# palm centre 6-7 cm beyond the wrist, the stub's own centre a few cm above the elbow.
HIDDEN_ARM_M = 0.40
HIDDEN_DETAIL = "beside where the followed hand went out of sight behind a nearer surface: its own arm"


@dataclass
class Hidden:
    """Where a followed hand went out of sight behind a nearer surface, when, and its track."""

    position_m: np.ndarray
    t: float
    track: int | None

    def beside(self, p: np.ndarray, gate_m: float) -> bool:
        return gate_m < dist(p, self.position_m) <= HIDDEN_ARM_M


@dataclass
class Limb:
    """Where a limb with no hand end in sight was seen: its image box, depth and when last seen."""

    bbox: tuple[int, int, int, int]
    z_m: float
    last_t: float

    def holds(self, h: Hypothesis) -> bool:
        """Does ``h`` lie inside this limb's box (by ``LIMB_INSIDE`` of its own), at its depth?"""
        inter = _overlap_px(self.bbox, self.z_m, h)
        return inter > 0 and inter >= LIMB_INSIDE * _area_px(h.bbox)


def end_verdicts(valid: Sequence[Hypothesis], skeleton_hands: Sequence[np.ndarray],
                 resolution_m: float = WIDTH_RESOLUTION_M) -> dict[int, bool]:
    """Which ends of a skin region are not its hand, by the width of the region just behind each tip
    (``Hypothesis.width_behind_m``): the hand is the end of a forearm, the narrowest part of a limb,
    not the elbow at the forearm's other end (the upper arm or a sleeve goes on behind it) nor a
    corner of a skin-coloured shirt (the torso behind it). Per tip id of ``valid``: True, a wider end
    (another tip of its region is narrower behind by more than ``resolution_m``, what the voxel grid
    the widths are measured on resolves); False, the narrow end (another is wider by that much);
    absent, undecided (one measured tip, or widths within the resolution). A tip a healthy skeleton
    hand agrees with is never a wider end."""
    widths: dict[int, list[float]] = {}
    for h in valid:
        if h.width_behind_m is not None and h.width_behind_m > 0.0:
            widths.setdefault(h.region, []).append(h.width_behind_m)
    out: dict[int, bool] = {}
    for h in valid:
        w = h.width_behind_m
        if w is None or w <= 0.0 or len(widths[h.region]) < 2:
            continue
        if w > min(widths[h.region]) + resolution_m and not _agrees(h, skeleton_hands):
            out[id(h)] = True
        elif w < max(widths[h.region]) - resolution_m:
            out[id(h)] = False
    return out


def track_gate(prediction: tuple[np.ndarray, np.ndarray], cfg: HandConfig) -> float:
    """The followed track's gate: ``hand.gate_m`` plus three predicted standard deviations."""
    return cfg.gate_m + 3.0 * float(np.sqrt(max(float(np.linalg.eigvalsh(prediction[1]).max()), 0.0)))


def _agrees(h: Hypothesis, skeleton_hands: Sequence[np.ndarray]) -> bool:
    """Does a healthy skeleton hand agree with candidate ``h``?"""
    return any(dist(s, h.position) <= AGREE_M for s in skeleton_hands)


def _two_hands(a: Hypothesis, b: Hypothesis, skeleton_hands: Sequence[np.ndarray]) -> bool:
    """Does a healthy skeleton put a hand on each of ``a`` and ``b`` (within ``AGREE_M``) and none on
    both?"""
    on = [(_agrees(a, [s]), _agrees(b, [s])) for s in skeleton_hands]
    return any(x and not y for x, y in on) and any(y and not x for x, y in on)


@dataclass
class Tentative:
    id: int
    position_m: np.ndarray
    last_t: float
    hits: int = 1
    seen_now: bool = True
    denied: bool = False  # last seen as what a healthy skeleton said is no hand (``Denial``)
    whole: int = 0  # frames it was seen whole (not cut by the image border or the depth band)
    strong: int = 0  # frames in a row it was seen as strong evidence (not ``Hypothesis.embedded``)
    wider: bool = False  # last judged a wider end of its skin region (``end_verdicts``)

    def update(self, position_m: np.ndarray, t: float) -> None:
        self.position_m, self.last_t, self.hits = position_m.copy(), t, self.hits + 1


class HandIdentity:
    """Holds the followed hand's identity and the tentative tracks of every other candidate."""

    def __init__(self) -> None:
        self.followed_id: int | None = None
        self.tentative: dict[int, Tentative] = {}
        self.switched = False  # the last choice started a new followed hand (the Kalman track restarts)
        self.misses = 0  # searches in a row that did not see the followed hand
        self.patchy_run = 0  # searches in a row the followed hand was patchy with no skeleton hand on it
        self.denials: list[Denial] = []  # the skeleton's verdicts that still hold
        self.limbs: list[Limb] = []  # limbs with no hand end in sight, and where
        self.hidden: list[Hidden] = []  # where followed hands went out of sight behind a nearer surface
        self._next = 1

    def reset(self) -> None:
        self.followed_id = None
        self.tentative = {}
        self.denials = []
        self.limbs = []
        self.hidden = []
        self.misses = 0
        self.patchy_run = 0

    def _new_id(self) -> int:
        self._next += 1
        return self._next - 1

    def _denied(self, t: float, hyps: Sequence[Hypothesis]) -> set[int]:
        """Record this frame's skeleton verdicts (each where it was given: a new one where its thing
        jumped); the ``id`` of every valid candidate that one still holds for because it has not
        jumped since (``Denial.same``: its box overlaps the one last seen by half, at that depth)."""
        out: set[int] = set()
        for h in hyps:
            if h.reason in DENIED or h.reason is None:
                d = next((d for d in self.denials if d.same(h)), None)
                if h.reason in DENIED:
                    if d is None:
                        self.denials.append(Denial(h.bbox, h.surface_z, t, h.position.copy(), str(h.reason)))
                    else:
                        d.seen(h, t)
                        d.verdict = str(h.reason)
                elif d is not None:
                    d.seen(h, t)
                    self._deny(h, out)
        self.denials = [d for d in self.denials if t - d.last_t <= DENIAL_KEEP_S]
        return out

    def _limb_pieces(self, t: float, hyps: Sequence[Hypothesis], skeleton_hands: Sequence[np.ndarray],
                     out: set[int]) -> None:
        """Add to ``out`` the valid candidates that lie inside a limb seen earlier (``Limb``), not the
        tip of a larger region and not vouched for by a healthy skeleton hand; record this frame's limbs."""
        for h in hyps:
            if h.reason is None and not h.extremity and not _agrees(h, skeleton_hands):
                held = [lb for lb in self.limbs if lb.holds(h)]
                for lb in held:
                    lb.last_t = t
                if held:
                    out.add(id(h))
                    h.detail = h.detail or LIMB_DETAIL
        for h in hyps:
            if h.limb:
                self.limbs = [lb for lb in self.limbs if not lb.holds(h)]  # a limb seen again replaces its pieces
                self.limbs.append(Limb(h.bbox, h.surface_z, t))
        self.limbs = [lb for lb in self.limbs if t - lb.last_t <= DENIAL_KEEP_S]

    def _moved_denied(self, t: float, others: Sequence[Hypothesis], out: set[int]) -> None:
        """Add to ``out`` the candidates (not the followed hand: its own identity comes first) that
        carry a verdict while moving: each verdict at most once, nearest first."""
        pairs = sorted(((dist(h.position, d.position_m), i, j)
                        for i, h in enumerate(others) if id(h) not in out
                        for j, d in enumerate(self.denials) if d.follows(h, t)))
        used_h: set[int] = set()
        used_d: set[int] = set()
        for _, i, j in pairs:
            if i not in used_h and j not in used_d:
                used_h.add(i)
                used_d.add(j)
                self.denials[j].seen(others[i], t)
                self._deny(others[i], out)

    def _beside_hidden(self, t: float, valid: Sequence[Hypothesis], prediction: tuple[np.ndarray, np.ndarray] | None,
                       skeleton_hands: Sequence[np.ndarray], cfg: HandConfig) -> set[int]:
        """The ``id`` of every valid candidate beside where the followed hand went out of sight
        (``Hidden``), not at its prediction and no healthy skeleton hand agreeing with it; each
        gets ``HIDDEN_DETAIL`` unless it has a detail already."""
        self.hidden = [z for z in self.hidden if t - z.t <= DENIAL_KEEP_S]
        if not self.hidden:
            return set()
        out = {id(h) for h in valid
               if any(z.beside(h.position, cfg.gate_m) for z in self.hidden) and not _agrees(h, skeleton_hands)
               and not (prediction is not None and dist(h.position, prediction[0]) <= cfg.gate_m)}
        for h in valid:
            if id(h) in out:
                h.detail = h.detail or HIDDEN_DETAIL
        return out

    @staticmethod
    def _deny(h: Hypothesis, out: set[int]) -> None:
        out.add(id(h))
        h.detail = h.detail or DENIED_DETAIL

    def choose(self, t: float, hyps: Sequence[Hypothesis], prediction: tuple[np.ndarray, np.ndarray] | None,
               robot_m: np.ndarray, skeleton_hands: Sequence[np.ndarray], covered: object, cfg: HandConfig,
               lost_after_s: float, hidden: Callable[[np.ndarray], bool] | None = None,
               shown: Callable[[np.ndarray], bool] | None = None,
               resolution_m: float = WIDTH_RESOLUTION_M) -> Hypothesis | None:
        """The followed hand among the valid ``hyps`` of this frame (None: not seen this frame).

        ``prediction`` is the followed track's (position, covariance) at ``t`` (None: no track);
        ``covered(p)`` says whether this frame's search covered position ``p``; ``hidden(p)`` whether
        a nearer surface covers it in this frame's depth image (None: never asked); ``shown(p)``
        whether a healthy skeleton's hand joint ``p`` is seen in this frame (skin at it, not hidden;
        None: never asked, as if not); ``resolution_m`` the least difference in width behind a tip
        that tells a region's ends apart (``end_verdicts``). Every hypothesis
        gets its ``track`` and ``confirmed``; the one returned is the followed hand."""
        valid = [h for h in hyps if h.reason is None]
        self.switched = False
        followed: Hypothesis | None = None
        denied = self._denied(t, hyps)
        pieces: set[int] = set()
        self._limb_pieces(t, hyps, skeleton_hands, pieces)
        # A followed hand seen in the last search keeps its identity through a limb's box (a fist
        # beside its own bare forearm); one that was lost does not come back as a piece of the limb.
        cont_denied = denied | pieces if self.misses else denied
        denied = denied | pieces
        # Beside where the followed hand went out of sight: not that hand, nor a new one.
        beside = self._beside_hidden(t, valid, prediction, skeleton_hands, cfg)
        cont_denied = cont_denied | beside
        denied = denied | beside
        hid: bool | None = None

        def hidden_now() -> bool:  # is the prediction hidden? (asked at most once a frame)
            nonlocal hid
            if hid is None:
                hid = prediction is not None and hidden is not None and hidden(prediction[0])
            return hid

        if prediction is None:
            self.followed_id = None
        elif valid:
            pos = prediction[0]
            gate = track_gate(prediction, cfg)
            # An embedded candidate (weaker evidence) continues the track only near the prediction
            # itself: not within a gate grown while the hand was unseen (the stub of an arm beside
            # the torso, after the hand went behind the back).
            # What a healthy skeleton said is no hand does not become the hand by drifting onto it.
            dist_h = [(dist(h.position, pos), h) for h in valid if id(h) not in cont_denied]
            inside = [(dd, h) for dd, h in dist_h if dd <= cfg.gate_m or (dd <= gate and not h.embedded)]
            if inside and min(dd for dd, _ in inside) > cfg.gate_m and hidden_now():
                inside = []  # hidden where predicted: it is there, unseen; what lies farther is not it
            if inside:
                followed = min(inside, key=lambda x: x[0])[1]
                # Patchy (skin in parts only: clothing) in as many searches in a row as a new hand
                # needs to be confirmed, and no healthy skeleton hand on it: what was followed is a
                # patch of a skin-coloured shirt, not the hand; it is let go (seen as a miss).
                self.patchy_run = self.patchy_run + 1 if followed.patchy and not _agrees(followed, skeleton_hands) \
                    else 0
                if self.patchy_run >= cfg.confirm_frames:
                    followed.reason, followed.detail = "patchy", PATCHY_DETAIL
                    valid = [h for h in valid if h is not followed]
                    followed = None
            if followed is not None:
                self.hidden = [z for z in self.hidden if z.track != self.followed_id]  # back in sight
                if followed.detail == LIMB_DETAIL:
                    followed.detail = None  # kept through the limb's box: it is the followed hand
                followed.track, followed.confirmed = self.followed_id, True

        # Gone where a nearer surface covers its prediction, in the first frame it is missed (not where
        # it was last seen: a hand reaching towards the camera covers that place itself; nor later, when
        # the prediction has drifted on with the last velocity, behind the hand's own surface).
        if (followed is None and prediction is not None and self.misses == 0
                and not any(z.track == self.followed_id for z in self.hidden) and hidden_now()):
            self.hidden.append(Hidden(prediction[0].copy(), t, self.followed_id))

        # Everything else: tentative tracks.
        for tr in self.tentative.values():
            tr.seen_now = False
        others = [h for h in valid if h is not followed]
        if not skeleton_hands:  # a healthy skeleton judges afresh what it sees now
            self._moved_denied(t, others, denied)
        free = dict(self.tentative)
        ends = end_verdicts(valid, skeleton_hands, resolution_m)
        for h in sorted(others, key=lambda x: dist(x.position, robot_m)):
            best: Tentative | None = None
            best_d = TENTATIVE_GATE_M
            for tr in free.values():
                dd = dist(tr.position_m, h.position)
                if dd < best_d:
                    best, best_d = tr, dd
            if best is None:
                best = Tentative(self._new_id(), h.position.copy(), t)
                self.tentative[best.id] = best
            else:
                del free[best.id]
                best.update(h.position, t)
            best.seen_now = True
            best.whole += 0 if h.cut else 1
            agree = _agrees(h, skeleton_hands)
            # A wider end of its region (an elbow, a shirt's corner) never starts or takes over a track,
            # and stays one until seen as its region's narrow end: widths behind a tip are noisy frame
            # to frame, the verdict is changed only by one the voxel grid resolves. Seen as no tip (a
            # region of its own), it is no end of anything.
            best.wider = ends.get(id(h), best.wider) if h.width_behind_m is not None else False
            if best.wider and not agree and id(h) not in denied:
                denied.add(id(h))
                h.detail = h.detail or WIDER_END_DETAIL
            best.strong = 0 if h.embedded else best.strong + 1
            best.denied = id(h) in denied
            h.track = best.id
            # Embedded in a same-depth surface (a shirt's shade fold, a palm flat on the chest), only
            # a healthy skeleton hand can vouch for it: it never earns the hand by persistence, nor
            # does one that is weak in every other frame (only frames in a row as strong evidence
            # count). Nor does one a healthy skeleton said is no hand, not moved since (the skeleton
            # now lost).
            h.confirmed = ((min(best.hits, best.strong) >= cfg.confirm_frames and id(h) not in denied)
                           or (agree and best.hits >= cfg.acquire_frames))
        for tid, tr in list(self.tentative.items()):
            if not tr.seen_now and covered(tr.position_m):  # type: ignore[operator]
                tr.hits -= 1
            if tr.hits <= 0 or t - tr.last_t > lost_after_s:
                del self.tentative[tid]

        def to_robot(h: Hypothesis) -> float:
            return dist(h.position, robot_m)

        confirmed = [h for h in others if h.confirmed]
        if followed is not None:
            self.misses = 0
            # The other hand came nearer: not another part of the followed hand's own limb (the elbow
            # of its bare arm: the same skin region, within a forearm of it), which is seen. Where a
            # healthy skeleton with both hand joints believable puts one on the followed hand, only a
            # candidate it puts the other on is the other hand (not the forearm reaching past it).
            vouched = len(skeleton_hands) >= 2 and _agrees(followed, skeleton_hands)
            nearer = [h for h in confirmed if to_robot(h) < to_robot(followed) - cfg.switch_margin_m
                      and not self._same_limb(h, followed, skeleton_hands)
                      and (not vouched or _agrees(h, skeleton_hands))]
            if nearer:
                return self._take(t, min(nearer, key=to_robot), followed, cfg)
            return followed
        if prediction is not None:
            self.misses += 1
            # A healthy skeleton hand where the followed hand is predicted, and seen there (skin at it,
            # not hidden in depth): the hand is there, too little of it found to be a whole hand (most
            # of it behind a box); it keeps its place however long the skin misses it.
            held = self._held(prediction, skeleton_hands, cfg)
            held_seen = held is not None and shown is not None and shown(held)
            if not held_seen and self.misses >= cfg.confirm_frames:
                # Missed as many times as a new hand needs to be confirmed: a confirmed one takes over.
                pool = confirmed
            elif held is None:
                # Not seen, and no healthy skeleton hand where it was: one the skeleton agrees with
                # takes over at once, unless it is farther from the robot than the followed hand was
                # predicted (by the switch margin): the hand nearest the robot, missed for a frame
                # (erased with the face beside it, hidden for a moment), is not given away to the
                # one resting farther off; that one waits as many misses as any other.
                limit = dist(prediction[0], robot_m) + cfg.switch_margin_m
                pool = [h for h in confirmed if _agrees(h, skeleton_hands) and to_robot(h) <= limit]
            else:
                # Not seen, but a healthy skeleton hand is still where it was predicted: hidden (the
                # robot's arm, an object in front of it), perhaps not gone. The other hand waits its
                # turn like one the skeleton does not vouch for, unless it is nearer the robot by the
                # margin, as it would take over from a seen hand.
                limit = dist(held, robot_m) - cfg.switch_margin_m
                pool = [h for h in confirmed if to_robot(h) < limit]
                # A candidate at that skeleton hand is the followed hand found again, beside where its
                # track predicted it (a fast hand outruns its prediction): taken at once.
                pool += [h for h in others if dist(h.position, held) <= AGREE_M and id(h) not in denied]
            if pool:
                return self._take(t, min(pool, key=to_robot), None, cfg)
        if prediction is None:
            ready = []
            for h in others:
                tr_h = self.tentative.get(h.track if h.track is not None else -1)
                agree = _agrees(h, skeleton_hands)
                # Cut by the image border, its size is unknown: it needs the skeleton or full
                # confirmation. Coming out from behind the border, it is acquired once seen whole
                # for as many frames as a new hand needs (its size is known only since then). Either
                # way only frames in a row as strong evidence count (``Tentative.strong``): a shirt's
                # fold flickering between a patch and a stub is strong in odd frames only. (A count
                # of one or more says this frame was strong too.)
                need = cfg.confirm_frames if h.cut else cfg.acquire_frames
                seen = (0 if tr_h is None else min(tr_h.hits, tr_h.strong) if h.cut
                        else min(tr_h.hits, tr_h.whole, tr_h.strong))
                if agree or (seen >= need and id(h) not in denied):
                    ready.append(h)
            if ready:
                return self._take(t, min(ready, key=to_robot), None, cfg)
        return None

    @staticmethod
    def _held(prediction: tuple[np.ndarray, np.ndarray], skeleton_hands: Sequence[np.ndarray],
              cfg: HandConfig) -> np.ndarray | None:
        """The healthy skeleton hand within the followed track's gate (its prediction, plus three
        predicted standard deviations), if any: the followed hand is there, unseen by the skin."""
        pos, gate = prediction[0], track_gate(prediction, cfg)
        near = [s for s in skeleton_hands if dist(s, pos) <= gate]
        return min(near, key=lambda s: dist(s, pos)) if near else None

    @staticmethod
    def _same_limb(h: Hypothesis, followed: Hypothesis, skeleton_hands: Sequence[np.ndarray]) -> bool:
        one = h.region == followed.region or h.region in followed.joined or followed.region in h.joined
        if not one or dist(h.position, followed.position) >= FOREARM_M:
            return False
        # Two hands whose fingertips touch are one skin region (and a hand's fingers split from its
        # palm by a depth step are joined to it as a limb): where a healthy skeleton puts a hand on
        # each, and neither on both, they are the two hands, not one limb.
        return not _two_hands(h, followed, skeleton_hands)

    def nearer_pending(self, t: float, followed_m: np.ndarray, robot_m: np.ndarray, cfg: HandConfig) -> bool:
        """Is a candidate seen lately nearer the robot than the followed hand, and not yet confirmed?
        Then it is worth searching the whole frame until it is (or it goes away)."""
        limit = dist(followed_m, robot_m) - cfg.switch_margin_m
        return any(t - tr.last_t <= 0.3 and not tr.denied and dist(tr.position_m, robot_m) < limit
                   for tr in self.tentative.values())

    def _take(self, t: float, h: Hypothesis, old: Hypothesis | None, cfg: HandConfig) -> Hypothesis:
        """``h`` becomes the followed hand; the previous one (if seen) goes on as a confirmed tentative."""
        if old is not None and self.followed_id is not None:
            self.tentative[self.followed_id] = Tentative(self.followed_id, old.position.copy(), t, cfg.confirm_frames,
                                                         whole=cfg.confirm_frames)
            old.track, old.confirmed = self.followed_id, True
        self.switched = True
        self.misses = 0
        self.patchy_run = 0
        # A hand taken up where one went out of sight is that hand, back.
        self.hidden = [z for z in self.hidden if dist(h.position, z.position_m) > cfg.gate_m]
        tid = h.track if h.track is not None else self._new_id()
        self.tentative.pop(tid, None)
        self.followed_id = tid
        h.track, h.confirmed = tid, True
        return h
