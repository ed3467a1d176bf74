"""``handtrack skin``: masks for photographs, calibration from their faces, scores against masks."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from pipeline.config import Config, apply_patch
from pipeline.photos import PhotoError, classify, faces, run_photos
from server.cli import main


def _disc_photo(tmp: Path, name: str, skin: tuple[int, int, int] = (224, 172, 140)) -> tuple[Path, Path]:
    """A skin-coloured disc on a blue-grey background, and its true mask."""
    img = np.full((120, 160, 3), (70, 90, 130), np.uint8)
    mask = np.zeros((120, 160), np.uint8)
    cv2.circle(mask, (80, 60), 30, 255, -1)
    img[mask > 0] = skin
    (tmp / "img").mkdir(exist_ok=True)
    (tmp / "truth").mkdir(exist_ok=True)
    p = tmp / "img" / f"{name}.png"
    cv2.imwrite(str(p), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    t = tmp / "truth" / f"{name}.png"
    cv2.imwrite(str(t), mask)
    return p, t


def test_one_mask_per_image_and_pooled_scores(tmp_path: Path) -> None:
    _disc_photo(tmp_path, "a")
    _disc_photo(tmp_path, "b", (150, 100, 70))
    out = tmp_path / "out"
    s = run_photos([tmp_path / "img"], out, Config(), truth=tmp_path / "truth")
    assert sorted(p.name for p in out.iterdir()) == ["a.png", "b.png"]
    m = cv2.imread(str(out / "a.png"), cv2.IMREAD_GRAYSCALE)
    assert m.shape == (120, 160) and set(np.unique(m)) <= {0, 255}
    assert s["scores"]["f1"] > 0.95 and s["scores"]["precision"] > 0.95
    assert set(s["kovac_scores"]) == {"precision", "recall", "f1"}


def test_a_missing_or_mis_sized_truth_is_a_clear_error(tmp_path: Path) -> None:
    p, t = _disc_photo(tmp_path, "a")
    t.unlink()
    with pytest.raises(PhotoError, match="no mask for 'a'"):
        run_photos([p], tmp_path / "out", Config(), truth=tmp_path / "truth")
    cv2.imwrite(str(t), np.zeros((10, 10), np.uint8))
    with pytest.raises(PhotoError, match="mask is 10x10"):
        run_photos([p], tmp_path / "out", Config(), truth=tmp_path / "truth")
    with pytest.raises(PhotoError, match="no such file"):
        run_photos([tmp_path / "nope.png"], tmp_path / "out", Config())


def test_calibration_finds_the_face_of_a_portrait_and_says_when_there_is_none(tmp_path: Path) -> None:
    from skimage import data

    portrait = data.astronaut()
    assert len(faces(portrait)) >= 1
    res = classify(portrait, Config(), "auto")
    assert res.calibrated and res.people
    face = res.faces[0]
    u0, v0, u1, v1 = face
    cheek = res.mask[v0 + (v1 - v0) // 2, u0 + (u1 - u0) // 3]
    assert cheek  # the person's own face is skin by her own model
    p, _ = _disc_photo(tmp_path, "noface")
    s = run_photos([p], tmp_path / "out", Config(), calibrate="auto")
    assert s["calibrated_images"] == 0 and s["per_image"][0]["faces"] == 0


def test_the_trained_model_is_a_colour_space(tmp_path: Path) -> None:
    _disc_photo(tmp_path, "a")
    cfg = apply_patch(Config(), {"skin": {"color_space": "model"}})
    s = run_photos([tmp_path / "img"], tmp_path / "out", cfg, truth=tmp_path / "truth")
    assert s["scores"]["f1"] > 0.95


def test_cli_prints_the_scores_next_to_the_fixed_rule(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _disc_photo(tmp_path, "a")
    assert main(["skin", str(tmp_path / "img"), "--out", str(tmp_path / "out"), "--truth",
                 str(tmp_path / "truth")]) == 0
    out = capsys.readouterr().out
    assert "| ycbcr |" in out and "Kovac" in out
    assert main(["skin", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2
