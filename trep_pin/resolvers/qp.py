r"""Quadratic-program resolver (quadprog).

.. math::
    \min_{\dot q}\; w_t \|J\dot q - v_{ref}\|^2
        + w_{vs} \|H_{bm}\dot q - h^*\|^2 + \epsilon \|\dot q\|^2

subject to the joint velocity limits :math:`|\dot q| \le \dot q_{max}` and to
the joint position limits, enforced over a horizon :math:`h`:
:math:`(q_{min} - q)/h \le \dot q \le (q_{max} - q)/h` -- the bounds of
:meth:`trep_pin.limits.LimitGuard.bounds`, which the control loop's guard
applies to every resolver (with the same horizon by default, the QP's
command passes it unchanged).

The momentum target :math:`h^*` (parameter ``suppression``):

* ``added`` (default): :math:`h^* = H_{bm}J^+v_{ref} + G_b\Delta\xi`, the
  momentum of the tracking motion plus the suppression's, as eq. (22) adds
  the self-motion to :math:`J^+v_{ref}`.  With tracking met, the momentum
  residual is that of the self-motion alone, and the minimiser is ``pinv_sc``'s
  damped projector form with :math:`\lambda^2 = \epsilon/w_{vs}`, within the
  bounds (``docs/method.md``, §3.12).
* ``total``: :math:`h^* = G_b\Delta\xi`, eq. (7) on the whole motion; with both
  residuals met it is eq. (9) (``exact``), which also cancels the tracking
  motion's own momentum and, near a kinematic singularity, asks for joint
  speeds the arm does not have.

End-tip tracking and the momentum target are weighted objectives; with
``tracking="hard"`` tracking becomes an equality constraint (priority), and
the resolver falls back to the weighted form in a step where that is
infeasible.  The regulariser :math:`\epsilon` keeps the problem strictly
convex, which also makes it well-behaved at singularities (a damped
least-squares solution).

Any ``n``, ``m``, ``k``: with ``k > n - m`` the vibration term can be met
only in part without giving up tracking, and with ``n <= m`` only by giving
it up; :meth:`QP.setup` warns in both cases (the weights decide the trade).

Units: :math:`w_t` [s^2/m^2], :math:`w_{vs}` [1/(N s)^2], :math:`\epsilon`
[s^2/rad^2]; only their ratios matter.  ``w_vs`` and ``epsilon`` are absolute;
by default they follow from the arm's scales at the start
(:mod:`~trep_pin.resolvers.scales`): :math:`\epsilon = \epsilon_{rel} w_t s_J^2`
and :math:`w_{vs} = \epsilon/\lambda^2`, :math:`\lambda = \lambda_{rel} s_0`.
"""

from __future__ import annotations

import numpy as np
import quadprog

from ..exceptions import ResolverError
from ..kinematics import Kinematics
from ..limits import LimitGuard
from ..robot import Robot
from .base import Gains, Resolution, Resolver, check_redundancy
from .forms import pinv_apply
from .registry import register_resolver
from .scales import (
    EPSILON_REL,
    LAM_REL,
    absolute_or_relative,
    check_coupled,
    coupling_scale,
    tracking_scale,
)

#: The momentum targets of the QP (module docstring).
SUPPRESSION = ("added", "total")

_NO_LIMIT = 1e3  # [rad/s or m/s] the bound of a joint without any limit
#: Largest weight over regulariser: beyond it epsilon is lost in the rounding of the
#: weighted terms (double precision: 2.2e-16 of terms of order 1), and the Hessian can
#: be singular to rounding.
MAX_WEIGHT_RATIO = 1.0e15


