r"""Joint limits as a resolver must respect them: velocity bounds and a guard.

Every resolver's command :math:`\dot q_r` passes the same :class:`LimitGuard`
in the control loop (``Experiment.limit_guard``), so resolvers are compared on
equal terms; a resolver can also call it itself.

**Bounds** (:meth:`LimitGuard.bounds`).  With the joint range
:math:`[q_{min}, q_{max}]`, the velocity limit :math:`\dot q_{max}` (scaled by
``velocity_scale``) and a horizon :math:`h`,

.. math:: l = \mathrm{clip}\Big(\frac{q_{min} - q}{h}, \pm\dot q_{max}\Big)
          \;\le\; \dot q \;\le\;
          u = \mathrm{clip}\Big(\frac{q_{max} - q}{h}, \pm\dot q_{max}\Big).

The model is an exponential approach: a joint driven at its bound moves by
:math:`\Delta t\,(q_{max} - q)/h` in a control period :math:`\Delta t`, so its
distance to the limit shrinks by the factor :math:`1 - \Delta t/h \in [0, 1)`
per period (:math:`e^{-t/h}` in continuous time).  For any :math:`\Delta t \le
h` the command integrated over the next period never passes the limit,
:math:`q + \Delta t\,\dot q \le q_{max}`, and the joint slows down before it
(its speed is at most its distance over :math:`h`).  Inside the range
:math:`l \le 0 \le u`; past a limit (a servo that lags its command) the bound
commands the way back, at no more than the velocity limit, so :math:`l \le u`
always.

**Guard** (:meth:`LimitGuard.enforce`).  A command within the bounds is
returned as it is (the same array).  Otherwise the guard solves, with strict
priorities and no weights to tune,

1. :math:`l \le \dot q \le u` (hard);
2. the task velocity :math:`v = J\dot q_r` of the command: :math:`J\dot q =
   J\dot q_0 + s\,(v - J\dot q_0)` with the largest :math:`s \in [0, 1]` for
   which that is possible within the bounds (:math:`s = 1`: the task
   velocity is kept exactly; :math:`s < 1`: its magnitude is scaled, its
   direction kept).  :math:`\dot q_0 = \mathrm{clip}(0, l, u)` is the
   *hold* command, zero inside the range (so :math:`J\dot q = s\,v`), and
   the slowest way back past a limit; :math:`s = 0` is always feasible;
3. the base momentum :math:`H_{bm}\dot q_r` of the command (the
   vibration-suppression part, eq. 7): the closest
   :math:`H_{bm}\dot q` in the base's own inertia metric,
   :math:`\|e\|^2_{H_b^{-1}} = e^T H_b^{-1} e`;
4. the smallest change :math:`\|\dot q - \dot q_r\|^2`.

The solve (:func:`~trep_pin.guard_solver.guard_command`: the largest task
scaling by the dual of its linear program, then one strictly convex QP in
the null space of :math:`J`) is documented in :mod:`trep_pin.guard_solver`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .exceptions import LimitError
from .guard_solver import guard_command
from .linalg import clip

if TYPE_CHECKING:
    from .kinematics import Kinematics
from .robot import Robot


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _frozen(a, n: int | None, what: str) -> np.ndarray:
    a = np.array(a, dtype=float).reshape(-1)
    if n is not None and a.shape != (n,):
        raise LimitError(what, f"expected {n} values, got {a.shape[0]}")
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class JointLimits:
    """The arm joints' limits, in the order of ``Robot.arm_joints`` (compared by identity).

    Attributes:
        lower: Lower position limits [rad or m], ``-inf`` where none.
        upper: Upper position limits [rad or m], ``inf`` where none.
        velocity: Velocity limits [rad/s or m/s], ``inf`` where none (the
            URDF gives 0 or nothing).
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray

    def __post_init__(self):
        lower = _frozen(self.lower, None, "lower")
        n = lower.shape[0]
        upper = _frozen(self.upper, n, "upper")
        velocity = _frozen(self.velocity, n, "velocity")
        if np.isnan(lower).any() or np.isnan(upper).any() or not (lower <= upper).all():
            raise LimitError("lower", f"expected lower <= upper, got {lower} and {upper}")
        if not (velocity > 0.0).all():
            raise LimitError("velocity", f"expected positive velocity limits, got {velocity}")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "velocity", velocity)

    @classmethod
    def from_robot(cls, robot: Robot) -> JointLimits:
        """``robot.q_min``, ``robot.q_max`` and ``robot.dq_max`` (0 read as no limit)."""
        v = np.asarray(robot.dq_max, dtype=float)
        return cls(robot.q_min, robot.q_max, np.where(v > 0.0, v, np.inf))

    @property
    def n(self) -> int:
        """Number of arm joints."""
        return self.lower.shape[0]

    def range_gradient(self, q: np.ndarray) -> np.ndarray:
        r"""Gradient of the joint-range cost :math:`w(q) = \frac{1}{2n}\sum_i
        \big(\frac{q_i - \bar q_i}{q_{max,i} - q_{min,i}}\big)^2` [1/rad or 1/m].

        :math:`\bar q` is the middle of the range; joints without a finite
        range contribute nothing.
        """
        span = self.upper - self.lower
        finite = np.isfinite(span) & (span > 0.0)
        mid = np.where(finite, 0.5 * (self.lower + self.upper), 0.0)
        span = np.where(finite, span, 1.0)
        return np.where(finite, (np.asarray(q, float) - mid) / (self.n * span * span), 0.0)


