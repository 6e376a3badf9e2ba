"""Small dense linear algebra, fast for the tiny matrices of a control step.

NumPy's ``linalg`` routines cost several microseconds per call whatever the
size; at 1 kHz control with a handful of joints that overhead dominates.
These helpers use closed forms up to 3 x 3 and beyond that call the LAPACK
kernels NumPy's ``linalg`` calls (its ``_umath_linalg`` generalized ufuncs)
directly, without the Python-level checks around them: the results are bit
for bit those of ``numpy.linalg``.
"""

from __future__ import annotations

import numpy as np

try:  # the kernels behind numpy.linalg.det and numpy.linalg.solve (NumPy 1.x and 2.x)
    from numpy.linalg import _umath_linalg

    _det_kernel = _umath_linalg.det
    _solve_kernels = (_umath_linalg.solve1, _umath_linalg.solve)  # b a vector, b a matrix
except (ImportError, AttributeError):  # pragma: no cover - another NumPy layout
    _det_kernel = _solve_kernels = None

_FLOAT = np.dtype(float)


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
    """Determinants of square matrices stacked along the leading axes, as ``numpy.linalg.det``.

    LU factorisation (LAPACK ``getrf``) for every size, no closed forms:
    ``dets(A)`` equals ``numpy.linalg.det(A)`` exactly.
    """
    if _det_kernel is not None and A.dtype == _FLOAT and A.ndim >= 2 and A.shape[-1] == A.shape[-2]:
        return _det_kernel(A)  # float64 in: the "d->d" loop numpy.linalg.det asks for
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
    """``numpy.linalg.solve(A, b)`` (LAPACK ``gesv``, every size), bit for bit.

    Raises ``LinAlgError`` if ``A`` is singular.
    """
    n = A.shape[0]
    if (
        _solve_kernels is None
        or not (isinstance(A, np.ndarray) and isinstance(b, np.ndarray))
        or A.dtype != _FLOAT
        or b.dtype != _FLOAT
        or A.shape != (n, n)
        or b.shape[0] != n
        or not 1 <= b.ndim <= 2
    ):
        return np.linalg.solve(A, b)
    # what numpy.linalg.solve does once its arguments are checked: LAPACK gesv, and a
    # singular matrix (nan fill, "invalid" flag) raised as LinAlgError
    with np.errstate(
        call=_singular, invalid="call", over="ignore", divide="ignore", under="ignore"
    ):
        return _solve_kernels[b.ndim - 1](A, b)  # float64 in: the "dd->d" loop


def _singular(err, flag):
    raise np.linalg.LinAlgError("Singular matrix")
