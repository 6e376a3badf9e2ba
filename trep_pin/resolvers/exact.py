r"""The exact solution of the augmented system, eq. (9).

.. math:: \dot q = J_{vs}^{-1} \begin{bmatrix} v_{ref} \\ G_b \Delta\xi \end{bmatrix},
          \qquad J_{vs} = \begin{bmatrix} J \\ H_{bm} \end{bmatrix}

It meets both the tracking constraint (5) and the vibration-suppression
constraint (7) exactly, and so destabilises the system near algorithmic
singularities (:math:`\det J_{vs} = 0`), where :math:`J_{vs}^{-1}` blows up.
Needs a square :math:`J_{vs}`: ``k = n - m``.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ResolverError
from ..robot import Kinematics, Robot
from .resolver import Resolution, Resolver, register_resolver


@register_resolver("exact")
class Exact(Resolver):
    r""":math:`\dot q = J_{vs}^{-1} [v_{ref}; G_b\Delta\xi]`, eq. (9)."""

    def setup(self, robot: Robot, control_period: float) -> None:
        if robot.n != robot.m + robot.k:
            raise ResolverError(
                f"exact: J_vs = [J; H_bm] must be square, i.e. n = m + k; here n = {robot.n} "
                f"arm joints, m = {robot.m} task coordinates, k = {robot.k} base coordinates"
            )

    def solve(self, kin: Kinematics, v_ref, dxi, G_b) -> Resolution:
        rhs = np.concatenate((v_ref, G_b @ dxi))
        try:
            dq = np.linalg.solve(kin.J_vs, rhs)
        except np.linalg.LinAlgError:
            dq = np.full(kin.n, np.inf)
        return Resolution(dq)
