r"""Pseudoinverse resolvers: the paper's method (Sections 4 and 5.2).

* ``pinv``: :math:`\dot q = J^+ v_{ref}` (Exp. 1, :math:`b_b = 0`).
* ``pinv_sc``: :math:`\dot q = J^+ v_{ref} + \dot q_n`, eq. (22), with a
  vibration-suppression self-motion :math:`\dot q_n` in the null space of
  :math:`J`.

Every form below makes the self-motion linear in the target of eq. (7):
:math:`H_{bm}\dot q_n = \Gamma\, G_b\Delta\xi`, with a ``k x k``
*injected-damping matrix* :math:`\Gamma(q)`: the base receives the damping
:math:`\Gamma G_b` (eq. 3); :math:`\Gamma = I` is eq. (7) itself.  A mode
is *sign-consistent* when :math:`\Gamma` is symmetric positive
semi-definite at every configuration, so that the damping it injects never
turns into pumping.

**Square** :math:`J_{vs}` (``k = n - m``), the paper's construction.  The
kernel vector of eq. (14), of :math:`[J\;\, 0;\; H_{bm}\;\, -G_b\Delta\xi]`,
is :math:`[\tilde N_b G_b\Delta\xi;\; \det J_{vs}]` with
:math:`\tilde N_b = \mathrm{adj}(J_{vs})_{[:,\, m:]}` (``n x k``, the last
``k`` columns of the adjugate): :math:`J\tilde N_b = 0`,
:math:`H_{bm}\tilde N_b = \det J_{vs}\, I_k`, and eq. (22) is

.. math:: \dot q_n = b_b\, \tilde N_b\, G_b\Delta\xi, \qquad
          \Gamma = b_b \det J_{vs}\, I_k.

For ``n - m = k = 1`` (TREP-R) :math:`\tilde N_b` is the cofactor null
vector :math:`\tilde n_b` of eq. (21), and the injected damping is
:math:`b_b \det J_{vs}\, g_b`.  The choice of :math:`b_b` (parameter ``mode``):

* ``constant``: :math:`b_b` fixed (Exp. 2).  Injected damping vanishes at
  an algorithmic singularity and *changes sign* with :math:`\det J_{vs}`.
* ``exact``: :math:`b_b = 1/\det J_{vs}` (eq. 17), :math:`\Gamma = I`: the
  null-space component meets eq. (19) exactly; unbounded at an algorithmic
  singularity.
* ``damped``: :math:`b_b = \det J_{vs} / (\det J_{vs}^2 + \lambda^2)`:
  exact far from singularities, bounded, and
  :math:`\Gamma = \det^2/(\det^2+\lambda^2)\, I` is never negative.
* ``proportional``: :math:`b_b = c \det J_{vs}`:
  :math:`\Gamma = c \det^2 I`, never negative for :math:`c \ge 0`.

**Not square** (``k != n - m``): :math:`\det J_{vs}` does not exist, nor a
sign that a constant :math:`b_b` could lose.  The modes use the null-space
projector :math:`P = I - J^+J` (``docs/method.md``, §3.6) and the
null-space coupling :math:`A = H_{bm}PH_{bm}^T`, positive semi-definite:

* ``constant`` and ``proportional`` (the same here): the transpose form
  :math:`\dot q_n = b_b P H_{bm}^T G_b\Delta\xi`, :math:`\Gamma = b_b A`.
* ``exact``: :math:`\dot q_n = (H_{bm}P)^+ G_b\Delta\xi`.  For
  ``k < n - m`` that is :math:`P H_{bm}^T A^{-1} G_b\Delta\xi`,
  :math:`\Gamma = I`, unbounded where :math:`A` loses rank (an algorithmic
  singularity, ``Kinematics.as_measure = 0``).  For ``k > n - m`` eq. (7)
  holds in the least-squares sense only: :math:`\Gamma` is the orthogonal
  projector onto the range of :math:`H_{bm}P`, so at most ``n - m`` base
  directions are damped (suppression is partial; ``setup`` warns).
* ``damped``: :math:`\dot q_n = P H_{bm}^T (A + \lambda^2 I)^{-1}
  G_b\Delta\xi`, :math:`\Gamma = A (A + \lambda^2 I)^{-1}`, eigenvalues
  :math:`a_i/(a_i + \lambda^2) \in [0, 1)`; it tends to ``exact`` as
  :math:`\lambda \to 0`, in the partial case too.

So ``exact``, ``damped`` and ``proportional`` (:math:`c \ge 0`) are
sign-consistent in every case; ``constant`` only where :math:`J_{vs}` is not
square (with :math:`b_b \ge 0`).

**Direction-wise suppression** (parameter ``form``).  With a square
:math:`J_{vs}` and ``k >= 2`` the adjugate form's scalar factor
:math:`\det^2/(\det^2+\lambda^2)` shrinks the damping of *every* base
direction together as soon as one of them is weakly coupled to the
self-motion (the determinant is the product of all directions' couplings).
``form="projector"`` uses the projector form above for a square
:math:`J_{vs}` too: with an orthonormal null basis :math:`N` of :math:`J`
(:math:`P = NN^T`) and the SVD :math:`H_{bm}N = U\Sigma V^T`,
:math:`A = U\Sigma^2U^T` and the ``damped`` mode injects
:math:`\Gamma = U\,\mathrm{diag}\big(\sigma_i^2/(\sigma_i^2+\lambda^2)\big)U^T`:
each base direction :math:`u_i` is damped by its own factor, near 1 wherever
its coupling :math:`\sigma_i \gg \lambda`, whatever the others' are
(``docs/method.md``, §3.9).  ``form="adjugate"`` is the paper's form
(cofactor for ``n - m = k = 1``); ``form="auto"`` (default) is the adjugate
form where :math:`J_{vs}` is square, the projector form otherwise.  With
``k = 1`` both forms damp the one direction, but :math:`\lambda` and
:math:`b_b` have different units (below).

Units (SI): with :math:`g_b` in N s/m, :math:`b_b` (``constant``) has the
inverse unit of :math:`\det J_{vs}`, :math:`c` (``proportional``) its
inverse square, and :math:`\lambda` its unit: kg m^(m+1) for one
translational base coordinate (kg m^3 on TREP-R).  In the projector form
:math:`b_b` is in 1/(unit of :math:`H_{bm}`)^2 and :math:`\lambda` in the
unit of :math:`H_{bm}` (kg m for a translating base).
"""

