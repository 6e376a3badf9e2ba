r"""Pseudoinverse resolvers: the paper's method (Sections 4 and 5.2).

* ``pinv``: :math:`\dot q = J^+ v_{ref}` (Exp. 1, :math:`b_b = 0`).
* ``pinv_sc``: :math:`\dot q = J^+ v_{ref} + \dot q_n`, eq. (22), with a
  vibration-suppression self-motion :math:`\dot q_n` in the null space of
  :math:`J`.

When the redundancy is one (``n - m == 1``) and the base has one coordinate
(``k == 1``), :math:`\dot q_n = b_b\, g_b\Delta\xi\, \tilde n_b(q)` with the
smooth cofactor null vector :math:`\tilde n_b` (eq. 21), so that

.. math:: H_{bm}\dot q_n = b_b \det J_{vs}\; g_b \Delta\xi,

i.e. the damping injected into the base is :math:`b_b \det J_{vs}\, g_b`.
The choice of :math:`b_b` (parameter ``mode``):

* ``constant``: :math:`b_b` fixed (Exp. 2).  Injected damping vanishes at
  an algorithmic singularity and *changes sign* with :math:`\det J_{vs}`.
* ``exact``: :math:`b_b = 1/\det J_{vs}` (eq. 17): the null-space component
  meets eq. (19) exactly; unbounded at an algorithmic singularity.
* ``damped``: :math:`b_b = \det J_{vs} / (\det J_{vs}^2 + \lambda^2)`:
  exact far from singularities, bounded, and the injected damping
  :math:`g_b \det^2/(\det^2+\lambda^2)` is never negative.
* ``proportional``: :math:`b_b = c \det J_{vs}`: injected damping
  :math:`c\, g_b \det^2 \ge 0`.

In every other case (``n - m != 1`` or ``k != 1``) the same modes use the
null-space projector :math:`P = I - J^+J` (see ``equations.md``, "General
case"): ``exact`` gives :math:`P H_{bm}^T (H_{bm} P H_{bm}^T)^{-1} G_b\Delta\xi`,
``damped`` adds :math:`\lambda^2 I` inside the inverse, and ``constant`` /
``proportional`` use the transpose form :math:`b_b P H_{bm}^T G_b\Delta\xi`.

Units (SI): with :math:`g_b` in N s/m, :math:`\det J_{vs}` is in kg m^(m+1)
(kg m^3 on TREP-R) and :math:`b_b` in its inverse, 1/(kg m^3).
"""

from __future__ import annotations

import math

import numpy as np

from .. import linalg
from ..exceptions import ResolverError
from ..robot import Kinematics, Robot
from .resolver import Resolution, Resolver, register_resolver

MODES = ("constant", "exact", "damped", "proportional")


def pinv_apply(J: np.ndarray, v: np.ndarray) -> np.ndarray:
    r""":math:`J^+ v` for a wide matrix ``J`` (minimum-norm solution of ``J x = v``).

    Uses :math:`J^T (J J^T)^{-1} v`; falls back to least squares when
    :math:`J J^T` is singular (exactly at a kinematic singularity).
    """
    try:
        return J.T @ linalg.solve(J @ J.T, v)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(J, v, rcond=None)[0]


def nullspace_projector(J: np.ndarray) -> np.ndarray:
    r""":math:`P = I - J^+ J`, the orthogonal projector onto the null space of ``J``.

    Uses :math:`J^+ J = J^T (J J^T)^{-1} J`; falls back to the SVD-based
    pseudoinverse when ``J`` loses rank.
    """
    try:
        return np.eye(J.shape[1]) - J.T @ linalg.solve(J @ J.T, J)
    except np.linalg.LinAlgError:
        return np.eye(J.shape[1]) - np.linalg.pinv(J) @ J


@register_resolver("pinv")
class Pinv(Resolver):
    r"""Pseudoinverse tracking only: :math:`\dot q = J^+ v_{ref}` (Exp. 1)."""

    def solve(self, kin: Kinematics, v_ref, dxi, G_b) -> Resolution:
        return Resolution(pinv_apply(kin.J, v_ref))


@register_resolver("pinv_sc")
class PinvSC(Resolver):
    r"""Pseudoinverse tracking plus singularity-consistent vibration suppression, eq. (22).

    Args:
        mode: How :math:`b_b` is chosen: ``constant``, ``exact``, ``damped``
            or ``proportional`` (see the module docstring).
        b_b: :math:`b_b` for ``constant`` [1/(kg m^3) on TREP-R], the factor
            :math:`c` for ``proportional`` [1/(kg m^3)^2].
        lam: :math:`\lambda` for ``damped`` [kg m^3 on TREP-R].
    """

    def __init__(self, mode: str = "constant", b_b: float = 1.0e4, lam: float = 1.0e-4):
        if mode not in MODES:
            raise ResolverError(f"pinv_sc: mode must be one of {list(MODES)}, got {mode!r}")
        if not math.isfinite(b_b):
            raise ResolverError(f"pinv_sc: b_b must be a finite number, got {b_b}")
        if mode == "damped" and not lam > 0.0:
            raise ResolverError(f"pinv_sc: lam must be positive for mode 'damped', got {lam}")
        self.mode = mode
        self.b_b = float(b_b)
        self.lam = float(lam)
        self._cofactor = False

    def setup(self, robot: Robot, control_period: float) -> None:
        if robot.n <= robot.m:
            raise ResolverError(
                f"pinv_sc: the arm has no redundancy left for vibration suppression "
                f"(n = {robot.n} joints, m = {robot.m} task coordinates)"
            )
        self._cofactor = robot.n - robot.m == 1 and robot.k == 1

    def params(self) -> dict:
        """The parameters this mode uses (``b_b`` or ``lam`` only where they count)."""
        used = {"constant": ("b_b",), "proportional": ("b_b",), "damped": ("lam",), "exact": ()}
        return {"mode": self.mode, **{k: getattr(self, k) for k in used[self.mode]}}

    def b_b_of(self, det: float) -> float:
        """The scalar :math:`b_b` this mode uses at :math:`\\det J_{vs}` = ``det``."""
        if self.mode == "constant":
            return self.b_b
        if self.mode == "exact":
            return 1.0 / det if det != 0.0 else math.inf
        if self.mode == "damped":
            return det / (det * det + self.lam * self.lam)
        return self.b_b * det

    def null_motion(self, kin: Kinematics, dxi, G_b) -> tuple[np.ndarray, float]:
        r"""Vibration-suppression self-motion :math:`\dot q_n` and the :math:`b_b` used."""
        w = G_b @ dxi  # target of eq. (7) [N s]
        if self._cofactor:
            b = self.b_b_of(kin.det_Jvs)
            return b * w[0] * kin.n_b, b
        P = nullspace_projector(kin.J)
        PH = P @ kin.H_bm.T
        if self.mode in ("constant", "proportional"):
            return self.b_b * (PH @ w), self.b_b
        S = kin.H_bm @ PH
        if self.mode == "damped":
            S = S + self.lam * self.lam * np.eye(S.shape[0])
        try:
            return PH @ np.linalg.solve(S, w), float("nan")
        except np.linalg.LinAlgError:
            return np.full(kin.n, np.inf), float("nan")

    def solve(self, kin: Kinematics, v_ref, dxi, G_b) -> Resolution:
        dq_n, b = self.null_motion(kin, dxi, G_b)
        return Resolution(pinv_apply(kin.J, v_ref) + dq_n, {"b_b": b})
