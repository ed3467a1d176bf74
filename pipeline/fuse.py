"""Multi-camera fusion: several cameras' ``/hand_followed`` reports -> one hand in the base frame.

``FuseCore`` is plain numpy and knows nothing of Zenoh or asyncio (``handtrack fuse`` feeds it
from Zenoh, the multi-camera evaluation from recorded runs). Each report is brought into the base
frame, kept as its camera's latest, and on each new report the fresh ones are:

1. aligned to the fusion time (the newest stamp): moved along their own velocity and made less
   certain by ``motion_sigma_m_s`` per second of age; older than ``max_age_s``: left out (stale);
2. gated: against the fused track's prediction when there is a recent track (a camera farther than
   ``gate_m`` is an outlier and counted), else the largest group of cameras that agree within
   ``gate_m`` (ties: the most certain) starts one. So a camera that jumps away (another hand, an
   object) never moves a live track; only after ``track_timeout_s`` without a fused position does
   a new track start wherever the cameras then agree;
3. fused by covariance (information form: ``P = (sum P_i^-1)^-1``, ``x = P sum P_i^-1 x_i``).

What it assumes: every camera's stamp is its frame's capture time on one clock (NTP/PTP across
machines), and its covariance is honest to within a factor of a few; a camera's report with no
covariance gets ``sigma_m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.config import Config, FuseConfig
from pipeline.geometry import quat_to_matrix


@dataclass(frozen=True)
class CameraReport:
    """One camera's ``/hand_followed`` message in the base frame (position None: no hand)."""

    camera: str
    seq: int
    stamp_s: float
    received_s: float  # local monotonic clock, for liveness
    position: np.ndarray | None
    covariance: np.ndarray | None  # 3x3, m^2
    velocity: np.ndarray | None
    reason: str | None = None  # why no position (the camera's, or a frame problem here)
    skeleton: bool = False  # the camera's body tracker had a hand to compare with


@dataclass(frozen=True)
class FusedHand:
    seq: int
    stamp_s: float
    position: np.ndarray | None
    covariance: np.ndarray | None
    velocity: np.ndarray | None
    cameras: tuple[str, ...]  # contributed
    rejected: tuple[str, ...]  # fresh with a hand but outside the gate
    reason: str | None
    skeleton: bool = False  # a contributing camera's body tracker had a hand to compare with


def _vec(d: Any) -> np.ndarray | None:
    if not isinstance(d, dict):
        return None
    v = np.array([d.get("x"), d.get("y"), d.get("z")], dtype=float)
    return v if np.isfinite(v).all() else None


def report_from_message(camera: str, msg: dict[str, Any], received_s: float, cfg: Config) -> CameraReport:
    """A camera's ``/hand_followed`` JSON message -> a base-frame report. A message in a frame that
    is neither the base frame nor transformable (no ``base_from_camera`` for this camera) becomes a
    report without position, with the reason."""
    raw = msg.get("stamp")
    stamp = float(raw) if isinstance(raw, (int, float)) and not isinstance(raw, bool) else math.nan
    raw_seq = msg.get("seq")
    seq = raw_seq if isinstance(raw_seq, int) else -1
    pos, vel = _vec(msg.get("position")), _vec(msg.get("velocity"))
    cov_list = msg.get("covariance")
    cov = None
    if isinstance(cov_list, list) and len(cov_list) == 9:
        c = np.asarray(cov_list, dtype=float).reshape(3, 3)
        cov = c if np.isfinite(c).all() else None
    if not math.isfinite(stamp):
        return CameraReport(camera, seq, math.nan, received_s, None, None, None, "message without a stamp")
    reason = msg.get("reason") if pos is None else None
    frame_id = msg.get("frame_id")
    if pos is not None and frame_id != cfg.robot.base_frame_id:
        cam = next((c for c in cfg.fuse.cameras if c.name == camera), None)
        if cam is None or cam.base_from_camera is None:
            return CameraReport(camera, seq, stamp, received_s, None, None, None,
                                f"position in frame {frame_id!r}, not {cfg.robot.base_frame_id!r}: set output.frame: "
                                f"base on that camera, or fuse.cameras[{camera}].base_from_camera here")
        R = quat_to_matrix(*cam.base_from_camera.rotation_xyzw)
        pos = R @ pos + np.asarray(cam.base_from_camera.translation_m)
        vel = None if vel is None else R @ vel
        cov = None if cov is None else R @ cov @ R.T
    return CameraReport(camera, seq, stamp, received_s, pos, cov, vel, reason, msg.get("skeleton") is True)


# What states() reports per camera (``/api/health`` and ``/metrics`` use this one list).
CAMERA_STATES = ("contributing", "no hand", "rejected", "stale", "dead", "waiting")


@dataclass
class CameraState:
    """What the fusion knows of one camera (for health and metrics)."""

    latest: CameraReport | None = None
    reports: int = 0
    contributed: int = 0
    rejected: int = 0  # gated out: disagreed with the fused track or the other cameras
    last_role: str = "waiting"  # contributing | rejected | no hand | stale