@register_resolver("qp")
class QP(Resolver):
    r"""Weighted tracking + vibration suppression under joint limits.

    Args:
        w_track: Weight of end-tip tracking.
        w_vs: Weight of the momentum target, absolute [1/(N s)^2].
        epsilon: Joint-velocity regularisation (> 0), absolute [s^2/rad^2].
        lam_rel: ``w_vs`` from the damping it gives the suppression,
            :math:`w_{vs} = \epsilon/(\lambda_{rel} s_0)^2` (default 0.2 when ``w_vs``
            is not given; ``s_0`` as ``pinv_sc``'s projector form).
        epsilon_rel: ``epsilon`` relative, :math:`\epsilon = \epsilon_{rel} w_t s_J^2`
            (default 1e-5 when ``epsilon`` is not given).
        suppression: The momentum target, ``added`` or ``total`` (module docstring).
        tracking: ``"soft"`` (weighted) or ``"hard"`` (equality, priority).
        limit_horizon: Horizon ``h`` of the position limits [s].
        velocity_scale: Fraction of the URDF velocity limits the QP may use.
    """

    def __init__(
        self,
        w_track: float = 1.0,
        w_vs: float | None = None,
        epsilon: float | None = None,
        lam_rel: float | None = None,
        epsilon_rel: float | None = None,
        suppression: str = "added",
        tracking: str = "soft",
        limit_horizon: float = 0.05,
        velocity_scale: float = 1.0,
    ):
        if tracking not in ("soft", "hard"):
            raise ResolverError(f"qp: tracking must be 'soft' or 'hard', got {tracking!r}")
        if suppression not in SUPPRESSION:
            raise ResolverError(
                f"qp: suppression must be one of {list(SUPPRESSION)}, got {suppression!r}",
                field="params",
            )
        if not w_track >= 0.0:
            raise ResolverError(f"qp: w_track must be >= 0, got {w_track}")
        self.w_vs, self.lam_rel = absolute_or_relative("qp", "w_vs", w_vs, lam_rel, LAM_REL,
                                                       zero=True, relative_key="lam_rel")  # fmt: skip
        self.epsilon, self.epsilon_rel = absolute_or_relative(
            "qp", "epsilon", epsilon, epsilon_rel, EPSILON_REL
        )
        if self.epsilon is None and not w_track > 0.0:
            raise ResolverError(
                "qp: epsilon_rel is relative to w_track, which is 0; give epsilon", field="params"
            )
        if self.epsilon is not None:
            _check_convex(max(w_track, self.w_vs or 0.0), self.epsilon)
        elif not self.epsilon_rel >= 1.0 / MAX_WEIGHT_RATIO:
            raise ResolverError(
                f"qp: epsilon_rel must be >= {1.0 / MAX_WEIGHT_RATIO:.0e} (else the problem is "
                f"not strictly convex to rounding), got {self.epsilon_rel:.3g}; raise epsilon_rel"
            )
        self.suppression = suppression
        if not limit_horizon > 0.0:
            raise ResolverError(f"qp: limit_horizon must be > 0 s, got {limit_horizon}")
        if not 0.0 < velocity_scale <= 1.0:
            raise ResolverError(f"qp: velocity_scale must be in (0, 1], got {velocity_scale}")
        self.w_track = float(w_track)
        self._weights = None  # (w_vs, epsilon) of the run, set at its first step
        self.tracking = tracking
        self.limit_horizon = float(limit_horizon)
        self.velocity_scale = float(velocity_scale)

    def setup(self, robot: Robot, control_period: float, gains: Gains) -> None:
        """Cache the limits; warn if ``n <= m`` or ``k > n - m`` (suppression traded or partial)."""
        super().setup(robot, control_period, gains)
        if self.w_vs != 0.0:
            check_redundancy(robot, "qp", required=False)
        n = robot.n
        self._guard = self.command_bounds(robot)
        self._C = np.hstack((np.eye(n), -np.eye(n)))
        self._eye = np.eye(n)

    def reset(self) -> None:
        """Forget the last run's weights (relative ones are set at the next first step)."""
        self._weights = None

    def command_bounds(self, robot: Robot) -> LimitGuard:
        """The QP's bounds: the position limits over ``limit_horizon``, ``velocity_scale``
        of the velocity limits."""
        return LimitGuard(None, self.limit_horizon, self.velocity_scale).for_robot(robot)

    def weights(self, kin: Kinematics) -> tuple[float, float]:
        r"""The run's :math:`(w_{vs}, \epsilon)`: absolute ones as given, relative ones
        fixed at the first call from the scales of ``kin`` (the start).

        Raises:
            ResolverError: ``J`` is zero there (``epsilon_rel`` has no scale), the
                self-motion does not move the base there (``lam_rel`` has none), or the
                weights so found are not strictly convex to rounding.
        """
        if self._weights is None:
            s_J = tracking_scale(kin)
            epsilon = self.epsilon
            if epsilon is None:
                epsilon = self.epsilon_rel * self.w_track * s_J**2
                if not epsilon > 0.0:
                    raise ResolverError(
                        "qp: J is zero at the start, so epsilon_rel has no scale; give epsilon",
                        field="params",
                    )
            w_vs = self.w_vs
            if w_vs is None:  # no self-motion (n = m): nothing to weigh
                if kin.n > kin.m:
                    check_coupled(kin, self.robot, "qp", True, "w_vs")
                lam = self.lam_rel * coupling_scale(kin)
                if not lam > 0.0 and kin.n > kin.m:  # a self-motion that moves no base
                    raise ResolverError(
                        "qp: the start is at an algorithmic singularity (the self-motion "
                        "does not move the base), so lam_rel has no scale; give w_vs",
                        field="params",
                    )
                w_vs = epsilon / (lam * lam) if lam > 0.0 else 0.0
            if self.w_vs is None or self.epsilon is None:  # the Hessian's terms, scale-free
                s_H = float(np.linalg.norm(kin.H_bm, 2))
                _check_convex(max(self.w_track * s_J * s_J, w_vs * s_H * s_H), epsilon,
                              "max(w_t s_J^2, w_vs s_H^2) / epsilon at the start",
                              "the start is near an algorithmic singularity (the self-motion "
                              "barely moves the base): give w_vs, or raise lam_rel")  # fmt: skip
            else:
                _check_convex(max(self.w_track, w_vs), epsilon)
            self._weights = (w_vs, epsilon)
        return self._weights

    def params(self) -> dict:
        """The parameters as given, with the relative defaults where none was given."""
        out = {}
        for key, value in super().params().items():  # a subclass's own, or the QP's
            relative = {"w_vs": "lam_rel", "epsilon": "epsilon_rel"}.get(key)
            if relative is not None and value is None:
                out[relative] = getattr(self, relative)
            elif value is not None or key not in ("lam_rel", "epsilon_rel"):
                out.setdefault(key, value)
        return out

    def resolved(self) -> dict:
        """The weights given in relative form, as the run set them."""
        if self._weights is None:
            return {}
        given = {"w_vs": self.w_vs, "epsilon": self.epsilon}
        return {k: v for k, v in zip(given, self._weights) if given[k] is None}

    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint velocity bounds at ``q`` from velocity and position limits
        (:meth:`LimitGuard.bounds <trep_pin.limits.LimitGuard.bounds>`), within
        +-1e3 where a joint has no limit at all (quadprog takes finite bounds)."""
        lb, ub = self._guard.bounds(q)
        return np.clip(lb, -_NO_LIMIT, _NO_LIMIT), np.clip(ub, -_NO_LIMIT, _NO_LIMIT)

    def solve(self, kin: Kinematics, v_ref, ref) -> Resolution:
        J, H = kin.J, kin.H_bm
        w_vs, epsilon = self.weights(kin)
        w = self.gains.G_b @ kin.dxi  # the momentum target h*, [N s]
        if self.suppression == "added":
            w = w + H @ pinv_apply(J, v_ref)
        lb, ub = self.bounds(kin.q)
        P = w_vs * (H.T @ H) + epsilon * self._eye
        c = w_vs * (H.T @ w)
        fallback = 0.0
        if self.tracking == "hard":
            C = np.hstack((J.T, self._C))
            b = np.concatenate((v_ref, lb, -ub))
            try:
                dq = quadprog.solve_qp(P, c, C, b, J.shape[0])[0]
                return Resolution(np.clip(dq, lb, ub), {"qp_fallback": 0.0})
            except ValueError:
                fallback = 1.0
        P = P + self.w_track * (J.T @ J)
        c = c + self.w_track * (J.T @ v_ref)
        try:
            # within the bounds to the last bit (quadprog meets them to rounding)
            dq = np.clip(quadprog.solve_qp(P, c, self._C, np.concatenate((lb, -ub)), 0)[0], lb, ub)
        except ValueError:  # infeasible bounds cannot happen (lb <= ub); keep robust
            dq = np.clip(np.linalg.solve(P, c), lb, ub)
            fallback = 2.0
        return Resolution(dq, {"qp_fallback": fallback})


def _check_convex(
    weight: float,
    epsilon: float,
    what: str = "max(w_track, w_vs) / epsilon",
    hint: str = "raise epsilon",
) -> None:
    """Refuse a regulariser lost in the rounding of the weighted terms (``MAX_WEIGHT_RATIO``);
    relative weights are compared as the Hessian's terms (their scales included)."""
    if not weight / epsilon <= MAX_WEIGHT_RATIO:  # the Hessian would be singular to rounding
        raise ResolverError(
            f"qp: {what} must be <= {MAX_WEIGHT_RATIO:.0e} (else the "
            f"problem is not strictly convex to rounding), got {weight / epsilon:.3g}; {hint}",
            field="params",
        )
