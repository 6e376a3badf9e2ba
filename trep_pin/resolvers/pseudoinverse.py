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

**Posture** (parameters ``posture_gain``, ``rest``).  Where redundancy is left
after tracking and suppression (``n > m + k``), the self-motion that neither
touches would drift without bound; ``pinv_sc`` adds a pull towards a rest
posture in the null space of both constraints,

.. math:: \dot q_p = -k_p\, P_{vs} W (q - q_r), \qquad
          P_{vs} = I - J_{vs}^+ J_{vs}, \quad J_{vs} = [J;\ H_{bm}],

so :math:`J\dot q_p = 0` and :math:`H_{bm}\dot q_p = 0`: neither the tracking
nor the suppression changes.  :math:`q_r` is ``rest`` (default: the middle
of each joint's position range), :math:`W` weighs each joint by the inverse
square of its half-range (normalised to mean 1; a joint without limits and
without a ``rest`` value is not pulled), :math:`k_p` [1/s] the rate
(``docs/method.md``, §3.11).  Where ``n <= m + k``, :math:`P_{vs} = 0` and the
term vanishes.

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
from .base import Gains, Resolution, Resolver, check_redundancy, subclass_params
from .forms import adjugate_apply, identity, null_basis, nullspace_projector, pinv_apply
from .registry import register_resolver
from .scales import LAM_REL, absolute_or_relative, check_coupled, coupling_scale

MODES = ("constant", "exact", "damped", "proportional")
#: ``b_b`` of the modes ``constant`` and ``proportional`` when none is given [1/(kg m^3)].
PAPER_B_B = 1.0e4
FORMS = ("auto", "adjugate", "projector")


def posture_terms(robot: Robot, rest=None) -> tuple[np.ndarray, np.ndarray] | None:
    """``(q_r, W)`` of the posture term (module docstring), or None where the arm has no
    redundancy left after tracking and suppression (``n <= m + k``).

    Raises:
        ResolverError: ``rest`` not one finite value per arm joint (``field="params"``).
    """
    q_rest = None if rest is None else rest_posture(robot, rest)
    if robot.n <= robot.m + robot.k:
        return None
    half = 0.5 * (robot.q_max - robot.q_min)
    bounded = np.isfinite(half) & (half > 0)
    if rest is None:
        # the mid-range of the bounded joints; a continuous joint's (inf - inf) is never formed
        q_r = 0.5 * (np.where(bounded, robot.q_max, 0.0) + np.where(bounded, robot.q_min, 0.0))
        given = bounded
    else:
        q_r, given = q_rest, np.ones(robot.n, dtype=bool)
    w = np.where(bounded, 1.0 / np.where(bounded, half, 1.0) ** 2, 1.0) * given
    return q_r, (w / w[w > 0].mean() if np.any(w > 0) else w)


def rest_posture(robot: Robot, rest) -> np.ndarray:
    """``rest`` as one finite value per arm joint.

    Raises:
        ResolverError: Anything else (``field="params"``).
    """
    try:
        q_r = np.asarray(rest, dtype=float)
    except (TypeError, ValueError):
        q_r = None
    if q_r is None or q_r.shape != (robot.n,) or not np.all(np.isfinite(q_r)):
        raise ResolverError(
            f"pinv_sc: rest: expected {robot.n} finite joint values "
            f"({list(robot.arm_joints)}), got {rest!r}",
            field="params",
        )
    return q_r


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
            or ``proportional`` (see the module docstring); default ``damped``,
            or ``constant`` when only ``b_b`` is given.
        b_b: :math:`b_b` for ``constant`` [1/(kg m^3) on TREP-R], the factor
            :math:`c` for ``proportional`` [1/(kg m^3)^2]; default 1e4.
        lam: :math:`\lambda` for ``damped``, absolute [kg m^3 on TREP-R].
        lam_rel: :math:`\lambda` for ``damped`` relative to the coupling of the
            self-motion to the base at the start (:mod:`~trep_pin.resolvers.scales`;
            default 0.2 when ``lam`` is not given).
        form: ``auto``, ``adjugate`` (one scalar factor for every base
            direction; needs a square :math:`J_{vs}`) or ``projector``
            (direction-wise; see the module docstring).
        posture_gain: :math:`k_p` [1/s] of the pull towards the rest posture in
            the redundancy left after tracking and suppression (0: none).
        rest: The rest posture [rad or m], one value per arm joint; default the
            middle of each joint's position range.
    """

    def __init__(
        self,
        mode: str | None = None,
        b_b: float | None = None,
        lam: float | None = None,
        lam_rel: float | None = None,
        form: str = "auto",
        posture_gain: float = 1.0,
        rest=None,
    ):
        if mode is None and b_b is not None and (lam is not None or lam_rel is not None):
            raise ResolverError(
                "pinv_sc: b_b and lam given without a mode; give mode: constant, "
                "proportional or damped",
                field="params",
            )
        if mode is None:  # a b_b given alone is the paper's constant b_b (Exp. 2)
            mode = "constant" if b_b is not None else "damped"
        b_b = PAPER_B_B if b_b is None else b_b
        if mode not in MODES:
            raise ResolverError(f"pinv_sc: mode must be one of {list(MODES)}, got {mode!r}")
        if form not in FORMS:
            raise ResolverError(
                f"pinv_sc: form must be one of {list(FORMS)}, got {form!r}", field="params"
            )
        if not math.isfinite(b_b):
            raise ResolverError(f"pinv_sc: b_b must be a finite number, got {b_b}")
        if mode == "damped":
            self.lam, self.lam_rel = absolute_or_relative(
                "pinv_sc", "lam", lam, lam_rel, LAM_REL, requirement="positive for mode 'damped'"
            )
        else:  # lam counts only in mode damped
            self.lam, self.lam_rel = lam, lam_rel
        self._lam = self.lam  # the run's lambda; a relative one is set at its first step
        self.mode = mode
        self.b_b = float(b_b)
        self.form = form
        if not (isinstance(posture_gain, (int, float)) and math.isfinite(posture_gain)
                and posture_gain >= 0):  # fmt: skip
            raise ResolverError(
                f"pinv_sc: posture_gain must be a number >= 0 [1/s], got {posture_gain!r}",
                field="params",
            )
        self.posture_gain = float(posture_gain)
        self.rest = rest
        self._posture = None  # (q_r, W) where redundancy is left, else None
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
        if self.rest is not None:  # checked where no posture term uses it, too
            rest_posture(robot, self.rest)
        self._posture = posture_terms(robot, self.rest) if self.posture_gain > 0 else None

    def reset(self) -> None:
        r"""Forget the last run's :math:`\lambda` when it is relative."""
        self._lam = self.lam

    def resolved(self) -> dict:
        """``{"lam": value}`` when ``lam`` is relative and the run has begun."""
        if self.mode != "damped" or self.lam is not None or self._lam is None:
            return {}
        return {"lam": self._lam}

    def check_coupled(self, kin: Kinematics) -> None:
        """Refuse ``lam_rel`` where its scale is round-off (:func:`~.scales.check_coupled`:
        a base coordinate the arm does not move; in the projector form, none it moves)."""
        projector = self._projector or kin.J_vs is None  # the form null_motion takes
        form = "lam (absolute)" if projector else "lam (absolute), or form: projector"
        check_coupled(kin, self.robot, "pinv_sc", projector, form)

    def lam_of(self, scale: float) -> float:
        r"""The run's :math:`\lambda`; a relative one is fixed at the first call as
        ``lam_rel * scale`` (``scale``: :math:`|\det J_{vs}|`, or
        :func:`~trep_pin.resolvers.scales.coupling_scale` in the projector form,
        at the start).

        Raises:
            ResolverError: The start's coupling is zero (an algorithmic singularity):
                there is nothing for ``lam_rel`` to be relative to.
        """
        if self._lam is None:
            lam = self.lam_rel * scale
            if not (math.isfinite(lam) and lam > 0.0):
                raise ResolverError(
                    f"pinv_sc: the start is at an algorithmic singularity (coupling {scale:.3g}), "
                    "so lam_rel has no scale; give lam (absolute)",
                    field="params",
                )
            self._lam = lam
        return self._lam

    def params(self) -> dict:
        """The parameters this mode uses (``b_b`` or ``lam`` only where they count), and a
        subclass's own, as given."""
        lam = ("lam",) if self.lam is not None else ("lam_rel",)
        used = {"constant": ("b_b",), "proportional": ("b_b",), "damped": lam, "exact": ()}
        form = {} if self.form == "auto" else {"form": self.form}
        posture = {} if self.posture_gain == 1.0 else {"posture_gain": self.posture_gain}
        if self.rest is not None:
            posture["rest"] = self.rest
        return {
            "mode": self.mode,
            **{k: getattr(self, k) for k in used[self.mode]},
            **form,
            **posture,
            **subclass_params(self, PinvSC),
        }

    def b_b_of(self, det: float) -> float:
        """The scalar :math:`b_b` this mode uses at :math:`\\det J_{vs}` = ``det``."""
        if self.mode == "constant":
            return self.b_b
        if self.mode == "exact":
            return 1.0 / det if det != 0.0 else math.inf
        if self.mode == "damped":
            lam = self.lam_of(abs(det))
            return det / (det * det + lam * lam)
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
            lam = self._lam if self._lam is not None else self.lam_of(coupling_scale(kin))
            S = S + lam * lam * identity(S.shape[0])
        try:
            return PH @ linalg.lu_solve(S, w), float("nan")
        except np.linalg.LinAlgError:
            return np.full(kin.n, np.inf), float("nan")

    def solve(self, kin: Kinematics, v_ref, ref) -> Resolution:
        if self._lam is None and self.mode == "damped":  # lam_rel's scale, at the start
            self.check_coupled(kin)
        J = kin.J
        JJt = J @ J.T  # for J^+ v_ref and, in the projector form, P
        dq_n, b = self.null_motion(kin, kin.dxi, self.gains.G_b, JJt)
        dq = pinv_apply(J, v_ref, JJt) + dq_n
        if self._posture is not None:
            dq = dq + self.posture_motion(kin)
        return Resolution(dq, {"b_b": b})

    def posture_motion(self, kin: Kinematics) -> np.ndarray:
        r""":math:`\dot q_p = -k_p P_{vs} W (q - q_r)`, in the null space of :math:`J` and
        :math:`H_{bm}` (zero where ``n <= m + k``)."""
        q_r, W = self._posture
        N = null_basis(np.vstack((kin.J, kin.H_bm)))
        return -self.posture_gain * (N @ (N.T @ (W * (kin.q - q_r))))
