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
from ..robot import Kinematics, Robot
from .pseudoinverse import null_basis, nullspace_projector, pinv_apply
from .resolver import Resolution, Resolver, check_redundancy, register_resolver


def projector_form(J: np.ndarray, H_bm: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    r""":math:`J^+ v + (H_{bm}P)^+ (w - H_{bm}J^+ v)`, the general exact solution.

    Args:
        J: Task Jacobian (m, n), ``n > m``.
        H_bm: Inertia coupling (k, n).
        v: Task velocity :math:`v_{ref}` [m/s], (m,).
        w: Target of eq. (7), :math:`G_b\Delta\xi` [N s], (k,).

    Returns:
        The joint velocities, (n,); ``inf`` where ``k <= n - m`` and
        :math:`H_{bm}PH_{bm}^T` is singular (an algorithmic singularity).
    """
    m, n = J.shape
    k = H_bm.shape[0]
    JJt = J @ J.T  # for J^+ v and P
    dq_t = pinv_apply(J, v, JJt)
    r = w - H_bm @ dq_t
    if k <= n - m:
        PH = nullspace_projector(J, JJt) @ H_bm.T
        try:
            return dq_t + PH @ linalg.lu_solve(H_bm @ PH, r)
        except np.linalg.LinAlgError:
            return np.full(n, np.inf)
    N = null_basis(J)  # (H_bm P)^+ = N (H_bm N)^+, of rank n - m exactly
    return dq_t + N @ np.linalg.lstsq(H_bm @ N, r, rcond=None)[0]


@register_resolver("exact")
class Exact(Resolver):
    r""":math:`\dot q = J_{vs}^{-1} [v_{ref}; G_b\Delta\xi]`, eq. (9); the projector form
    :func:`projector_form` when :math:`J_{vs}` is not square."""

    def setup(self, robot: Robot, control_period: float) -> None:
        if robot.n <= robot.m:
            raise ResolverError(
                "exact: no redundancy left for vibration suppression: J_vs = [J; H_bm] must be "
                "square (k = n - m) for both constraints to hold, and n > m for any "
                f"suppression; here n = {robot.n} arm joints, m = {robot.m} task coordinates, "
                f"k = {robot.k} base coordinates"
            )
        check_redundancy(robot, "exact")

    def solve(self, kin: Kinematics, v_ref, dxi, G_b) -> Resolution:
        w = G_b @ dxi
        if kin.J_vs is None:
            return Resolution(projector_form(kin.J, kin.H_bm, v_ref, w))
        try:
            dq = linalg.lu_solve(kin.J_vs, np.concatenate((v_ref, w)))
        except np.linalg.LinAlgError:
            dq = np.full(kin.n, np.inf)
        return Resolution(dq)
