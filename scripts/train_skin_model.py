"""Train the skin colour model (``skin.color_space: model``): a Bayesian histogram lookup table.

    .venv/bin/python scripts/train_skin_model.py Skin_NonSkin.txt [--out pipeline/skin/models/skin_lut.npz]

Data: the UCI "Skin Segmentation" data set (Bhatt and Dhall, 2009; UCI Machine Learning Repository,
doi:10.24432/C5T30C; licence CC BY 4.0): 245,057 B,G,R pixel samples (50,859 skin) taken from face
photographs of the Color FERET and PAL databases, people of every age group, of white, black and
Asian origin, and both genders. The file is the UCI one, as mirrored in the GitHub repository
ClaudiuGeorgiu/Classification (``Skin_NonSkin.txt``; its header says r,g,b but the columns are the
UCI's B,G,R). No benchmark set (Pratheepan, SFA, ECU, HGR) is used for training or for choosing
anything here.

Model: skin and non-skin histograms over (Y, Cr, Cb) of OpenCV's YCrCb (8 luma bins, 64 x 64 chroma
bins), each smoothed by a Gaussian of one bin (samples are sparse; neighbouring colours are alike),
and the log-likelihood ratio log(p(c | skin) / p(c | not skin)) stored as int8 (x 16). A pixel is
skin when its ratio is above ``skin.model.threshold`` (0: as likely skin as not, at equal priors).
20 % of the samples are held out (seeded) and the script prints precision, recall and F1 on them.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import cv2
import numpy as np

Y_BINS, C_BINS = 8, 64
SCALE = 16.0  # int8 units per nat
CLIP = 7.9  # nats


def load(path: Path) -> tuple[np.ndarray, np.ndarray]:
    rows = np.loadtxt(path, delimiter=",", skiprows=1, dtype=np.int64)
    bgr = rows[:, :3].astype(np.uint8)
    return bgr[:, ::-1].copy(), rows[:, 3] == 1  # RGB, skin


def ycrcb(rgb: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(rgb.reshape(1, -1, 3), cv2.COLOR_RGB2YCrCb).reshape(-1, 3)


def histogram(px: np.ndarray) -> np.ndarray:
    c = ycrcb(px).astype(np.int64)
    h = np.zeros((Y_BINS, C_BINS, C_BINS))
    np.add.at(h, (c[:, 0] * Y_BINS // 256, c[:, 1] * C_BINS // 256, c[:, 2] * C_BINS // 256), 1.0)
    for y in range(Y_BINS):
        h[y] = cv2.GaussianBlur(h[y], (0, 0), 1.0)
    # Luma: a little from the neighbouring bins (brightness varies more than chroma).
    h = 0.6 * h + 0.2 * np.roll(h, 1, axis=0) + 0.2 * np.roll(h, -1, axis=0)
    return h / h.sum()


def train(rgb: np.ndarray, skin: np.ndarray) -> np.ndarray:
    hs, hn = histogram(rgb[skin]), histogram(rgb[~skin])
    eps = 1e-7
    llr = np.log((hs + eps) / (hn + eps))
    return np.clip(np.round(np.clip(llr, -CLIP, CLIP) * SCALE), -127, 127).astype(np.int8)


def predict(lut: np.ndarray, rgb: np.ndarray, threshold: float = 0.0) -> np.ndarray:
    c = ycrcb(rgb).astype(np.int64)
    return lut[c[:, 0] * Y_BINS // 256, c[:, 1] * C_BINS // 256, c[:, 2] * C_BINS // 256] > threshold * SCALE


def scores(pred: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    tp = float((pred & truth).sum())
    p = tp / max(float(pred.sum()), 1.0)
    r = tp / max(float(truth.sum()), 1.0)
    return {"precision": round(p, 4), "recall": round(r, 4), "f1": round(2 * p * r / max(p + r, 1e-9), 4)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("data", type=Path, help="Skin_NonSkin.txt (UCI Skin Segmentation)")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "pipeline" / "skin" /
                    "models" / "skin_lut.npz")
    args = ap.parse_args()
    rgb, skin = load(args.data)
    rng = np.random.default_rng(0)
    test = rng.random(skin.size) < 0.2
    held = train(rgb[~test], skin[~test])
    check = scores(predict(held, rgb[test]), skin[test])
    lut = train(rgb, skin)  # the shipped model uses every sample
    meta = {"source": "UCI Skin Segmentation (Bhatt and Dhall 2009), doi:10.24432/C5T30C, CC BY 4.0",
            "file_sha256": hashlib.sha256(args.data.read_bytes()).hexdigest(), "samples": int(skin.size),
            "skin_samples": int(skin.sum()), "bins": [Y_BINS, C_BINS, C_BINS], "scale": SCALE,
            "held_out_20pct": check}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, llr=lut, meta=json.dumps(meta))
    print(json.dumps(meta, indent=2))


if __name__ == "__main__":
    main()
