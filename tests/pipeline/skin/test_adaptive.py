"""The threshold tuner's arithmetic."""

from __future__ import annotations

import numpy as np

from pipeline.skin.adaptive import percentiles


def test_percentiles_are_numpys_to_the_bit() -> None:
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 10, 37, 400):
        x = rng.random((n, 3)) * 255
        for ps in ((3.0, 97.0), (15.0, 85.0), (0.0, 100.0)):
            assert np.array_equal(percentiles(x, ps), np.percentile(x, ps, axis=0))
