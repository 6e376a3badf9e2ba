"""Small dense linear algebra for the tiny matrices of a control step, on public NumPy.

NumPy's ``linalg`` routines cost a few microseconds per call whatever the
size; at 1 kHz control with a handful of joints that overhead shows.
:func:`det` and :func:`solve` use closed forms up to 3 x 3 (resp. 2 x 2)
and ``numpy.linalg`` beyond; the closed forms agree with ``numpy.linalg`` to
rounding (``tests/test_linalg.py``).
"""

from __future__ import annotations

import numpy as np

from .exceptions import DimensionError, ModelError


def det(A: np.ndarray) -> float:
    """Determinant of a square matrix."""
    n = A.shape[0]
    if n == 1:
        return float(A[0, 0])
    if n == 2:
        (a, b), (c, d) = A.tolist()
        return a * d - b * c
    if n == 3:
        (a, b, c), (d, e, f), (g, h, i) = A.tolist()
        return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return float(dets(A))


def dets(A: np.ndarray) -> np.ndarray:
    """Determinants of square matrices stacked along the leading axes (``numpy.linalg.det``)."""
    return np.linalg.det(A)


def solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve ``A x = b`` for square ``A`` (``b`` a vector or a matrix).

    Raises ``LinAlgError`` if ``A`` is singular.
    """
    n = A.shape[0]
    if n == 1:
        a = float(A[0, 0])
        if a == 0.0:
            raise np.linalg.LinAlgError("singular matrix")
        return b / a
    if n == 2:
        (a, c), (d, e) = A.tolist()
        dt = a * e - c * d
        if dt == 0.0:
            raise np.linalg.LinAlgError("singular matrix")
        if b.ndim == 1:
            b0, b1 = b.tolist()
            return np.array(((e * b0 - c * b1) / dt, (a * b1 - d * b0) / dt))
        return np.array(((e, -c), (-d, a))) @ b / dt
    return lu_solve(A, b)


def lu_solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``numpy.linalg.solve(A, b)`` (LAPACK ``gesv``, every size).

    Raises ``LinAlgError`` if ``A`` is singular.
    """
    return np.linalg.solve(A, b)


def clip(a, lo, hi):
    """``a`` clipped to ``[lo, hi]`` elementwise (NumPy's ufuncs, without ``np.clip``'s
    wrapper, whose overhead shows on the tiny arrays of a control step)."""
    return np.minimum(np.maximum(a, lo), hi)


def fast_index(idx):
    """A slice when the indices are contiguous and increasing (a view, faster), else an
    index array; both select the same elements as ``idx``."""
    idx = np.asarray(idx, dtype=int).reshape(-1)
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


def symmetric_matrix(value, k: int, what: str, field: str | None = None) -> np.ndarray:
    """Scalar, length-k diagonal or k x k symmetric matrix -> k x k array (errors name
    ``field``); a new array, never the caller's."""
    a = np.array(value, dtype=float)
    if a.ndim == 0:
        a = np.eye(k) * float(a)
    elif a.ndim == 1:
        if a.shape[0] != k:
            raise DimensionError(
                f"{what}: expected {k} diagonal values, got {a.shape[0]}", field=field
            )
        a = np.diag(a)
    elif a.shape != (k, k):
        raise DimensionError(f"{what}: expected a {k}x{k} matrix, got shape {a.shape}", field=field)
    if not np.all(np.isfinite(a)):
        raise ModelError(f"{what}: expected finite numbers, got {a.tolist()}", field=field)
    if not np.allclose(a, a.T):
        raise ModelError(f"{what}: expected a symmetric matrix", field=field)
    if np.any(np.linalg.eigvalsh(a) < -1e-12):
        raise ModelError(
            f"{what}: expected a positive semi-definite matrix (no negative values)", field=field
        )
    return a


def read_only_view(a, dtype=None) -> np.ndarray:
    """A read-only view of ``a`` (as an array of ``dtype``): what code of one's own is given
    of the run's arrays, which it must not change (the array itself stays writable)."""
    view = np.asarray(a, dtype=dtype).view()
    view.flags.writeable = False
    return view
