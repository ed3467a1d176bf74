"""The project's recording format: one ``.npz`` file.

Required: ``rgb`` uint8 (N,H,W,3) RGB order; ``depth`` uint16 (N,H,W) millimetres, 0 = no
reading, registered to ``rgb``; ``stamp`` float64 (N,) seconds; ``K`` float64 (3,3).
Optional: ``skeleton`` float32 (N,15,3) metres, camera frame, NaN where untracked (joint order of
``config.JOINT_NAMES``); ``hand_gt`` and ``face_gt`` float32 (N,3), NaN where absent; ``faces_gt`` float32 (N,F,3),
every person's head centre (for scoring face confusions).
Unknown keys are ignored. Any missing key or wrong shape/dtype raises ``RecordingError`` naming it.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.messages import Frame


class RecordingError(ValueError):
    pass


@dataclass(frozen=True, eq=False)
class Recording:
    rgb: np.ndarray
    depth: np.ndarray
    stamp: np.ndarray
    K: np.ndarray
    skeleton: np.ndarray | None = None
    hand_gt: np.ndarray | None = None
    face_gt: np.ndarray | None = None
    faces_gt: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.stamp.shape[0])

    def frame(self, i: int, seq: int | None = None, stamp_s: float | None = None) -> Frame:
        def opt(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[i]

        return Frame(
            seq=i if seq is None else seq,
            stamp_s=float(self.stamp[i]) if stamp_s is None else stamp_s,
            rgb=self.rgb[i],
            depth_mm=self.depth[i],
            K=self.K,
            skeleton_m=opt(self.skeleton),
            hand_gt_m=opt(self.hand_gt),
            face_gt_m=opt(self.face_gt),
            faces_gt_m=opt(self.faces_gt),
        )

    @staticmethod
    def from_frames(frames: list[Frame]) -> Recording:
        if not frames:
            raise RecordingError("no frames to record")

        def stack(attr: str, dtype: type) -> np.ndarray | None:
            vals = [getattr(f, attr) for f in frames]
            if all(v is None for v in vals):
                return None
            return np.stack([np.full(3, np.nan) if v is None else v for v in vals]).astype(dtype)

        return Recording(
            rgb=np.stack([f.rgb for f in frames]).astype(np.uint8),
            depth=np.stack([f.depth_mm for f in frames]).astype(np.uint16),
            stamp=np.array([f.stamp_s for f in frames], dtype=np.float64),
            K=np.asarray(frames[0].K, dtype=np.float64),
            skeleton=stack("skeleton_m", np.float32),
            hand_gt=stack("hand_gt_m", np.float32),
            face_gt=stack("face_gt_m", np.float32),
            faces_gt=stack("faces_gt_m", np.float32),
        )


def _check(name: str, a: np.ndarray, dtype: type, shape: tuple[int | None, ...]) -> None:
    if a.dtype != np.dtype(dtype):
        raise RecordingError(f"key '{name}': dtype {a.dtype}, expected {np.dtype(dtype)}")
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape, strict=True)):
        want = "(" + ",".join("*" if s is None else str(s) for s in shape) + ")"
        raise RecordingError(f"key '{name}': shape {a.shape}, expected {want}")


def load_recording(path: str | Path) -> Recording:
    p = Path(path)
    if not p.is_file():
        raise RecordingError(f"{p}: no such recording")
    try:
        data = np.load(p, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise RecordingError(f"{p}: not a readable .npz recording ({exc})") from None
    with data:
        missing = [k for k in ("rgb", "depth", "stamp", "K") if k not in data.files]
        if missing:
            raise RecordingError(f"{p}: missing required key(s) {', '.join(repr(k) for k in missing)}")
        try:
            arrays = {k: data[k] for k in ("rgb", "depth", "stamp", "K", "skeleton", "hand_gt", "face_gt", "faces_gt")
                      if k in data.files}
        except (ValueError, zipfile.BadZipFile, OSError) as exc:
            raise RecordingError(f"{p}: corrupt array data ({exc})") from None
    rgb, depth, stamp, K = arrays["rgb"], arrays["depth"], arrays["stamp"], arrays["K"]
    _check("rgb", rgb, np.uint8, (None, None, None, 3))
    n, h, w = rgb.shape[:3]
    if n == 0:
        raise RecordingError("key 'rgb': recording has no frames")
    _check("depth", depth, np.uint16, (n, h, w))
    _check("stamp", stamp, np.float64, (n,))
    _check("K", K, np.float64, (3, 3))
    faces = arrays.get("faces_gt")
    for key, shape in (("skeleton", (n, 15, 3)), ("hand_gt", (n, 3)), ("face_gt", (n, 3)),
                       ("faces_gt", (n, None if faces is None else faces.shape[1], 3))):
        if key in arrays:
            _check(key, arrays[key], np.float32, shape)
    return Recording(rgb, depth, stamp, K, arrays.get("skeleton"), arrays.get("hand_gt"), arrays.get("face_gt"),
                     faces)


def save_recording(rec: Recording, path: str | Path) -> None:
    arrays = {"rgb": rec.rgb, "depth": rec.depth, "stamp": rec.stamp, "K": rec.K}
    for key in ("skeleton", "hand_gt", "face_gt", "faces_gt"):
        val = getattr(rec, key)
        if val is not None:
            arrays[key] = val
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)  # type: ignore[arg-type]
    tmp.replace(p)
