r"""What every reference path is: :class:`ReferencePath`, its :class:`Reference` at one
step, and the time laws along it (``linear``, ``smooth``)."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from ..exceptions import DimensionError, TrepPinError

__all__ = [
    "TIMINGS",
    "Reference",
    "ReferencePath",
    "check_timing",
    "sample_many",
    "sampled",
    "time_law",
    "time_law_many",
]

TIMINGS = ("linear", "smooth")


class Reference(NamedTuple):
    r"""The reference at one control step, as a resolver is given it.

    Attributes:
        t: Time [s].
        p_d: Desired task coordinates (positions [m]; components of
            :math:`\log_3 R_d` [rad] on orientation axes).
        v_d: Desired task velocity :math:`[\dot p_d; \omega_d]` (world axes).
        R_d: Desired world rotation of the task frame, or None without
            orientation axes.
    """

    t: float
    p_d: np.ndarray
    v_d: np.ndarray
    R_d: np.ndarray | None = None


def time_law(t: float, duration: float, timing: str) -> tuple[float, float]:
    """Progress ``s`` in [0, 1] along a path and its rate ``ds/dt`` [1/s]."""
    if t < 0.0:
        return 0.0, 0.0
    if t >= duration:
        return 1.0, 0.0
    u = t / duration
    if timing == "linear":
        return u, 1.0 / duration
    # quintic 10u^3 - 15u^4 + 6u^5
    s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
    ds = 30.0 * u * u * (1.0 - u) * (1.0 - u) / duration
    return s, ds


def time_law_many(t: np.ndarray, duration: float, timing: str) -> tuple[np.ndarray, np.ndarray]:
    """:func:`time_law` at many times at once (the same arithmetic, element by element)."""
    t = np.asarray(t, dtype=float)
    u = t / duration
    if timing == "linear":
        s, ds = u.copy(), np.full(u.shape, 1.0 / duration)
    else:
        s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
        ds = 30.0 * u * u * (1.0 - u) * (1.0 - u) / duration
    before, after = t < 0.0, t >= duration
    s[before], ds[before] = 0.0, 0.0
    s[after], ds[after] = 1.0, 0.0
    return s, ds


def sample_many(path, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``path.sample`` at many times, rows of positions and velocities, for any path object
    (its ``sample_many`` where it has one)."""
    many = getattr(path, "sample_many", None)
    if many is not None:
        return many(t)
    rows = [sampled(path, float(ti)) for ti in np.asarray(t, dtype=float)]
    return np.array([p for p, _ in rows]), np.array([v for _, v in rows])


def sampled(path, t: float, m: int | None = None) -> tuple:
    """``path.sample(t)``, checked to be a pair ``(p_d, v_d)`` (of ``m`` values each, the
    message says; a path that returns ``p_d`` alone would have its coordinates unpacked
    as the pair).

    Raises:
        DimensionError: Not a pair.
    """
    got = path.sample(t)
    if not (isinstance(got, (tuple, list)) and len(got) == 2):
        raise DimensionError(
            f"path: {type(path).__name__}.sample({t:g}) returned {got!r}; expected a pair "
            f"(p_d, v_d), {'one value per task coordinate' if m is None else f'{m} values'} each",
            field="path",
        )
    return got


class ReferencePath(ABC):
    """A reference path in task coordinates.

    Subclasses implement :meth:`sample`.
    """

    duration: float

    @abstractmethod
    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired position [m] and velocity [m/s] at time ``t`` [s]."""

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """:meth:`sample` and the desired world rotation (``None``: no orientation axes)."""
        pd, vd = sampled(self, t)
        return pd, vd, None

    def sample_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`sample` at many times: positions and velocities, one row per time.

        This default calls :meth:`sample` per time; the paths of :mod:`trep_pin.paths`
        compute all rows at once (the same numbers).
        """
        rows = [self.sample(float(ti)) for ti in np.asarray(t, dtype=float)]
        return np.array([p for p, _ in rows]), np.array([v for _, v in rows])

    def reference_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, list]:
        """:meth:`reference` at many times: rows of task coordinates and velocities, and
        the rotations (``None`` each without orientation axes).

        This default calls :meth:`reference` per time; :class:`TaskPath` computes
        the rows at once (the same numbers).
        """
        rows = [self.reference(float(ti)) for ti in np.asarray(t, dtype=float)]
        return (
            np.array([p for p, _, _ in rows]),
            np.array([v for _, v, _ in rows]),
            [R for _, _, R in rows],
        )

    def _check_common(self, duration: float, timing: str):
        check_timing(duration, timing)


def check_timing(duration: float, timing: str) -> None:
    """Refuse a duration that is not a positive number of seconds, or an unknown timing."""
    if not (duration > 0.0 and math.isfinite(duration)):
        raise TrepPinError(f"path duration: expected a positive number of seconds, got {duration}")
    if timing not in TIMINGS:
        raise TrepPinError(f"path timing: expected one of {list(TIMINGS)}, got {timing!r}")
