import numpy as np
import pytest

from pipeline.geometry import dist, median


def test_dist_is_numpys_norm_to_the_bit() -> None:
    """The cheap distance the identity step uses gives exactly ``float(np.linalg.norm(a - b))`` for
    float64, float32 and mixed points (comparisons against gates must not flip)."""
    rng = np.random.default_rng(0)
    for _ in range(20000):
        a = rng.normal(size=3) * rng.uniform(1e-3, 5.0)
        b = rng.normal(size=3)
        for x, y in ((a, b), (a.astype(np.float32), b.astype(np.float32)), (a.astype(np.float32), b),
                     (tuple(a.tolist()), b)):
            assert dist(x, y) == float(np.linalg.norm(np.subtract(x, y)))
    assert dist(np.zeros(3), np.zeros(3)) == 0.0
    assert isinstance(dist(np.ones(3, np.float32), np.zeros(3, np.float32)), float)


def test_median_is_numpys_to_the_bit() -> None:
    """The hypotheses' median gives what ``np.median(a, axis=0)`` gives, value, dtype and type, for
    odd and even counts, float32 and float64 points (N x 3), one coordinate, depths in millimetres
    (integers: a float64 answer) and values with ties."""
    rng = np.random.default_rng(1)
    for trial in range(5000):
        n = int(rng.integers(1, 300))
        a = [rng.normal(size=(n, 3)).astype(np.float32), rng.normal(size=(n, 3)),
             rng.normal(size=n).astype(np.float32), rng.integers(400, 5000, size=n).astype(np.uint16),
             (rng.integers(0, 9, size=(n, 2)) / 7).astype(np.float32)][trial % 5]
        want, got = np.median(a, axis=0), median(a)
        assert type(got) is type(want) and np.asarray(got).dtype == np.asarray(want).dtype
        assert np.array_equal(np.asarray(got), np.asarray(want))
    with pytest.warns(RuntimeWarning):  # nothing to take the median of: numpy's own NaN
        assert np.isnan(median(np.zeros((0, 3)))).all()
