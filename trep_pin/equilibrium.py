r"""Static equilibrium of the compliant base under gravity.

Gravity (Pinocchio's ``model.gravity``, by default :math:`-9.81` m/s² along
world z) acts on the arm and on the base.  The base spring is about its
*unloaded* rest :math:`\xi = 0`, :math:`\tau_b = -K_b\xi - D_b\dot\xi`
(:class:`~trep_pin.simulation.Simulator`), so with the arm held still at
``q`` the base settles where the spring carries the load,

.. math:: r(\xi) = K_b\,\xi + g_b(\xi, q) = 0,

:math:`g_b` the base rows of the generalized gravity :math:`g(x)` of
:math:`M\ddot x + C\dot x + g = \tau` (``pin.computeGeneralizedGravity``).
:func:`static_equilibrium` solves it by Newton's method with the exact
Jacobian :math:`K_b + \partial g_b/\partial\xi`
(``pin.computeGeneralizedGravityDerivatives``); for a point mass ``m`` on a
vertical prismatic base of stiffness ``k`` it gives
:math:`\xi_{eq} = -m g/k`.

The controller's deflection is measured from this equilibrium,
:math:`\Delta\xi = \xi - \xi_{eq}(q)`: vibration is about the loaded rest,
not about the unloaded one.  :class:`EquilibriumTracker` follows
:math:`\xi_{eq}(q)` while the arm moves (quasi-static: one Newton step per
control step, warm-started from the previous value; the equilibrium moves
slowly compared with the control rate, so one step keeps it at Newton's
quadratic accuracy), or keeps the start value.

:func:`gravity_load` tells, once per model, whether gravity does any work on
the base and on the arm coordinates; where it does none (TREP-R: base along
x, arm joints about z, gravity along -z) the equilibrium is
:math:`\xi_{eq} = 0` for every ``q`` and nothing is computed per step.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from .exceptions import ModelError, SimulationError

if TYPE_CHECKING:
    from .robot import Robot

#: Equilibrium modes of :class:`EquilibriumTracker`.
EQUILIBRIUM_MODES = ("track", "start")


class GravityLoad(NamedTuple):
    """Where gravity does work (see :func:`gravity_load`).

    Attributes:
        base: Gravity loads some base coordinate somewhere in the workspace.
        arm: Gravity loads some arm joint somewhere in the workspace.
    """

    base: bool
    arm: bool


class Equilibrium(NamedTuple):
    r"""A static equilibrium of the base with the arm held at ``q``.

    Attributes:
        xi: :math:`\xi_{eq}` [m or rad], shape (k,).
        residual: :math:`\|K_b\xi_{eq} + g_b\|` [N or N m].
        iterations: Newton iterations taken.
    """

    xi: np.ndarray
    residual: float
    iterations: int


def gravity_load(robot: Robot, samples: int = 8, seed: int = 0) -> GravityLoad:
    r"""Whether gravity does work on the base and on the arm coordinates.

    :math:`g(x)` is a trigonometric polynomial in the revolute coordinates
    and a polynomial in the prismatic ones; it is evaluated at ``samples``
    configurations drawn (deterministically) within the joint limits (±π
    and ±0.1 m where a limit is missing or the lower is not below the upper), and a coordinate counts as loaded
    when its generalized gravity exceeds :math:`10^{-9}\,m_{tot}\,|g|`
    [N or N m] at one of them.  A nonzero polynomial vanishing at every
    random sample is a probability-zero event, so this detects, once, that
    the equilibrium is identically zero (or that the servos need no
    gravity feed-forward).
    """
    model = robot.model
    g0 = float(np.linalg.norm(model.gravity.linear))
    if g0 == 0.0 or robot.total_mass == 0.0:
        return GravityLoad(False, False)
    data = model.createData()
    rng = np.random.default_rng(seed)
    lo, hi = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    prismatic = np.zeros(model.nq, dtype=bool)
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        prismatic[j.idx_q] = "P" in j.shortname()
    wide = np.where(prismatic, 0.1, math.pi)
    given = np.isfinite(lo) & np.isfinite(hi) & (lo < hi)  # both limits, a range between
    lo, hi = np.where(given, lo, -wide), np.where(given, hi, wide)
    tol = 1e-9 * robot.total_mass * g0
    loaded = np.zeros(model.nv, dtype=bool)
    for _ in range(samples):
        g = pin.computeGeneralizedGravity(model, data, rng.uniform(lo, hi))
        loaded |= np.abs(g) > tol
    return GravityLoad(bool(loaded[robot.base_v].any()), bool(loaded[robot.arm_v].any()))


def static_equilibrium(
    robot: Robot,
    q,
    xi_start=None,
    tol: float = 1e-10,
    max_iter: int = 30,
) -> Equilibrium:
    r"""Solve :math:`K_b\xi + g_b(\xi, q) = 0` by Newton's method.

    Args:
        robot: The robot (its :math:`K_b` and ``model.gravity`` are used).
        q: Arm configuration held [rad or m], shape (n,).
        xi_start: First iterate (default: the unloaded rest, 0).
        tol: Residual at which to stop [N or N m].
        max_iter: Most Newton iterations.

    Raises:
        ModelError: No equilibrium found: the base is too soft for its load
            (:math:`K_b + \partial g_b/\partial\xi` singular, or no
            convergence).
    """
    q = robot.check_arm(q)
    model, data = robot.model, robot.model.createData()
    bv = robot.base_v
    xi = np.zeros(robot.k) if xi_start is None else np.array(xi_start, dtype=float)
    x = robot.full_q(xi, q)
    for it in range(max_iter + 1):
        x[robot.base_q] = xi
        r = robot.K_b @ xi + pin.computeGeneralizedGravity(model, data, x)[bv]
        res = float(np.linalg.norm(r))
        if res <= tol:
            return Equilibrium(xi, res, it)
        if it == max_iter or not math.isfinite(res):
            break
        dg = pin.computeGeneralizedGravityDerivatives(model, data, x)
        try:
            xi = xi - np.linalg.solve(robot.K_b + dg[np.ix_(bv, bv)], r)
        except np.linalg.LinAlgError:
            break
    raise ModelError(
        f"{robot.source}: no static equilibrium of the base under gravity at "
        f"q = {np.round(q, 4).tolist()} (residual {res:.3g} after {it} Newton iterations); "
        "the base stiffness is too low for its load"
    )


def equilibrium_stiffness(robot: Robot, xi, q) -> np.ndarray:
    r"""The base's stiffness about a static equilibrium with the arm held at ``q``:
    :math:`K_b + \partial g_b/\partial\xi` at :math:`(\xi, q)`, the spring's and
    gravity's (the Hessian of the potential energy in :math:`\xi`, symmetric).  The
    equilibrium is stable where it is positive definite; where gravity tips the base
    over its spring (an arm standing on a soft pedestal) it is not."""
    model, data = robot.model, robot.model.createData()
    x = robot.full_q(np.asarray(xi, dtype=float), robot.check_arm(q))
    dg = pin.computeGeneralizedGravityDerivatives(model, data, x)
    K = robot.K_b + dg[np.ix_(robot.base_v, robot.base_v)]
    return 0.5 * (K + K.T)


class EquilibriumTracker:
    r""":math:`\xi_{eq}(q)` during a run, for the controller's :math:`\Delta\xi`.

    Args:
        robot: The robot.
        mode: ``"track"``: quasi-static :math:`\xi_{eq}(q)`, one Newton
            step per :meth:`update`, warm-started from the previous value;
            ``"start"``: the equilibrium at the start configuration, kept.
        load: Precomputed :func:`gravity_load` (computed here if ``None``).

    Where gravity does no work on the base (``load.base`` false) the
    equilibrium is 0 and :meth:`update` costs nothing but the call.
    """

    def __init__(self, robot: Robot, mode: str = "track", load: GravityLoad | None = None):
        if mode not in EQUILIBRIUM_MODES:
            raise SimulationError(
                f"equilibrium: expected one of {list(EQUILIBRIUM_MODES)}, got {mode!r}"
            )
        self.robot = robot
        self.mode = mode
        self.load = gravity_load(robot) if load is None else load
        self.tracking = mode == "track" and self.load.base
        self._data = robot.model.createData()
        self._x = np.zeros(robot.model.nq)
        self._bb = np.ix_(robot.base_v, robot.base_v)
        self.xi = np.zeros(robot.k)

    def __repr__(self) -> str:
        return f"EquilibriumTracker(mode={self.mode!r}, tracking={self.tracking})"

    def start(self, q) -> np.ndarray:
        """Solve the equilibrium at ``q`` in full; the value :meth:`update` starts from."""
        if self.load.base:
            self.xi = static_equilibrium(self.robot, q).xi
        else:
            self.xi = np.zeros(self.robot.k)
        return self.xi

    def update(self, q: np.ndarray) -> np.ndarray:
        """One Newton step from the previous value at the new ``q`` (when tracking)."""
        if not self.tracking:
            return self.xi
        r, model, data, x = self.robot, self.robot.model, self._data, self._x
        x[r.base_q] = self.xi
        x[r.arm_q] = q
        res = r.K_b @ self.xi + pin.computeGeneralizedGravity(model, data, x)[r.base_v]
        dg = pin.computeGeneralizedGravityDerivatives(model, data, x)[self._bb]
        if r.k == 1:  # scalar Newton step (the common case; no LAPACK call)
            self.xi = self.xi - res / (r.K_b[0, 0] + dg[0, 0])
        else:
            self.xi = self.xi - np.linalg.solve(r.K_b + dg, res)
        return self.xi
