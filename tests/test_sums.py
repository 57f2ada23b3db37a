"""The fixed-order sums (``mj_teleop.sums``): a plain loop's, exactly; BLAS's to rounding."""

import numpy as np
import pytest

from mj_teleop.sums import dot, matvec, weighted_rows


def _loop_matvec(M, a):
    out = []
    for row in M:
        s = row[0] * a[0]
        for j in range(1, len(a)):
            s = s + row[j] * a[j]
        out.append(s)
    return np.array(out)


@pytest.mark.parametrize("n", [1, 2, 7, 15])
def test_sums_are_the_plain_loops(n):
    rng = np.random.default_rng(n)
    for _ in range(50):
        M, a = rng.standard_normal((n, n)), rng.standard_normal(n)
        A, w = rng.standard_normal((n + 3, n)), rng.standard_normal(n + 3)
        assert np.array_equal(matvec(M, a), _loop_matvec(M, a))
        assert np.array_equal(weighted_rows(A, w), _loop_matvec(A.T, w))
        assert dot(a, M[0]) == _loop_matvec(M[:1], a)[0]
        # the same products as BLAS's, to its rounding
        scale = np.abs(M) @ np.abs(a)
        assert np.all(np.abs(matvec(M, a) - M @ a) <= 4 * n * np.finfo(float).eps * scale)


def test_sums_keep_the_sign_of_zero_terms():
    assert np.signbit(dot(np.array([-0.0, -0.0]), np.array([1.0, 1.0])))
    assert matvec(np.zeros((2, 2)), np.ones(2)).tolist() == [0.0, 0.0]
