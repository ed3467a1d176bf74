"""The skin branch node: one frame in, ``/object`` (the skin hand nearest the robot) out."""

from __future__ import annotations

import numpy as np

from pipeline.config import JOINT_NAMES, Config
from pipeline.messages import Cluster, Frame, Joints, SkinResult, vec3
from pipeline.skin.clusters import euclidean_clusters
from pipeline.skin.colour import skin_mask
from pipeline.skin.depth import back_project, depth_candidates
from pipeline.skin.face import outside_head

HEAD = JOINT_NAMES.index("head")


def palm_centre(surface_m: np.ndarray, offset_m: float) -> np.ndarray:
    """Move a visible-surface point ``offset_m`` farther along its camera ray, to the palm centre."""
    n = float(np.linalg.norm(surface_m))
    return surface_m if n == 0 else surface_m * (1.0 + offset_m / n)


class SkinNode:
    """Skin branch. Consumes a ``Frame`` and the latest ``Joints`` (for /head); produces ``SkinResult``.

    Order of work, cheapest cut first: depth band -> colour threshold on the surviving pixels ->
    back-projection -> face removal -> clustering -> the cluster nearest the robot. Each cluster's
    position is the median of its points (robust to depth noise and edge pixels) moved back by
    ``skin.palm_offset_m`` to the palm centre. CPU-bound: the engine runs it off the event loop.
    """

    name = "skin"

    def __init__(self) -> None:
        self.waiting_reason: str | None = None
        self._last_head: tuple[tuple[float, float, float], float] | None = None

    def open(self) -> None:
        self.waiting_reason = None

    def close(self) -> None:
        pass

    def _head(self, cfg: Config, frame: Frame, joints: Joints | None) -> tuple[float, float, float] | None:
        if joints is not None:
            head = joints.get(HEAD)
            if head is not None:
                self._last_head = (head, joints.stamp_s)
        if self._last_head is None:
            return None
        head, stamp = self._last_head
        return head if abs(frame.stamp_s - stamp) <= cfg.face.head_max_age_s else None

    def _result(self, frame: Frame, reason: str, depth_points: int = 0, skin_points: int = 0,
                face_removed_points: int = 0) -> SkinResult:
        self.waiting_reason = reason
        return SkinResult(frame.seq, frame.stamp_s, None, skin_points=skin_points, depth_points=depth_points,
                          face_removed_points=face_removed_points, reason=reason)

    def process(self, cfg: Config, frame: Frame, joints: Joints | None = None) -> SkinResult:
        sc = cfg.skin
        u, v, z = depth_candidates(frame.depth_mm, sc.depth.near_m, sc.depth.far_m, sc.stride)
        n_depth = int(z.size)
        if n_depth == 0:
            return self._result(frame, f"no depth reading in range {sc.depth.near_m}-{sc.depth.far_m} m")
        is_skin = skin_mask(frame.rgb[v, u], sc.color_space, sc)
        u, v, z = u[is_skin], v[is_skin], z[is_skin]
        n_skin = int(z.size)
        if n_skin == 0:
            return self._result(frame, f"no {sc.color_space} skin pixels in depth range", depth_points=n_depth)
        pts = back_project(u, v, z, frame.K)

        removed = 0
        head = self._head(cfg, frame, joints) if cfg.face.remove_near_head else None
        if head is not None:
            keep = outside_head(pts, head, cfg.face.radius_m)
            removed = int(n_skin - keep.sum())
            pts, u, v = pts[keep], u[keep], v[keep]
        counts = (n_depth, n_skin, removed)
        if pts.shape[0] == 0:
            return self._result(frame, "all skin points lie within the face radius", *counts)

        cc = sc.cluster
        cl = euclidean_clusters(pts, cc.voxel_m, cc.tolerance_m, cc.min_points, cc.max_points)
        if cl.count == 0:
            return self._result(frame, f"no skin cluster of {cc.min_points}-{cc.max_points} points", *counts)

        robot = np.asarray(cfg.robot.position_m)
        clusters = []
        for k in range(cl.count):
            members = cl.labels == k
            centre = palm_centre(np.median(pts[members], axis=0).astype(np.float64), sc.palm_offset_m)
            cu, cv = u[members], v[members]
            clusters.append(Cluster(
                position_m=vec3(centre) or (0.0, 0.0, 0.0),
                points=int(cl.sizes[k]),
                bbox_px=(int(cu.min()), int(cv.min()), int(cu.max()), int(cv.max())),
                distance_to_robot_m=float(np.linalg.norm(centre - robot)),
            ))
        best = min(clusters, key=lambda c: c.distance_to_robot_m)
        self.waiting_reason = None
        return SkinResult(frame.seq, frame.stamp_s, best.position_m, tuple(clusters), skin_points=n_skin,
                          depth_points=n_depth, face_removed_points=removed)
