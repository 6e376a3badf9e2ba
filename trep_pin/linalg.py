"""Small dense linear algebra, fast for the tiny matrices of a control step.

NumPy's ``linalg`` routines cost several microseconds per call whatever the
size; at 1 kHz control with a handful of joints that overhead dominates.
These helpers use closed forms up to 3 x 3 and NumPy beyond.
"""

from __future__ import annotations

import numpy as np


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
    return float(np.linalg.det(A))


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
    return np.linalg.solve(A, b)
