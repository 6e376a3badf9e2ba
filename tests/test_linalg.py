"""Tests of trep_pin.linalg: the closed forms against numpy.linalg, the helpers' contracts."""

from __future__ import annotations

import numpy as np
import pytest

from trep_pin import linalg
from trep_pin.exceptions import DimensionError, ModelError
from trep_pin.linalg import fast_index, symmetric_matrix


@pytest.fixture
def rng():
    return np.random.default_rng(3)


@pytest.mark.parametrize("size", [1, 2, 3, 4, 5, 7])
def test_det_and_solve_match_numpy(size, rng):
    """Closed forms up to 3 x 3 (det) and 2 x 2 (solve), numpy.linalg beyond: the same numbers."""
    for _ in range(20):
        A = rng.normal(size=(size, size))
        b = rng.normal(size=size)
        assert linalg.det(A) == pytest.approx(np.linalg.det(A), rel=1e-12, abs=1e-14)
        x = linalg.solve(A, b)
        np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(A @ x, b, atol=1e-9)
        B = rng.normal(size=(size, 3))  # a matrix right-hand side
        np.testing.assert_allclose(
            linalg.solve(A, B), np.linalg.solve(A, B), rtol=1e-10, atol=1e-12
        )
        np.testing.assert_array_equal(linalg.lu_solve(A, b), np.linalg.solve(A, b))


def test_dets_is_numpy_det_on_stacks(rng):
    A = rng.normal(size=(4, 6, 5, 5))
    np.testing.assert_array_equal(linalg.dets(A), np.linalg.det(A))


@pytest.mark.parametrize(
    "A", [np.array([[1.0, 2.0], [2.0, 4.0]]), np.zeros((1, 1)), np.ones((3, 3)), np.zeros((4, 4))]
)
def test_solve_singular_raises(A):
    with pytest.raises(np.linalg.LinAlgError):
        linalg.solve(A, np.ones(A.shape[0]))


@pytest.mark.parametrize(
    "idx", [[0, 1, 2], [3, 4], [5], [0, 2], [2, 1], [1, 1], np.array([4, 5, 6])]
)
def test_fast_index_selects_what_the_indices_select(idx, rng):
    a = rng.normal(size=(8, 3))
    i = fast_index(idx)
    np.testing.assert_array_equal(a[i], a[np.asarray(idx)])
    contiguous = list(np.asarray(idx)) == list(range(int(idx[0]), int(idx[0]) + len(idx)))
    assert isinstance(i, slice) == contiguous


def test_symmetric_matrix_forms():
    np.testing.assert_array_equal(symmetric_matrix(3.0, 2, "K"), 3.0 * np.eye(2))
    np.testing.assert_array_equal(symmetric_matrix([1.0, 2.0], 2, "K"), np.diag([1.0, 2.0]))
    with pytest.raises(ModelError, match="symmetric"):
        symmetric_matrix([[1.0, 0.3], [0.0, 1.0]], 2, "K")
    with pytest.raises(ModelError, match="positive semi-definite"):
        symmetric_matrix([[1.0, 2.0], [2.0, 1.0]], 2, "K")  # symmetric, eigenvalue -1
    with pytest.raises(DimensionError, match=r"2x2 matrix, got shape \(3, 3\)"):
        symmetric_matrix(np.eye(3), 2, "K")
    with pytest.raises(ModelError, match=r"K: expected finite numbers, got \[\[nan, 0.0\]"):
        symmetric_matrix([float("nan"), 1.0], 2, "K")  # not "symmetric": nan is not itself
    with pytest.raises(DimensionError) as info:
        symmetric_matrix([1.0, 2.0, 3.0], 2, "base stiffness", field="base.stiffness")
    assert info.value.field == "base.stiffness"
