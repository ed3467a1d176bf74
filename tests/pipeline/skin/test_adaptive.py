"""The threshold tuner's arithmetic."""

from __future__ import annotations

import numpy as np

from pipeline.skin.adaptive import percentiles, percentiles_u8


def test_percentiles_are_numpys_to_the_bit() -> None:
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 10, 37, 400):
        x = rng.random((n, 3)) * 255
        for ps in ((3.0, 97.0), (15.0, 85.0), (0.0, 100.0)):
            assert np.array_equal(percentiles(x, ps), np.percentile(x, ps, axis=0))


def test_a_vouched_for_face_seeds_the_ranges_until_a_hand_is_learnt() -> None:
    # Random-suite episode 117 (suite seed 0): cool light, a healthy skeleton, the person's skin
    # grey-brown (Cr ~128, below the untuned 135). One step from the face (the old rule) never
    # found a hand in 30 frames; following the face every frame until a hand is learnt finds them.
    from pipeline.sources.episodes import Episode
    from tests.pipeline.scenes import run

    ep = Episode(0, 117)
    on_a_hand = []
    for _, truth, res in run(ep, 30):
        hands = truth.hands[np.isfinite(truth.hands).all(axis=1)]
        if res.object_m is not None and hands.size:
            on_a_hand.append(float(np.linalg.norm(hands - np.asarray(res.object_m), axis=1).min()) < 0.10)
        else:
            on_a_hand.append(False)
    assert np.mean(on_a_hand) >= 0.8


def test_the_face_seeds_the_ranges_also_when_no_skin_is_found_at_all() -> None:
    # Random-suite episode 113 (suite seed 0): dark skin under dim, cool light (hand and face at
    # Cr ~131, below the untuned 135), a healthy skeleton. The depth band has no skin pixel to
    # cluster, so the face must be sought among the band's pixels, not the skin ones (before: no
    # position in any of its 90 frames).
    from pipeline.sources.episodes import Episode
    from tests.pipeline.scenes import run

    on_a_hand = []
    for _, truth, res in run(Episode(0, 113), 30):
        hands = truth.hands[np.isfinite(truth.hands).all(axis=1)]
        on_a_hand.append(res.object_m is not None and hands.size > 0 and
                         float(np.linalg.norm(hands - np.asarray(res.object_m), axis=1).min()) < 0.10)
    assert np.mean(on_a_hand) >= 0.8


def test_byte_percentiles_are_numpys_to_the_bit() -> None:
    rng = np.random.default_rng(1)
    for n in (1, 2, 20, 21, 700, 3001):
        x = rng.integers(0, 256, size=(n, 3)).astype(np.uint8)
        x[: n // 3, 1] = 255  # ties and the top value
        for ps in ((3.0, 97.0), (15.0, 85.0), (0.0, 100.0), (50.0,)):
            assert np.array_equal(percentiles_u8(x, ps), np.percentile(x.astype(np.float64), ps, axis=0))