@dataclass
class FuseCore:
    """Latest report per camera; ``update`` fuses on each new one (see the module docstring)."""

    cameras: dict[str, CameraState] = field(default_factory=dict)
    seq: int = 0
    last_stamp: float = -math.inf
    track_pos: np.ndarray | None = None
    track_vel: np.ndarray | None = None
    track_stamp: float = -math.inf
    disagreements: int = 0

    def update(self, report: CameraReport, fc: FuseConfig) -> FusedHand | None:
        """Take one report; the fused hand at its stamp, or None when it is older than the last
        fused output (it is kept for the next fusion, never published out of order)."""
        st = self.cameras.setdefault(report.camera, CameraState())
        if st.latest is not None and report.stamp_s <= st.latest.stamp_s:
            return None  # a duplicate or out-of-order report from this camera
        st.latest = report
        st.reports += 1
        if report.stamp_s < self.last_stamp:
            return None
        return self._fuse(report.stamp_s, fc)

    def _fuse(self, t: float, fc: FuseConfig) -> FusedHand:
        names = [c.name for c in fc.cameras] if fc.cameras else sorted(self.cameras)
        xs, ps, vs, who, skel = [], [], [], [], []
        for name in names:
            st = self.cameras.get(name)
            if st is None or st.latest is None:
                continue
            r = st.latest
            age = t - r.stamp_s
            if age > fc.max_age_s:
                st.last_role = "stale"
                continue
            if r.position is None:
                st.last_role = "no hand"
                continue
            dt = max(age, 0.0)
            x = r.position + (r.velocity * dt if r.velocity is not None else 0.0)
            p = r.covariance if r.covariance is not None else np.eye(3) * fc.sigma_m ** 2
            p = p + np.eye(3) * (fc.motion_sigma_m_s * dt) ** 2 + np.eye(3) * 1e-8  # never singular
            xs.append(x)
            ps.append(p)
            vs.append(r.velocity)
            who.append(name)
            skel.append(r.skeleton)
        keep = self._gate(t, xs, ps, fc)
        rejected = tuple(who[i] for i in range(len(who)) if i not in keep)
        for name in rejected:
            self.cameras[name].rejected += 1
            self.cameras[name].last_role = "rejected"
        self.disagreements += len(rejected)
        self.seq += 1
        self.last_stamp = t
        if not keep:
            reason = ("cameras disagree with the fused track" if who else
                      "no camera sees the hand" if any(s.latest is not None for s in self.cameras.values())
                      else "no camera report yet")
            if t - self.track_stamp > fc.track_timeout_s:
                self.track_pos = self.track_vel = None
            return FusedHand(self.seq, t, None, None, None, (), rejected, reason)
        info = sum(np.linalg.inv(ps[i]) for i in keep)
        cov = np.linalg.inv(info)
        pos = cov @ sum(np.linalg.solve(ps[i], xs[i]) for i in keep)
        kv = [i for i in keep if vs[i] is not None]
        vel = None
        if kv:
            w = np.array([1.0 / np.trace(ps[i]) for i in kv])
            vel = sum(wi * vs[i] for wi, i in zip(w, kv, strict=True)) / w.sum()
        used = tuple(who[i] for i in keep)
        for name in used:
            self.cameras[name].contributed += 1
            self.cameras[name].last_role = "contributing"
        self.track_pos, self.track_vel, self.track_stamp = pos, vel, t
        return FusedHand(self.seq, t, pos, cov, vel, used, rejected, None, any(skel[i] for i in keep))

    def _gate(self, t: float, xs: list[np.ndarray], ps: list[np.ndarray], fc: FuseConfig) -> list[int]:
        if not xs:
            return []
        if self.track_pos is not None and t - self.track_stamp <= fc.track_timeout_s:
            dt = max(t - self.track_stamp, 0.0)
            pred = self.track_pos + (self.track_vel * dt if self.track_vel is not None else 0.0)
            # The gate grows with the time the track was not seen (the hand may have moved).
            gate = fc.gate_m + fc.motion_sigma_m_s * dt
            return [i for i, x in enumerate(xs) if float(np.linalg.norm(x - pred)) <= gate]
        # No track: the largest group that agrees; a tie goes to the most certain group.
        best: list[int] = []
        best_key = (0, -math.inf)
        for xi in xs:
            group = [j for j, xj in enumerate(xs) if float(np.linalg.norm(xj - xi)) <= fc.gate_m]
            key = (len(group), -sum(float(np.trace(ps[j])) for j in group))
            if key > best_key:
                best, best_key = group, key
        return best

    def states(self, now_s: float, fc: FuseConfig) -> dict[str, dict[str, Any]]:
        """Per configured camera: state, reason, age of its newest report (s), counts."""
        out: dict[str, dict[str, Any]] = {}
        for cam in fc.cameras:
            st = self.cameras.get(cam.name)
            if st is None or st.latest is None:
                out[cam.name] = {"state": "waiting", "reason": "no report yet", "age_s": None, "reports": 0,
                                 "contributed": 0, "rejected": 0}
                continue
            r = st.latest
            age = now_s - r.received_s
            if age > fc.dead_s:
                state, reason = "dead", f"no report for {age:.1f} s"
            elif age > fc.max_age_s:
                state, reason = "stale", f"newest report {age * 1000:.0f} ms old"
            elif st.last_role == "rejected":
                state, reason = "rejected", "disagrees with the fused track"
            elif r.position is None:
                state, reason = "no hand", r.reason or "no hand in view"
            else:
                state, reason = st.last_role, None
            out[cam.name] = {"state": state, "reason": reason, "age_s": round(age, 3), "reports": st.reports,
                             "contributed": st.contributed, "rejected": st.rejected}
        return out
