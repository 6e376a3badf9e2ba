"""The warning ``base_unresolved``: a base mode the control period cannot resolve."""

from __future__ import annotations

import math

import numpy as np

from ..equilibrium import equilibrium_stiffness
from .criteria import RunWarning


def recorded_base_unresolved(tr, dt: float) -> list[RunWarning]:
    """``base_unresolved`` of a recorded run, at its first row (:func:`base_unresolved`)."""
    w = base_unresolved(tr.robot, tr.xi[0], tr.q[0], dt)
    return [] if w is None else [w]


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
