r"""Quadratic-program resolver (quadprog).

.. math::
    \min_{\dot q}\; w_t \|J\dot q - v_{ref}\|^2
        + w_{vs} \|H_{bm}\dot q - G_b\Delta\xi\|^2 + \epsilon \|\dot q\|^2

subject to the joint velocity limits :math:`|\dot q| \le \dot q_{max}` and to
the joint position limits, enforced over a horizon :math:`h`:
:math:`(q_{min} - q)/h \le \dot q \le (q_{max} - q)/h` -- the bounds of
:meth:`trep_pin.limits.LimitGuard.bounds`, which the control loop's guard
applies to every resolver (with the same horizon by default, the QP's
command passes it unchanged).

End-tip tracking and the vibration-suppression constraint (7) are weighted
objectives; with ``tracking="hard"`` tracking becomes an equality constraint
(priority), and the resolver falls back to the weighted form in a step where
that is infeasible.  The regulariser :math:`\epsilon` keeps the problem
strictly convex, which also makes it well-behaved at algorithmic
singularities (a damped least-squares solution).

Any ``n``, ``m``, ``k``: with ``k > n - m`` the vibration term can be met
only in part without giving up tracking, and with ``n <= m`` only by giving
it up; :meth:`QP.setup` warns in both cases (the weights decide the trade).

Units: :math:`w_t` [s^2/m^2], :math:`w_{vs}` [1/(N s)^2], :math:`\epsilon`
[s^2/rad^2]; only their ratios matter.
"""

from __future__ import annotations

import numpy as np
import quadprog

from ..exceptions import ResolverError
from ..kinematics import Kinematics
from ..limits import LimitGuard
from ..robot import Robot
from .base import Gains, Resolution, Resolver, check_redundancy
from .registry import register_resolver

_NO_LIMIT = 1e3  # [rad/s or m/s] the bound of a joint without any limit
#: Largest weight over regulariser: beyond it epsilon is lost in the rounding of the
#: weighted terms (double precision: 2.2e-16 of terms of order 1), and the Hessian can
#: be singular to rounding.
MAX_WEIGHT_RATIO = 1.0e15


@register_resolver("qp")
class QP(Resolver):
    """Weighted tracking + vibration suppression under joint limits.

    Args:
        w_track: Weight of end-tip tracking.
        w_vs: Weight of the vibration-suppression constraint.
        epsilon: Joint-velocity regularisation (> 0).
        tracking: ``"soft"`` (weighted) or ``"hard"`` (equality, priority).
        limit_horizon: Horizon ``h`` of the position limits [s].
        velocity_scale: Fraction of the URDF velocity limits the QP may use.
    """

    def __init__(
        self,
        w_track: float = 1.0,
        w_vs: float = 1.0,
        epsilon: float = 1.0e-6,
        tracking: str = "soft",
        limit_horizon: float = 0.05,
        velocity_scale: float = 1.0,
    ):
        if tracking not in ("soft", "hard"):
            raise ResolverError(f"qp: tracking must be 'soft' or 'hard', got {tracking!r}")
        for key, val in (("w_track", w_track), ("w_vs", w_vs)):
            if not val >= 0.0:
                raise ResolverError(f"qp: {key} must be >= 0, got {val}")
        if not epsilon > 0.0:
            raise ResolverError(f"qp: epsilon must be > 0 (strict convexity), got {epsilon}")
        ratio = max(w_track, w_vs) / epsilon
        if not ratio <= MAX_WEIGHT_RATIO:  # the Hessian would be singular to rounding
            raise ResolverError(
                f"qp: max(w_track, w_vs) / epsilon must be <= {MAX_WEIGHT_RATIO:.0e} (else the "
                f"problem is not strictly convex to rounding), got {ratio:.3g}; raise epsilon"
            )
        if not limit_horizon > 0.0:
            raise ResolverError(f"qp: limit_horizon must be > 0 s, got {limit_horizon}")
        if not 0.0 < velocity_scale <= 1.0:
            raise ResolverError(f"qp: velocity_scale must be in (0, 1], got {velocity_scale}")
        self.w_track = float(w_track)
        self.w_vs = float(w_vs)
        self.epsilon = float(epsilon)
        self.tracking = tracking
        self.limit_horizon = float(limit_horizon)
        self.velocity_scale = float(velocity_scale)

    def setup(self, robot: Robot, control_period: float, gains: Gains) -> None:
        """Cache the limits; warn if ``n <= m`` or ``k > n - m`` (suppression traded or partial)."""
        super().setup(robot, control_period, gains)
        if self.w_vs > 0.0:
            check_redundancy(robot, "qp", required=False)
        n = robot.n
        self._guard = LimitGuard(None, self.limit_horizon, self.velocity_scale).for_robot(robot)
        self._C = np.hstack((np.eye(n), -np.eye(n)))
        self._reg = self.epsilon * np.eye(n)

    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint velocity bounds at ``q`` from velocity and position limits
        (:meth:`LimitGuard.bounds <trep_pin.limits.LimitGuard.bounds>`), within
        +-1e3 where a joint has no limit at all (quadprog takes finite bounds)."""
        lb, ub = self._guard.bounds(q)
        return np.clip(lb, -_NO_LIMIT, _NO_LIMIT), np.clip(ub, -_NO_LIMIT, _NO_LIMIT)

    def solve(self, kin: Kinematics, v_ref, ref) -> Resolution:
        J, H = kin.J, kin.H_bm
        w = self.gains.G_b @ kin.dxi
        lb, ub = self.bounds(kin.q)
        P = self.w_vs * (H.T @ H) + self._reg
        c = self.w_vs * (H.T @ w)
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
