from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.recording import Recording, RecordingError, load_recording, save_recording
from pipeline.sources.synthetic import synth_recording


@pytest.fixture(scope="module")
def rec() -> Recording:
    return synth_recording(frames=4, seed=2, resolution="qvga")


def test_round_trip(tmp_path: Path, rec: Recording) -> None:
    p = tmp_path / "r.npz"
    save_recording(rec, p)
    back = load_recording(p)
    assert len(back) == 4
    for key in ("rgb", "depth", "stamp", "K", "skeleton", "hand_gt", "face_gt"):
        assert np.array_equal(getattr(back, key), getattr(rec, key), equal_nan=True), key
    f = back.frame(2)
    assert f.seq == 2 and f.stamp_s == pytest.approx(2 / 30) and f.rgb.shape == (240, 320, 3)


def _write(p: Path, rec: Recording, **changes: object) -> None:
    arrays = {"rgb": rec.rgb, "depth": rec.depth, "stamp": rec.stamp, "K": rec.K, "extra": np.zeros(2)}
    arrays.update(changes)  # type: ignore[arg-type]
    arrays = {k: v for k, v in arrays.items() if v is not None}
    np.savez(p, **arrays)  # type: ignore[arg-type]


def test_unknown_keys_and_missing_optionals_are_fine(tmp_path: Path, rec: Recording) -> None:
    p = tmp_path / "r.npz"
    _write(p, rec)
    back = load_recording(p)
    assert back.skeleton is None and back.hand_gt is None


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"depth": None}, "missing required key.*'depth'"),
        ({"K": None, "stamp": None}, "'stamp'.*'K'"),
        ({"depth": "float"}, "key 'depth': dtype float32"),
        ({"rgb": "gray"}, r"key 'rgb': shape \(4, 240, 320\)"),
        ({"stamp": "short"}, r"key 'stamp': shape \(3,\)"),
        ({"skeleton": "bad"}, r"key 'skeleton': shape \(4, 14, 3\)"),
    ],
)
def test_bad_recordings_name_the_key(tmp_path: Path, rec: Recording, changes: dict[str, object],
                                     message: str) -> None:
    fixed: dict[str, object] = {}
    for k, v in changes.items():
        if v == "float":
            fixed[k] = rec.depth.astype(np.float32)
        elif v == "gray":
            fixed[k] = rec.rgb[..., 0]
        elif v == "short":
            fixed[k] = rec.stamp[:3]
        elif v == "bad":
            fixed[k] = np.zeros((4, 14, 3), np.float32)
        else:
            fixed[k] = v
    p = tmp_path / "r.npz"
    _write(p, rec, **fixed)
    with pytest.raises(RecordingError, match=message):
        load_recording(p)


def test_missing_and_corrupt_files(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="no such recording"):
        load_recording(tmp_path / "none.npz")
    p = tmp_path / "junk.npz"
    p.write_bytes(b"not a zip at all")
    with pytest.raises(RecordingError, match="not a readable"):
        load_recording(p)
