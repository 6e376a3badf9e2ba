r"""The exact solution of the augmented system, eq. (9), and its general form.

Square :math:`J_{vs}` (``k = n - m``):

.. math:: \dot q = J_{vs}^{-1} \begin{bmatrix} v_{ref} \\ G_b \Delta\xi \end{bmatrix},
          \qquad J_{vs} = \begin{bmatrix} J \\ H_{bm} \end{bmatrix}

It meets both the tracking constraint (5) and the vibration-suppression
constraint (7) exactly, and so destabilises the system near algorithmic
singularities (:math:`\det J_{vs} = 0`), where :math:`J_{vs}^{-1}` blows up.

Any ``n > m`` and ``k`` (``docs/method.md``, §3.6): tracking first,
then eq. (7) in the null space :math:`P = I - J^+J` of :math:`J`,

.. math:: \dot q = J^+ v_{ref} + (H_{bm}P)^+ (G_b\Delta\xi - H_{bm}J^+ v_{ref}),

* ``k <= n - m``: :math:`(H_{bm}P)^+ = P H_{bm}^T (H_{bm}PH_{bm}^T)^{-1}`;
  both constraints hold exactly, and :math:`\dot q` is their minimum-norm
  solution (it lies in the row space of :math:`J_{vs}`); for ``k = n - m``
  it is :math:`J_{vs}^{-1}[v_{ref}; G_b\Delta\xi]`.  Singular where
  :math:`H_{bm}PH_{bm}^T` loses rank (``as_measure`` = 0).
* ``k > n - m``: tracking holds, eq. (7) only in the least-squares sense
  (minimum norm among the least-squares null motions): suppression is
  partial (:meth:`Exact.setup` warns).
"""

from __future__ import annotations

import numpy as np

from .. import linalg
from ..exceptions import ResolverError
from ..kinematics import Kinematics
from ..robot import Robot
from .base import Gains, Resolution, Resolver, check_redundancy
from .forms import projector_form
from .registry import register_resolver


@register_resolver("exact")
class Exact(Resolver):
    r""":math:`\dot q = J_{vs}^{-1} [v_{ref}; G_b\Delta\xi]`, eq. (9); the projector form
    :func:`projector_form` when :math:`J_{vs}` is not square."""

    def setup(self, robot: Robot, control_period: float, gains: Gains) -> None:
        super().setup(robot, control_period, gains)
        if robot.n <= robot.m:
            raise ResolverError(
                "exact: no redundancy left for vibration suppression: J_vs = [J; H_bm] must be "
                "square (k = n - m) for both constraints to hold, and n > m for any "
                f"suppression; here n = {robot.n} arm joints, m = {robot.m} task coordinates, "
                f"k = {robot.k} base coordinates"
            )
        check_redundancy(robot, "exact")

    def solve(self, kin: Kinematics, v_ref, ref) -> Resolution:
        w = self.gains.G_b @ kin.dxi
        if kin.J_vs is None:
            return Resolution(projector_form(kin.J, kin.H_bm, v_ref, w))
        try:
            dq = linalg.lu_solve(kin.J_vs, np.concatenate((v_ref, w)))
        except np.linalg.LinAlgError:
            dq = np.full(kin.n, np.inf)
        return Resolution(dq)
