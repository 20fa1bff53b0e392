"""Shared test helpers."""
import numpy as np


def assert_results_equal(a, b, rtol=1e-12):
    """Every array of two results equal to ``rtol`` relative to the array's scale
    (NaN in the same places)."""
    assert sorted(a.arrays) == sorted(b.arrays)
    for name in a.arrays:
        x, y = np.asarray(a.arrays[name], dtype=float), np.asarray(b.arrays[name], dtype=float)
        assert x.shape == y.shape, name
        np.testing.assert_array_equal(np.isnan(x), np.isnan(y), err_msg=name)
        fin = ~np.isnan(x)
        scale = max(1.0, float(np.max(np.abs(x[fin]), initial=0.0)))
        np.testing.assert_allclose(x[fin], y[fin], rtol=0, atol=rtol * scale, err_msg=name)
    assert a.diverged_at == b.diverged_at