def null_space_avoidance(
    limits: JointLimits, q: np.ndarray, P: np.ndarray, gain: float
) -> np.ndarray:
    r"""Joint-range avoidance self-motion :math:`-\,\mathrm{gain}\; P\,\nabla w(q)`.

    The gradient of :meth:`JointLimits.range_gradient` projected into a null
    space (``P``, e.g. :func:`~trep_pin.resolvers.nullspace_projector` of
    :math:`J`), for a resolver that has null space to spare.  Not used by the
    built-in resolvers: on TREP-R (``k = n - m``) the vibration suppression
    takes the whole null space of :math:`J`.

    Args:
        limits: The joint limits.
        q: Joint positions [rad or m].
        P: Projector (n, n) onto the null space the motion may use.
        gain: Gain [rad^2/s or m^2/s] (:math:`w` is dimensionless times 1/rad^2).

    Returns:
        Joint velocities [rad/s or m/s], (n,).
    """
    return -float(gain) * (P @ limits.range_gradient(q))


#: Largest command the guard solves with as it is [rad/s or m/s]; beyond it, scaled to it
#: (its direction kept), so that ``J dq`` and the QP's squares stay finite.
HUGE_COMMAND = 1e100


def within_floats(dq: np.ndarray) -> np.ndarray:
    """``dq`` (one command, or one per row) with a largest entry beyond :data:`HUGE_COMMAND`
    scaled to it, its direction kept (1e300 rad/s overflowed ``J dq``: the guard sent 0);
    the same numbers otherwise (a factor of exactly 1)."""
    big = np.abs(dq).max(axis=-1, keepdims=True)
    return dq * (HUGE_COMMAND / np.maximum(big, HUGE_COMMAND))


class GuardedCommand(NamedTuple):
    """What :meth:`LimitGuard.enforce` returns.

    Attributes:
        dq: The command sent [rad/s or m/s], (n,): the resolver's own array
            when it was within the bounds.
        scale: Task scaling factor :math:`s \\in [0, 1]` (1: the task
            velocity kept).
        saturated: Joints the guard put at a bound, (n,) booleans.
        changed: Whether the command differs from the resolver's.
    """

    dq: np.ndarray
    scale: float
    saturated: np.ndarray
    changed: bool


