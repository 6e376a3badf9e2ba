"""The warning ``base_unresolved``: a base mode the control period cannot resolve."""

from __future__ import annotations

import math

import numpy as np

from ..equilibrium import equilibrium_stiffness
from .criteria import RunWarning

#: Rows of a run at which :func:`recorded_base_unresolved` computes the base's mode.
CHECKED_ROWS = 64


def recorded_base_unresolved(tr, dt: float) -> list[RunWarning]:
    """``base_unresolved`` of a recorded run: at its first row and at :data:`CHECKED_ROWS`
    rows spread over it (a base whose inertia moves with the arm's pose can take its mode
    across the Nyquist frequency on the way: 225 Hz at the start, 326 Hz from 2.6 s on,
    against 250 Hz, was a clean run); the first row where it is, and the share of the rows
    checked (:func:`base_unresolved`)."""
    rows = np.unique(np.linspace(0, tr.count - 1, CHECKED_ROWS).round().astype(int))
    found = [(i, base_unresolved(tr.robot, tr.xi[i], tr.q[i], dt)) for i in rows.tolist()]
    found = [(i, w) for i, w in found if w is not None]
    if not found:
        return []
    i, w = found[0]
    if i == 0 and len(found) == len(rows):
        return [w]
    f_max = max(x.figures["frequency_hz"] for _, x in found)
    share = len(found) / len(rows)
    t = float(tr.t[i])
    return [
        RunWarning(
            "base_unresolved",
            f"the base's natural frequency with the arm held is above the control rate's "
            f"Nyquist frequency ({w.figures['nyquist_hz']:.4g} Hz) from t = {t:.3g} s, in "
            f"{100 * share:.3g} % of the {len(rows)} rows checked (up to {f_max:.4g} Hz): the "
            "controller cannot act on that mode there, and the deflection recorded once a "
            "period aliases it",
            {**w.figures, "frequency_hz": f_max, "from_t": t, "share_of_rows": share},
        )
    ]


def base_unresolved(robot, xi, q, dt: float) -> RunWarning | None:
    """``base_unresolved``: the base's natural frequency at ``(xi, q)``, the arm held (spring
    and gravity), above the Nyquist frequency of the control period ``dt``; or None."""
    if not np.isfinite(xi).all():
        return None
    H_b, K = robot.kinematics(xi, q).H_b, equilibrium_stiffness(robot, xi, q)
    omega = math.sqrt(max(float(np.linalg.eigvals(np.linalg.solve(H_b, K)).real.max()), 0))
    if omega * dt <= math.pi:
        return None
    f, nyquist = omega / (2.0 * math.pi), 0.5 / dt
    return RunWarning(
        "base_unresolved",
        f"the base's natural frequency, {f:.4g} Hz with the arm held, is above the "
        f"control rate's Nyquist frequency ({nyquist:.4g} Hz): the controller cannot act "
        "on that mode, and the deflection recorded once a period aliases it",
        {"frequency_hz": f, "nyquist_hz": nyquist},
    )
