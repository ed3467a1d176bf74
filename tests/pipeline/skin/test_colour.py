from __future__ import annotations

import numpy as np
import pytest

from pipeline.config import Config, apply_patch
from pipeline.skin.colour import skin_mask
from pipeline.sources.scenes import SKIN_TONES

# Light to dark skin, lit and in shade, against colours that must never pass.
SKIN = np.clip(np.concatenate([SKIN_TONES, SKIN_TONES * 0.6]), 0, 255).astype(np.uint8)
NOT_SKIN = np.array(
    [[150, 160, 178], [100, 100, 100], [40, 70, 140], [30, 110, 70], [35, 35, 45], [255, 255, 255], [0, 0, 0],
     [20, 200, 20], [0, 0, 255]],
    dtype=np.uint8,
)


@pytest.mark.parametrize("space", ["ycbcr", "hsv", "normrg"])
def test_skin_tones_pass_and_background_fails(space: str) -> None:
    cfg = Config().skin
    assert skin_mask(SKIN, space, cfg).all()
    assert not skin_mask(NOT_SKIN, space, cfg).any()


def test_ycbcr_thresholds_are_applied() -> None:
    px = np.array([[224, 172, 140]], dtype=np.uint8)  # OpenCV: Y 184, Cr 157, Cb 103
    base = Config()
    assert skin_mask(px, "ycbcr", base.skin)[0]
    assert not skin_mask(px, "ycbcr", apply_patch(base, {"skin": {"ycbcr": {"cr": [158, 180]}}}).skin)[0]


def test_hsv_uses_opencv_hue_units() -> None:
    px = np.array([[224, 172, 140]], dtype=np.uint8)  # hue ~ 23 degrees -> 11 in OpenCV units
    base = Config()
    assert skin_mask(px, "hsv", apply_patch(base, {"skin": {"hsv": {"h": [10, 12]}}}).skin)[0]
    assert not skin_mask(px, "hsv", apply_patch(base, {"skin": {"hsv": {"h": [13, 25]}}}).skin)[0]


def test_normrg_is_independent_of_brightness() -> None:
    px = np.array([[200, 150, 100], [100, 75, 50]], dtype=np.uint8)
    cfg = apply_patch(Config(), {"skin": {"normrg": {"r": [0.44, 0.45], "g": [0.33, 0.34]}}}).skin
    assert skin_mask(px, "normrg", cfg).tolist() == [True, True]


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="colour space"):
        skin_mask(SKIN, "lab", Config().skin)
    with pytest.raises(ValueError, match=r"\(M,3\) uint8"):
        skin_mask(SKIN.astype(np.float32), "hsv", Config().skin)
    assert skin_mask(np.zeros((0, 3), np.uint8), "hsv", Config().skin).shape == (0,)
