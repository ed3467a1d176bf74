"""``handtrack skin``: the configured colour test on still photographs, with per-person calibration.

An operator checks the settings on a snapshot of the workplace; the colour stage is measured on
photographs with skin masks. For each image: the configured test (``skin.color_space``) on every
pixel, or, with ``--calibrate auto``, the calibrated test: the faces in the photo (OpenCV's Haar
frontal-face cascade) give each person's skin colour (``colour.fit_person`` on the middle of the
face), and a pixel is skin when it is near one of them and the trained model does not rule it out
(``skin.calibration.max_distance``, ``min_llr``). No face found: the configured test, and it says so.
With ``--truth DIR`` (masks of the same stem, > 127 = skin) pooled pixel precision, recall and F1
are computed, for the test used and, in the same run, for the fixed RGB rule of Kovac et al. (2003).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pipeline.config import Config
from pipeline.skin.colour import PersonModel, fit_person, kovac, person_mask, skin_mask

IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".webp")
CASCADE = "haarcascade_frontalface_default.xml"


class PhotoError(ValueError):
    pass


def images_in(paths: Sequence[str | Path]) -> list[Path]:
    """The image files named, or in the directories named, sorted; an error naming what is missing."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            out += sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_EXTS)
        elif p.is_file():
            out.append(p)
        else:
            raise PhotoError(f"{p}: no such file or directory")
    if not out:
        raise PhotoError("no images (png, jpg, bmp, tif, ppm, webp) among " + ", ".join(map(str, paths)))
    return out


def read_rgb(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise PhotoError(f"{path}: not a readable image")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def find_truth(truth_dir: Path, stem: str) -> Path:
    for ext in IMAGE_EXTS:
        for cand in (truth_dir / f"{stem}{ext}", truth_dir / f"{stem}{ext.upper()}"):
            if cand.is_file():
                return cand
    raise PhotoError(f"{truth_dir}: no mask for '{stem}' (expected {stem}.png or another image type)")


_cascade: cv2.CascadeClassifier | None = None


def faces(rgb: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Frontal faces (u0, v0, u1, v1), at least 3 % of the image's shorter side."""
    global _cascade
    if _cascade is None:
        _cascade = cv2.CascadeClassifier(cv2.data.haarcascades + CASCADE)  # type: ignore[attr-defined]
    grey = cv2.equalizeHist(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    side = max(int(0.03 * min(grey.shape)), 20)
    boxes = _cascade.detectMultiScale(grey, scaleFactor=1.1, minNeighbors=5, minSize=(side, side))
    return [(int(x), int(y), int(x + w), int(y + h)) for x, y, w, h in (boxes if len(boxes) else [])]


def face_skin(rgb: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """Pixels of a face's middle (cheeks, nose, forehead): half its width, 25-80 % of its height."""
    u0, v0, u1, v1 = box
    w, h = u1 - u0, v1 - v0
    patch = rgb[v0 + int(0.25 * h): v0 + int(0.8 * h), u0 + int(0.25 * w): u0 + int(0.75 * w)]
    return patch.reshape(-1, 3)


@dataclass
class PhotoResult:
    path: Path
    mask: np.ndarray  # bool (H,W)
    faces: list[tuple[int, int, int, int]] = field(default_factory=list)
    people: list[PersonModel] = field(default_factory=list)
    calibrated: bool = False


def classify(rgb: np.ndarray, cfg: Config, calibrate: str) -> PhotoResult:
    """The skin mask of one photograph: configured test, or calibrated from its faces."""
    h, w = rgb.shape[:2]
    px = rgb.reshape(-1, 3)
    res = PhotoResult(Path(), np.zeros((h, w), bool))
    if calibrate == "auto":
        res.faces = faces(rgb)
        res.people = [m for m in (fit_person(face_skin(rgb, b)) for b in res.faces) if m is not None]
    if res.people:
        cal = cfg.skin.calibration
        res.mask = person_mask(px, res.people, cal.max_distance, cal.min_llr).reshape(h, w)
        res.calibrated = True
    else:
        res.mask = skin_mask(px, cfg.skin.color_space, cfg.skin).reshape(h, w)
    return res


@dataclass
class Counts:
    tp: int = 0
    fp: int = 0
    fn: int = 0

    def add(self, pred: np.ndarray, truth: np.ndarray) -> None:
        self.tp += int((pred & truth).sum())
        self.fp += int((pred & ~truth).sum())
        self.fn += int((~pred & truth).sum())

    def scores(self) -> dict[str, float]:
        p = self.tp / max(self.tp + self.fp, 1)
        r = self.tp / max(self.tp + self.fn, 1)
        return {"precision": round(p, 4), "recall": round(r, 4), "f1": round(2 * p * r / max(p + r, 1e-9), 4)}


def run_photos(inputs: Sequence[str | Path], out: Path, cfg: Config, calibrate: str = "none",
               truth: Path | None = None, progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Write one mask PNG per input into ``out``; with ``truth``, the pooled scores."""
    paths = images_in(inputs)
    stems = [p.stem for p in paths]
    dup = sorted({s for s in stems if stems.count(s) > 1})
    if dup:
        raise PhotoError(f"two inputs share the stem {dup[0]!r}: their masks would overwrite each other")
    out.mkdir(parents=True, exist_ok=True)
    used, rule = Counts(), Counts()
    per: list[dict[str, Any]] = []
    for k, path in enumerate(paths):
        rgb = read_rgb(path)
        res = classify(rgb, cfg, calibrate)
        cv2.imwrite(str(out / f"{path.stem}.png"), res.mask.astype(np.uint8) * 255)
        item: dict[str, Any] = {"image": path.name, "faces": len(res.faces), "calibrated": res.calibrated,
                                "skin_pct": round(100.0 * float(res.mask.mean()), 2)}
        if truth is not None:
            tpath = find_truth(truth, path.stem)
            t = cv2.imread(str(tpath), cv2.IMREAD_GRAYSCALE)
            if t is None:
                raise PhotoError(f"{tpath}: not a readable image")
            if t.shape != res.mask.shape:
                raise PhotoError(f"{tpath}: mask is {t.shape[1]}x{t.shape[0]}, image {path.name} is "
                                 f"{res.mask.shape[1]}x{res.mask.shape[0]}")
            tm = t > 127
            used.add(res.mask, tm)
            rule.add(kovac(rgb.reshape(-1, 3)).reshape(tm.shape), tm)
            c = Counts()
            c.add(res.mask, tm)
            item |= c.scores()
        per.append(item)
        if progress is not None:
            progress(f"{k + 1}/{len(paths)} {path.name}: " + (
                f"calibrated from {len(res.people)} face(s)" if res.calibrated else
                ("no face found, uncalibrated" if calibrate == "auto" else cfg.skin.color_space)))
    summary: dict[str, Any] = {"images": len(paths), "calibrate": calibrate, "color_space": cfg.skin.color_space,
                               "calibrated_images": sum(1 for p in per if p["calibrated"]), "per_image": per}
    if truth is not None:
        summary["scores"] = used.scores()
        summary["kovac_scores"] = rule.scores()
    return summary
