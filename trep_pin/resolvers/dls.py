r"""Damped least squares with adaptive damping: through kinematic and algorithmic
singularities with bounded joint speeds (``docs/method.md``, §3.10).

* ``dls``: tracking only, :math:`\dot q = J^T (JJ^T + \mu^2 I)^{-1} v_{ref}`.
* ``exact_dls``: both constraints, the exact solution (9) far from algorithmic
  singularities and its damped least-squares form near them,
  :math:`\dot q = J_{vs}^T (J_{vs}J_{vs}^T + \mu^2 I)^{-1} [v_{ref};\ G_b\Delta\xi]`
  (any ``k``: the wide or tall :math:`J_{vs}` alike).

The damping is scheduled on how close the matrix :math:`M` (:math:`J` or
:math:`J_{vs}`) is to losing rank (parameter ``schedule``):

* ``sigma`` (Chiaverini 1997; Deo and Walker): on its smallest singular value,
  :math:`\mu^2 = \big(1 - (\sigma_{min}/\epsilon)^2\big)\,\mu_{max}^2` for
  :math:`\sigma_{min} < \epsilon`, else 0;
* ``manipulability`` (Nakamura and Hanafusa 1986): on
  :math:`w = \sqrt{\det MM^T}`, :math:`\mu^2 = \mu_{max}^2 (1 - w/\epsilon)^2` for
  :math:`w < \epsilon`, else 0.

So the law *is* the undamped one (``pinv``; the exact solution (9)) wherever
the matrix is well-conditioned, the damping grows continuously from 0 at the
threshold to :math:`\mu_{max}^2` at the singularity, and the joint speed is
bounded there by :math:`|y|/(2\mu)`.  Units: ``epsilon`` in those of the
measure (:math:`\sigma` of :math:`J`: m/rad for a position task; of
:math:`J_{vs}`: its rows mix m/rad and kg m/rad, so :math:`\epsilon` is set
per arm), ``mu_max`` in those of :math:`\sigma`.
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import ResolverError
from ..kinematics import Kinematics
from ..robot import Robot
from .base import Gains, Resolution, Resolver, check_redundancy
from .registry import register_resolver

SCHEDULES = ("sigma", "manipulability")


def damping(M: np.ndarray, schedule: str, epsilon: float, mu_max: float) -> tuple[float, float]:
    r""":math:`\mu^2` of the schedule at the matrix ``M``, and the measure it used
    (:math:`\sigma_{min}` or :math:`w`)."""
    s = np.linalg.svd(M, compute_uv=False)
    r = min(M.shape)
    if schedule == "sigma":
        measure = float(s[r - 1]) if r else 0.0
        ratio = measure / epsilon
        return (1.0 - ratio * ratio) * mu_max * mu_max if ratio < 1.0 else 0.0, measure
    measure = float(np.prod(s[:r]))
    return (mu_max * (1.0 - measure / epsilon)) ** 2 if measure < epsilon else 0.0, measure


def damped_solve(M: np.ndarray, y: np.ndarray, mu2: float) -> np.ndarray:
    r""":math:`M^T (MM^T + \mu^2 I)^{-1} y`; the minimum-norm least-squares solution
    (:math:`M^+ y`) where :math:`\mu^2 = 0`."""
    if mu2 == 0.0:
        return np.linalg.lstsq(M, y, rcond=None)[0]
    return M.T @ np.linalg.solve(M @ M.T + mu2 * np.eye(M.shape[0]), y)


class _Scheduled(Resolver):
    """The parameters and checks shared by the two damped laws."""

    name = ""

    def __init__(self, epsilon: float = 0.01, mu_max: float = 0.01, schedule: str = "sigma"):
        if schedule not in SCHEDULES:
            raise ResolverError(
                f"{self.name}: schedule must be one of {list(SCHEDULES)}, got {schedule!r}",
                field="params",
            )
        for key, value in (("epsilon", epsilon), ("mu_max", mu_max)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ResolverError(
                    f"{self.name}: {key} must be a positive number, got {value!r}",
                    field="params",
                )
        self.epsilon, self.mu_max, self.schedule = float(epsilon), float(mu_max), schedule


@register_resolver("dls")
class DLS(_Scheduled):
    r"""Damped least-squares tracking, :math:`\dot q = J^T (JJ^T + \mu^2 I)^{-1} v_{ref}`,
    with :math:`\mu^2` scheduled on :math:`J` (see :mod:`trep_pin.resolvers.dls`); no
    vibration suppression.

    Args:
        epsilon: Threshold of the measure below which the damping acts.
        mu_max: Damping at the singularity.
        schedule: ``sigma`` or ``manipulability``.
    """

    name = "dls"

    def solve(self, kin: Kinematics, v_ref, ref) -> Resolution:
        mu2, measure = damping(kin.J, self.schedule, self.epsilon, self.mu_max)
        return Resolution(damped_solve(kin.J, v_ref, mu2), {"mu2": mu2, "measure": measure})


@register_resolver("exact_dls")
class ExactDLS(_Scheduled):
    r"""The exact solution (9) with a damped least-squares fallback near algorithmic
    singularities: :math:`\dot q = J_{vs}^T (J_{vs}J_{vs}^T + \mu^2 I)^{-1}
    [v_{ref};\ G_b\Delta\xi]`, :math:`\mu^2` scheduled on :math:`J_{vs}`.

    Args:
        epsilon: Threshold of the measure of :math:`J_{vs}` below which the damping acts.
        mu_max: Damping at the singularity.
        schedule: ``sigma`` or ``manipulability``.
    """

    name = "exact_dls"

    def setup(self, robot: Robot, control_period: float, gains: Gains) -> None:
        super().setup(robot, control_period, gains)
        check_redundancy(robot, "exact_dls")

    def solve(self, kin: Kinematics, v_ref, ref) -> Resolution:
        J_vs = np.vstack((kin.J, kin.H_bm))
        y = np.concatenate((v_ref, self.gains.G_b @ kin.dxi))
        mu2, measure = damping(J_vs, self.schedule, self.epsilon, self.mu_max)
        return Resolution(damped_solve(J_vs, y, mu2), {"mu2": mu2, "measure": measure})
