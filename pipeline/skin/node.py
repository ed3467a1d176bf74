"""The skin branch node: one frame in, ``/object`` (the skin hand nearest the robot) out."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from pipeline.config import JOINT_NAMES, Config, SkinConfig
from pipeline.messages import Cluster, Frame, Joints, SkinResult, Vec3, vec3
from pipeline.skin.adaptive import ThresholdTuner
from pipeline.skin.clusters import euclidean_clusters
from pipeline.skin.colour import skin_mask
from pipeline.skin.depth import back_project, depth_candidates
from pipeline.skin.face import outside_head
from pipeline.skin.facedetect import FaceBoxes
from pipeline.skin.track import HandTrack, search_region

HEAD = JOINT_NAMES.index("head")
HANDS = (JOINT_NAMES.index("left_hand"), JOINT_NAMES.index("right_hand"))
FACE_BOX_GROW = 0.15
NEARER_HINT_M = 0.05


def palm_centre(surface_m: np.ndarray, offset_m: float) -> np.ndarray:
    """Move a visible-surface point ``offset_m`` farther along its camera ray, to the palm centre."""
    n = float(np.linalg.norm(surface_m))
    return surface_m if n == 0 else surface_m * (1.0 + offset_m / n)


def in_boxes(u: np.ndarray, v: np.ndarray, boxes: tuple[tuple[int, int, int, int], ...]) -> np.ndarray:
    inside = np.zeros(u.shape, dtype=bool)
    for u0, v0, u1, v1 in boxes:
        gu, gv = FACE_BOX_GROW * (u1 - u0), FACE_BOX_GROW * (v1 - v0)
        inside |= (u >= u0 - gu) & (u <= u1 + gu) & (v >= v0 - gv) & (v <= v1 + gv)
    return inside


@dataclass
class _Search:
    result: SkinResult
    cand: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # depth-band (u, v, z) searched
    hand_bbox: tuple[int, int, int, int] | None = None
    hand_surface_z: float | None = None


class SkinNode:
    """Skin branch. Consumes a ``Frame``, the latest ``Joints`` (for /head) and the latest
    ``FaceBoxes``; produces ``SkinResult``.

    Order of work, cheapest cut first: search region (Kalman prediction) -> depth band -> colour
    threshold on the surviving pixels (configured or tuned ranges) -> back-projection -> face
    removal (head radius, behind the face) -> clustering -> removal of face-detector and oversized
    clusters -> the cluster nearest the robot. A cluster's position is the median of its points
    (robust to depth noise and edge pixels) moved back by ``skin.palm_offset_m`` to the palm
    centre. CPU-bound: the engine runs it off the event loop.
    """

    name = "skin"

    def __init__(self) -> None:
        self.waiting_reason: str | None = None
        self.tuner = ThresholdTuner()
        self.track = HandTrack()
        self._last_head: tuple[Vec3, float] | None = None
        self._since_full = 0

    def open(self) -> None:
        self.waiting_reason = None
        self.track.reset()

    def close(self) -> None:
        pass

    # -- inputs -------------------------------------------------------------------------------

    def _fresh_faces(self, cfg: Config, frame: Frame, faces: FaceBoxes | None) -> FaceBoxes | None:
        if faces is None or not cfg.face.detector.enabled:
            return None
        return faces if abs(frame.stamp_s - faces.stamp_s) <= cfg.face.detector.max_age_s else None

    def _head(self, cfg: Config, frame: Frame, joints: Joints | None, faces: FaceBoxes | None) -> Vec3 | None:
        """The head to remove around: the skeleton's /head, else a detected face, else the last one
        seen (within ``face.head_max_age_s``), so face removal holds when the skeleton is lost."""
        head = joints.get(HEAD) if joints is not None else None
        if head is not None and abs(frame.stamp_s - joints.stamp_s) <= cfg.face.head_max_age_s:  # type: ignore[union-attr]
            self._last_head = (head, joints.stamp_s)  # type: ignore[union-attr]
        elif faces is not None:
            centres = [c for c in faces.centres_m if c is not None]
            if centres:
                self._last_head = (centres[0], faces.stamp_s)
        if self._last_head is None:
            return None
        head, stamp = self._last_head
        return head if abs(frame.stamp_s - stamp) <= cfg.face.head_max_age_s else None

    @staticmethod
    def _skeleton_hand_nearer(cfg: Config, frame: Frame, joints: Joints | None, predicted: np.ndarray) -> bool:
        """Does the skeleton put a hand nearer the robot than the tracked one? Then the whole frame
        is searched: the hand nearest the robot may have changed (the region would miss it)."""
        if joints is None or abs(frame.stamp_s - joints.stamp_s) > cfg.selector.skeleton_max_age_s:
            return False
        robot = np.asarray(cfg.robot.position_m)
        tracked = float(np.linalg.norm(predicted - robot))
        for j in HANDS:
            h = joints.get(j)
            if h is not None and np.linalg.norm(np.asarray(h) - predicted) > cfg.track.roi_margin_m and (
                    float(np.linalg.norm(np.asarray(h) - robot)) < tracked - NEARER_HINT_M):
                return True
        return False

    def _colour_first(self, frame: Frame, sc: SkinConfig, stride: int,
                      roi: tuple[int, int, int, int] | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The original's order: the colour test on every sampled pixel, then the depth band."""
        h, w = frame.shape
        u0, v0, u1, v1 = roi if roi is not None else (0, 0, w, h)
        vv, uu = np.mgrid[-(-v0 // stride) * stride:v1:stride, -(-u0 // stride) * stride:u1:stride]
        uu, vv = uu.ravel(), vv.ravel()
        colour_ok = skin_mask(frame.rgb[vv, uu], sc.color_space, sc, self.tuner.ranges(sc))
        uu, vv = uu[colour_ok], vv[colour_ok]
        d = frame.depth_mm[vv, uu]
        band = (d > 0) & (d >= sc.depth.near_m * 1000) & (d <= sc.depth.far_m * 1000)
        # Already skin: the caller's colour test passes them all again (the slow path pays twice).
        return uu[band], vv[band], d[band].astype(np.float32) * np.float32(0.001)

    # -- one search ---------------------------------------------------------------------------

    def _search(self, cfg: Config, frame: Frame, head: Vec3 | None, faces: FaceBoxes | None,
                roi: tuple[int, int, int, int] | None) -> _Search:
        sc = cfg.skin
        h, w = frame.shape
        stride = max(1, round(sc.stride * w / 640))
        searched = (roi[2] - roi[0]) * (roi[3] - roi[1]) if roi is not None else h * w

        def empty(reason: str, depth_points: int = 0, skin_points: int = 0, face_removed_points: int = 0,
                  removed_clusters: int = 0) -> _Search:
            return _Search(SkinResult(frame.seq, frame.stamp_s, None, reason=reason, roi_px=roi, searched_px=searched,
                                      depth_points=depth_points, skin_points=skin_points,
                                      face_removed_points=face_removed_points, removed_clusters=removed_clusters),
                           cand)

        if sc.depth_first:
            u, v, z = depth_candidates(frame.depth_mm, sc.depth.near_m, sc.depth.far_m, stride, roi)
        else:
            u, v, z = self._colour_first(frame, sc, stride, roi)
        cand: tuple[np.ndarray, np.ndarray, np.ndarray] | None = (u, v, z)
        n_depth = int(z.size)
        if n_depth == 0:
            where = " in the search region" if roi is not None else ""
            cand = None
            return empty(f"no depth reading in range {sc.depth.near_m}-{sc.depth.far_m} m{where}")
        is_skin = skin_mask(frame.rgb[v, u], sc.color_space, sc, self.tuner.ranges(sc))
        u, v, z = u[is_skin], v[is_skin], z[is_skin]
        n_skin = int(z.size)
        if n_skin == 0:
            return empty(f"no {sc.color_space} skin pixels in depth range", depth_points=n_depth)
        pts = back_project(u, v, z, frame.K)

        keep = np.ones(n_skin, dtype=bool)
        if head is not None and cfg.face.remove_near_head:
            keep &= outside_head(pts, head, cfg.face.radius_m)
        if head is not None and cfg.face.drop_behind:
            keep &= pts[:, 2] <= head[2] + cfg.face.behind_margin_m
        removed = int(n_skin - keep.sum())
        pts, u, v = pts[keep], u[keep], v[keep]
        if pts.shape[0] == 0:
            return empty("all skin points lie at the face", n_depth, n_skin, removed)

        cc = sc.cluster
        cl = euclidean_clusters(pts, cc.voxel_m, cc.tolerance_m, cc.min_points, cc.max_points)
        robot = np.asarray(cfg.robot.position_m)
        face_boxes = faces.boxes_px if faces is not None else ()
        clusters, dropped, best_k, best_surface_z = [], 0, -1, 0.0
        for k in range(cl.count):
            members = cl.labels == k
            mp, cu, cv = pts[members], u[members], v[members]
            p5, p95 = np.percentile(mp, [5, 95], axis=0)
            if float((p95 - p5).max()) > cc.max_extent_m:
                dropped += 1  # a box, the floor, a wall: no hand is that big
                continue
            if face_boxes and float(in_boxes(cu, cv, face_boxes).mean()) >= cfg.face.detector.overlap:
                dropped += 1  # the face detector says this is a face
                continue
            surface = np.median(mp, axis=0).astype(np.float64)
            centre = palm_centre(surface, sc.palm_offset_m)
            clusters.append(Cluster(
                position_m=vec3(centre) or (0.0, 0.0, 0.0),
                points=int(cl.sizes[k]),
                bbox_px=(int(cu.min()), int(cv.min()), int(cu.max()), int(cv.max())),
                distance_to_robot_m=float(np.linalg.norm(centre - robot)),
            ))
            if best_k < 0 or clusters[-1].distance_to_robot_m < clusters[best_k].distance_to_robot_m:
                best_k = len(clusters) - 1
                best_surface_z = float(surface[2])
        if not clusters:
            why = f"no skin cluster of {cc.min_points}-{cc.max_points} points" if cl.count == dropped == 0 else (
                f"every skin cluster removed (face or larger than {cc.max_extent_m} m)")
            return empty(why, n_depth, n_skin, removed, dropped)
        best = clusters[best_k]
        return _Search(SkinResult(frame.seq, frame.stamp_s, best.position_m, tuple(clusters), roi_px=roi,
                                  searched_px=searched, removed_clusters=dropped, depth_points=n_depth,
                                  skin_points=n_skin, face_removed_points=removed),
                       cand, best.bbox_px, best_surface_z)

    # -- the frame ----------------------------------------------------------------------------

    def process(self, cfg: Config, frame: Frame, joints: Joints | None = None,
                faces: FaceBoxes | None = None) -> SkinResult:
        tc = cfg.track
        faces = self._fresh_faces(cfg, frame, faces)
        head = self._head(cfg, frame, joints, faces)
        pred = self.track.predict(frame.stamp_s, tc) if tc.kalman else None
        if not tc.kalman:
            self.track.reset()
        roi = None
        if (pred is not None and tc.roi and self._since_full + 1 < tc.full_frame_every
                and not self._skeleton_hand_nearer(cfg, frame, joints, pred[0])):
            roi = search_region(pred[0], pred[1], frame.K, frame.shape, tc)
        s = self._search(cfg, frame, head, faces, roi)
        searched = s.result.searched_px
        if s.result.object_m is None and roi is not None:
            s = self._search(cfg, frame, head, faces, None)  # lost in the region: the whole frame
            searched += s.result.searched_px
        self._since_full = 0 if s.result.roi_px is None else self._since_full + 1

        res = s.result
        if res.object_m is not None and tc.kalman:
            self.track.update(frame.stamp_s, res.object_m, tc)
        self._adapt(cfg, frame, s, head)
        filtered = cov = vel = None
        if self.track.active:
            filtered = vec3(self.track.position())
            vel = vec3(self.track.velocity())
            cov = tuple(float(x) for x in self.track.covariance().ravel())
        self.waiting_reason = res.reason if res.object_m is None else None
        return dataclasses.replace(res, filtered_m=filtered, covariance_m2=cov, velocity_m_s=vel, searched_px=searched)

    def _adapt(self, cfg: Config, frame: Frame, s: _Search, head: Vec3 | None) -> None:
        sc = cfg.skin
        if not sc.adaptive.enabled or s.cand is None:
            return
        u, v, z = s.cand
        if s.hand_bbox is not None and s.hand_surface_z is not None:
            u0, v0, u1, v1 = s.hand_bbox
            sel = (u >= u0) & (u <= u1) & (v >= v0) & (v <= v1) & (np.abs(z - s.hand_surface_z) < 0.05)
            self.tuner.update(sc, frame.rgb[v[sel], u[sel]])
        elif self.tuner.updates == 0 and head is not None and head[2] > 0.3:
            # Nothing tracked yet: learn from the face, the skin the skeleton points at.
            r_px = frame.K[0, 0] * 0.06 / head[2]
            hu = frame.K[0, 0] * head[0] / head[2] + frame.K[0, 2]
            hv = frame.K[1, 1] * head[1] / head[2] + frame.K[1, 2]
            sel = (np.abs(u - hu) < r_px) & (np.abs(v - hv) < r_px) & (np.abs(z - (head[2] - 0.08)) < 0.06)
            self.tuner.update(sc, frame.rgb[v[sel], u[sel]], gate_scale=2.5, percentiles=(15.0, 85.0))