@dataclass(frozen=True)
class LimitGuard:
    """Keeps a joint velocity command within the joint limits (module docstring).

    Attributes:
        limits: The joint limits; ``None`` until bound to a robot with
            :meth:`for_robot` (``Experiment`` does that).
        horizon: Horizon :math:`h` of the position limits [s], at least the
            control period; 0.05 s, as the ``qp`` resolver's ``limit_horizon``.
        velocity_scale: Fraction of the velocity limits the command may use,
            in (0, 1].
        margin: Distance kept from each position limit [rad or m]: the
            bounds approach :math:`q_{max} - margin` (:math:`q_{min} +
            margin`), so that the servo's lag (1e-7 rad on TREP-R) never
            takes a joint onto its end stop; 5e-4 (0.03 deg).  A range
            narrower than two margins is held at its middle.
    """

    limits: JointLimits | None = field(default=None, repr=False)
    horizon: float = 0.05
    velocity_scale: float = 1.0
    margin: float = 5e-4

    def __post_init__(self):
        h, c = self.horizon, self.velocity_scale
        if not (_is_number(h) and math.isfinite(h) and h > 0.0):
            raise LimitError("horizon", f"expected a positive time [s], got {h!r}")
        if not (_is_number(c) and 0.0 < c <= 1.0):
            raise LimitError("velocity_scale", f"expected a number in (0, 1], got {c!r}")
        m = self.margin
        if not (_is_number(m) and math.isfinite(m) and m >= 0.0):
            raise LimitError("margin", f"expected a distance >= 0 [rad or m], got {m!r}")
        object.__setattr__(self, "margin", float(m))
        if self.limits is not None and not isinstance(self.limits, JointLimits):
            raise LimitError("limits", f"expected JointLimits, got {self.limits!r}")
        object.__setattr__(self, "horizon", float(h))
        object.__setattr__(self, "velocity_scale", float(c))

    def for_robot(self, robot: Robot) -> LimitGuard:
        """The same guard with the limits of ``robot`` (:meth:`JointLimits.from_robot`)."""
        return dataclasses.replace(self, limits=JointLimits.from_robot(robot))

    @functools.cached_property
    def _arrays(self):
        lim = self.limits
        if lim is None:
            raise LimitError(
                "limits",
                "this guard has no joint limits; build it with "
                "LimitGuard(JointLimits.from_robot(robot)) or guard.for_robot(robot)",
            )
        v = lim.velocity * self.velocity_scale
        none = np.zeros(lim.n, dtype=bool)
        none.flags.writeable = False
        # the limits the bounds approach: a margin inside each (a narrow range: its middle)
        both = np.isfinite(lim.lower) & np.isfinite(lim.upper)
        mid = 0.5 * (np.where(both, lim.lower, 0.0) + np.where(both, lim.upper, 0.0))
        lower = np.minimum(lim.lower + self.margin, np.where(both, mid, np.inf))
        upper = np.maximum(lim.upper - self.margin, np.where(both, mid, -np.inf))
        return lower, upper, -v, v, 1.0 / self.horizon, none

    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint velocity bounds ``(l, u)`` at ``q`` [rad/s or m/s] (module docstring).

        ``l <= u`` always; ``l <= 0 <= u`` inside the joint range.  Infinite
        where a joint has neither a position nor a velocity limit.
        """
        lower, upper, neg_v, v, inv_h, _ = self._arrays
        return clip((lower - q) * inv_h, neg_v, v), clip((upper - q) * inv_h, neg_v, v)

    def enforce(self, kin: Kinematics, dq: np.ndarray) -> GuardedCommand:
        """The command within the bounds at ``kin.q``, by the priorities of the module docstring.

        Args:
            kin: Kinematics at the measured configuration (``q``, ``J``,
                ``H_bm``, ``H_b`` are used).
            dq: The resolver's command [rad/s or m/s], (n,).

        A command that is not finite is returned unchanged: it is no command,
        and the control loop stops on it.
        """
        lb, ub = self.bounds(kin.q)
        n = lb.shape[0]
        if np.count_nonzero((dq >= lb) & (dq <= ub)) == n or not np.isfinite(dq).all():
            return GuardedCommand(dq, 1.0, self._arrays[-1], False)
        x, s, saturated = guard_command(kin.J, kin.H_bm, kin.H_b, within_floats(dq), lb, ub)
        return GuardedCommand(x, s, saturated, True)

    def __repr__(self) -> str:
        return (
            f"LimitGuard(horizon={self.horizon!r}, velocity_scale={self.velocity_scale!r}, "
            f"margin={self.margin!r})"
        )