from __future__ import annotations

import math

import numpy as np

from .. import linalg
from ..exceptions import ResolverError
from ..kinematics import Kinematics
from ..robot import Robot
from .base import Gains, Resolution, Resolver, check_redundancy
from .forms import adjugate_apply, identity, null_basis, nullspace_projector, pinv_apply
from .registry import register_resolver

MODES = ("constant", "exact", "damped", "proportional")
FORMS = ("auto", "adjugate", "projector")


@register_resolver("pinv")
class Pinv(Resolver):
    r"""Pseudoinverse tracking only: :math:`\dot q = J^+ v_{ref}` (Exp. 1)."""

    def solve(self, kin: Kinematics, v_ref, ref) -> Resolution:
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
        form: ``auto``, ``adjugate`` (one scalar factor for every base
            direction; needs a square :math:`J_{vs}`) or ``projector``
            (direction-wise; see the module docstring).
    """

    def __init__(
        self, mode: str = "constant", b_b: float = 1.0e4, lam: float = 1.0e-4, form: str = "auto"
    ):
        if mode not in MODES:
            raise ResolverError(f"pinv_sc: mode must be one of {list(MODES)}, got {mode!r}")
        if form not in FORMS:
            raise ResolverError(
                f"pinv_sc: form must be one of {list(FORMS)}, got {form!r}", field="params"
            )
        if not math.isfinite(b_b):
            raise ResolverError(f"pinv_sc: b_b must be a finite number, got {b_b}")
        if mode == "damped" and not lam > 0.0:
            raise ResolverError(f"pinv_sc: lam must be positive for mode 'damped', got {lam}")
        self.mode = mode
        self.b_b = float(b_b)
        self.lam = float(lam)
        self.form = form
        self._cofactor = False
        self._projector = form == "projector"

    def setup(self, robot: Robot, control_period: float, gains: Gains) -> None:
        """Refuse ``n <= m``, warn when ``k > n - m`` (partial suppression)."""
        super().setup(robot, control_period, gains)
        check_redundancy(robot, "pinv_sc")
        square = robot.n - robot.m == robot.k
        if self.form == "adjugate" and not square:
            raise ResolverError(
                f"pinv_sc: form 'adjugate' needs a square J_vs (k = n - m), got n = {robot.n}, "
                f"m = {robot.m}, k = {robot.k}; use form 'projector' or 'auto'",
                field="params",
            )
        self._cofactor = robot.n - robot.m == 1 and robot.k == 1 and not self._projector

    def params(self) -> dict:
        """The parameters this mode uses (``b_b`` or ``lam`` only where they count)."""
        used = {"constant": ("b_b",), "proportional": ("b_b",), "damped": ("lam",), "exact": ()}
        form = {} if self.form == "auto" else {"form": self.form}
        return {"mode": self.mode, **{k: getattr(self, k) for k in used[self.mode]}, **form}

    def b_b_of(self, det: float) -> float:
        """The scalar :math:`b_b` this mode uses at :math:`\\det J_{vs}` = ``det``."""
        if self.mode == "constant":
            return self.b_b
        if self.mode == "exact":
            return 1.0 / det if det != 0.0 else math.inf
        if self.mode == "damped":
            return det / (det * det + self.lam * self.lam)
        return self.b_b * det

    def null_motion(self, kin: Kinematics, dxi, G_b, JJt=None) -> tuple[np.ndarray, float]:
        r"""Vibration-suppression self-motion :math:`\dot q_n` and the :math:`b_b` used.

        The form follows the kinematics (module docstring): cofactor
        (``n - m = k = 1``), adjugate (square :math:`J_{vs}`) or projector
        (otherwise).  The returned :math:`b_b` is ``nan`` where the form
        uses no scalar :math:`b_b`.  ``JJt``: :math:`J J^T`, when already
        computed (the projector form uses it).
        """
        w = G_b @ dxi  # target of eq. (7) [N s]
        if self._cofactor:
            b = self.b_b_of(kin.det_Jvs)
            return b * w[0] * kin.n_b, b
        if kin.J_vs is not None and not self._projector:  # square: b_b adj(J_vs)[:, m:] w, (14)
            b = self.b_b_of(kin.det_Jvs)
            y = np.concatenate((np.zeros(kin.m), w))
            if self.mode == "exact":
                try:
                    return linalg.lu_solve(kin.J_vs, y), b
                except np.linalg.LinAlgError:
                    return np.full(kin.n, np.inf), b
            return b * adjugate_apply(kin.J_vs, y, kin.det_Jvs), b
        P = nullspace_projector(kin.J, JJt)
        PH = P @ kin.H_bm.T
        if self.mode in ("constant", "proportional"):
            return self.b_b * (PH @ w), self.b_b
        if self.mode == "exact" and kin.k > kin.n - kin.m:  # partial: least squares
            N = null_basis(kin.J)
            return N @ np.linalg.lstsq(kin.H_bm @ N, w, rcond=None)[0], float("nan")
        S = kin.H_bm @ PH
        if self.mode == "damped":
            S = S + self.lam * self.lam * identity(S.shape[0])
        try:
            return PH @ linalg.lu_solve(S, w), float("nan")
        except np.linalg.LinAlgError:
            return np.full(kin.n, np.inf), float("nan")

    def solve(self, kin: Kinematics, v_ref, ref) -> Resolution:
        J = kin.J
        JJt = J @ J.T  # for J^+ v_ref and, in the projector form, P
        dq_n, b = self.null_motion(kin, kin.dxi, self.gains.G_b, JJt)
        return Resolution(pinv_apply(J, v_ref, JJt) + dq_n, {"b_b": b})
