r"""What the report measures on a run: deflections, their peaks and RMS over windows,
the closest approach to the kinematic singularity, and how the run ended."""

from __future__ import annotations

import math

import numpy as np

from ..trajectory import Status, Trajectory

__all__ = [
    "deflection",
    "ks_time",
    "late_window",
    "mm",
    "peak",
    "ratio",
    "rms",
    "run_state",
    "t_end",
]


def deflection(tr: Trajectory) -> np.ndarray:
    """:math:`|\\Delta\\xi|` per row [m or rad]."""
    return np.linalg.norm(tr.dxi, axis=1)


def _mask(tr: Trajectory, a: float, b: float) -> np.ndarray:
    return (tr.t >= a - 1e-9) & (tr.t <= b + 1e-9)


def peak(tr: Trajectory, a: float, b: float) -> tuple[float, float]:
    """Largest :math:`|\\Delta\\xi|` for ``a <= t <= b`` and its time; nan when no row is there."""
    m = _mask(tr, a, b) & np.isfinite(tr.t)
    if not m.any():
        return math.nan, math.nan
    d = deflection(tr)[m]
    i = int(np.argmax(d))
    return float(d[i]), float(tr.t[m][i])


def rms(tr: Trajectory, a: float, b: float) -> float:
    """RMS of :math:`|\\Delta\\xi|` for ``a <= t <= b``; nan when no row is there."""
    d = deflection(tr)[_mask(tr, a, b)]
    return float(np.sqrt(np.mean(d * d))) if d.size else math.nan


def ks_time(tr: Trajectory, path_end: float) -> float:
    """Time of the closest approach to the kinematic singularity: the minimum of det JJᵀ."""
    m = (tr.t <= path_end + 1e-9) & np.isfinite(tr.det_JJt)
    if not m.any():
        return math.nan
    return float(tr.t[m][np.argmin(tr.det_JJt[m])])


def t_end(tr: Trajectory) -> float:
    """Time of the run's last row [s] (0 without rows)."""
    return float(tr.t[-1]) if tr.t.size else 0.0


def late_window(path_end: float, runs: dict[str, Trajectory], length: float):
    """The last ``length`` seconds of the circle every run has, and a note when one stopped early.

    Returns:
        ``(a, b, note)``: the window [s] and ``""`` or e.g. ``"trep_r_pinv stopped at 6.08 s"``.
    """
    b = min([path_end] + [t_end(tr) for tr in runs.values()])
    early = [f"{n} stopped at {t_end(tr):.2f} s" for n, tr in runs.items() if t_end(tr) < path_end]
    return max(b - length, 0.0), b, "; ".join(early)  # a run that stopped before `length`


def mm(x: float) -> str:
    """A length in millimetres, ``12.3 mm`` (``no data`` for nan)."""
    return "no data" if not math.isfinite(x) else f"{x * 1e3:.3g} mm"


def ratio(a: float, b: float) -> float:
    """``a / b``; nan when ``b`` is not positive or ``a`` not finite."""
    return a / b if b > 0.0 and math.isfinite(a) else math.nan


def run_state(tr: Trajectory, why: bool = True) -> str:
    """How a run ended, its status and when: ``completed (8.00 s)``, ``diverged at 6.08 s
    (reason)``; ``stopped at ...`` for a run interrupted or failed."""
    if tr.status is Status.COMPLETED:
        return f"{tr.status} ({t_end(tr):.2f} s)"
    how = tr.status if tr.status is Status.DIVERGED else "stopped"
    reason = f" ({tr.reason or 'no reason recorded'})" if why else ""
    return f"{how} at {t_end(tr):.2f} s{reason}"
