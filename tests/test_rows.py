"""The row-wise helpers give numpy's own results (bit for bit where the formula is the same)."""
import numpy as np

from walktraj._rows import cross_rows, dot_rows, finite_rows, norm_rows


def _data(seed=0, n=1000):
    rng = np.random.default_rng(seed)
    a, b = rng.normal(0, 30, (n, 3)), rng.normal(0, 30, (n, 3))
    a[5, 1], a[9, 0], b[7, 2] = np.nan, np.inf, -np.inf
    return a, b


def test_finite_rows_is_all_finite_per_row():
    a, _ = _data()
    assert np.array_equal(finite_rows(a), np.isfinite(a).all(axis=1)) and (~finite_rows(a)).sum() == 2


def test_cross_rows_is_numpy_cross_bit_for_bit():
    a, b = _data()
    with np.errstate(invalid="ignore"):
        assert np.array_equal(cross_rows(a, b), np.cross(a, b), equal_nan=True)
        assert np.array_equal(cross_rows(a, [1.0, 0.0, 0.0]), np.cross(a, [1.0, 0.0, 0.0]), equal_nan=True)


def test_dot_and_norm_rows_match_numpy_to_rounding():
    a, b = _data()
    with np.errstate(invalid="ignore"):
        ref_dot, ref_norm = np.sum(a * b, axis=1), np.linalg.norm(a, axis=1)
        assert np.allclose(dot_rows(a, b), ref_dot, rtol=1e-14, atol=1e-10, equal_nan=True)
        assert np.allclose(norm_rows(a), ref_norm, rtol=1e-15, equal_nan=True)
    assert norm_rows(a, keepdims=True).shape == (1000, 1)
    assert np.isnan(dot_rows(a, b)[5]) and np.isinf(norm_rows(a)[9])
