import numpy as np

from pipeline.geometry import dist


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
