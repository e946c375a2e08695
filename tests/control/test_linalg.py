"""The controller's direct solve and inverse are numpy.linalg's, bit for bit, and raise as it
does."""

import numpy as np
import pytest

from tbz_drake.control import _linalg


def test_solve_and_inv_are_numpys_bit_for_bit():
    rng = np.random.default_rng(5)
    for n in (2, 3, 6):
        a = rng.normal(size=(n, n))
        a = a @ a.T + 0.1 * np.eye(n)
        # a vector, a matrix, and a transposed (non-contiguous) matrix on the right
        for b in (rng.normal(size=n), rng.normal(size=(n, 8)), rng.normal(size=(8, n)).T):
            assert np.array_equal(_linalg.solve(a, b), np.linalg.solve(a, b))
            assert np.array_equal(_linalg.solve(a.T, b), np.linalg.solve(a.T, b))
        assert np.array_equal(_linalg.inv(a), np.linalg.inv(a))


def test_a_singular_matrix_raises_linalgerror_and_array_likes_are_converted():
    with pytest.raises(np.linalg.LinAlgError, match="Singular matrix"):
        _linalg.solve(np.zeros((6, 6)), np.ones(6))
    with pytest.raises(np.linalg.LinAlgError, match="Singular matrix"):
        _linalg.inv(np.ones((3, 3)))
    assert np.array_equal(_linalg.solve([[2.0, 0.0], [0.0, 4.0]], [2.0, 2.0]), [1.0, 0.5])
    assert np.array_equal(_linalg.inv(np.eye(2, dtype=int)), np.eye(2))


def test_the_error_state_outside_a_call_is_left_as_it_was():
    with np.errstate(invalid="raise", divide="warn"):
        before = np.geterr()
        with pytest.raises(np.linalg.LinAlgError):
            _linalg.solve(np.zeros((3, 3)), np.ones(3))
        _linalg.inv(2.0 * np.eye(3))
        assert np.geterr() == before
        with pytest.raises(FloatingPointError):  # the caller's own state still holds
            np.sqrt(np.array([-1.0]))
