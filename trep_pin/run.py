r"""The control loop: reference, feedback (23), resolver, simulation, record.

One control step at :math:`t_i = i\,\Delta t`:

1. measure :math:`\xi`, :math:`q` and update the kinematics (the controller
   sees the deflection with the :class:`SensorNoise`, if any),
2. :math:`v_{ref} = v_d + K e`, :math:`e = p_d - p` (eq. 23, :math:`p`
   with the base deflected); on orientation axes :math:`e` is the
   world-frame rotation error :math:`\log_3(R_d R^T)` and :math:`v_d` the
   angular velocity :math:`\omega_d` in world axes
   (:meth:`~trep_pin.robot.Task.error`),
3. :math:`\dot q_{cmd}` from the resolver, kept within the joint limits by
   the experiment's :class:`~trep_pin.limits.LimitGuard` (if any), the same
   for every resolver,
4. record the row, then integrate the dynamics over :math:`\Delta t`.

Under gravity the deflection fed to the resolver is measured from the static
equilibrium, :math:`\Delta\xi = \xi - \xi_{eq}(q)`
(:mod:`trep_pin.equilibrium`): by default :math:`\xi_{eq}` tracks the arm
quasi-statically (``Experiment.equilibrium = "track"``: one warm-started
Newton step per control step, before step 1), or stays at the start
configuration's (``"start"``).  Where gravity does no work on the base
(TREP-R) :math:`\xi_{eq} = 0` and nothing is computed per step.  The run
starts from the equilibrium at ``q0`` with zero velocities unless the
experiment gives ``xi0`` (absolute base coordinates, from the unloaded rest)
or ``xi_offset`` (a perturbation added to the equilibrium).

A run stops early when it diverges (non-finite state or command, base
deflection or joint velocity beyond the :class:`Limits`) or is interrupted
(Ctrl-C); the :class:`Trajectory` then holds what was recorded up to there
and says why it stopped.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .equilibrium import EQUILIBRIUM_MODES, EquilibriumTracker, static_equilibrium
from .exceptions import DimensionError, SimulationError
from .limits import LimitGuard
from .paths import Path
from .resolvers.resolver import Resolver
from .robot import ORIENTATION_AXES, TASK_AXES, Robot
from .simulation import Simulator
from .validity import ValidityCriteria, status_of


@dataclass(frozen=True)
class Limits:
    """When a run counts as diverged.

    Attributes:
        max_deflection: Largest physical base deflection :math:`|\\xi|`, from
            the spring's unloaded rest (the beam's range) [m or rad].
        max_velocity_factor: Largest joint velocity, as a multiple of the
            URDF velocity limit [-].
    """

    max_deflection: float = 0.05
    max_velocity_factor: float = 3.0


@dataclass(frozen=True)
class SensorNoise:
    r"""Gaussian noise on the measured base deflection.

    Each control step the controller measures
    :math:`\Delta\xi_{meas} = \Delta\xi + w`, :math:`w \sim N(0,
    \sigma^2 I_k)` drawn from ``numpy.random.default_rng(seed)``, so a run
    stays deterministic.  The resolver gets :math:`\Delta\xi_{meas}`, and
    the tip position fed back in eq. (23), which includes the deflection,
    becomes :math:`p + J_{base}\, w` (exact for a prismatic base, first
    order for a revolute one).  The trajectory records the true state.

    Attributes:
        deflection: Standard deviation :math:`\sigma` [m or rad]; 0: no noise.
        seed: Seed of the noise generator.
    """

    deflection: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if not (self.deflection >= 0.0 and math.isfinite(self.deflection)):
            raise SimulationError(
                f"sensor noise: expected a standard deviation >= 0, got {self.deflection}"
            )


@dataclass
class Experiment:
    """Everything one run needs.

    Attributes:
        robot: Robot model, base and task.
        path: Reference path (task coordinates).
        resolver: Redundancy resolver.
        K: Feedback gain of eq. (23) [1/s], (m, m).
        G_b: Vibration suppression gain of eq. (7) [N s/m], (k, k).
        q0: Initial arm configuration [rad].
        duration: Length of the run [s].
        simulator: The physics (control period, sub-steps, servo).
        xi0: Initial base coordinates, absolute (from the spring's unloaded
            rest) [m or rad]; default: the static equilibrium at ``q0`` plus
            ``xi_offset``.
        dxi0: Initial base velocity (default: zero).
        limits: Divergence thresholds.
        name: Name of the run (used for records).
        start_tolerance: Largest gap between the path's start and the tip [m].
        sensor_noise: Noise on the measured deflection (default: none).
        xi_offset: Initial perturbation from the static equilibrium
            [m or rad] (default: none; not with ``xi0``).
        equilibrium: ``"track"`` (the equilibrium ``xi_eq(q)`` follows the arm,
            quasi-static) or ``"start"`` (the equilibrium at ``q0``, kept);
            see :mod:`trep_pin.equilibrium`.
        validity: The thresholds of the run's warnings (:mod:`trep_pin.validity`).
        limit_guard: Keeps every resolver's command within the joint limits
            (:class:`~trep_pin.limits.LimitGuard`; one without limits gets the
            robot's); default: on, with the robot's limits; ``None``: off.
            Its horizon must be at least the control period.
        xi_eq: The static equilibrium at ``q0`` (computed, not an argument).
    """

    robot: Robot
    path: Path
    resolver: Resolver
    K: np.ndarray
    G_b: np.ndarray
    q0: np.ndarray
    duration: float
    simulator: Simulator
    xi0: np.ndarray | None = None
    dxi0: np.ndarray | None = None
    limits: Limits = field(default_factory=Limits)
    name: str = "run"
    start_tolerance: float = 1e-3
    sensor_noise: SensorNoise = field(default_factory=SensorNoise)
    xi_offset: np.ndarray | None = None
    equilibrium: str = "track"
    validity: ValidityCriteria = field(default_factory=ValidityCriteria)
    limit_guard: LimitGuard | None = field(default_factory=LimitGuard)
    xi_eq: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        r = self.robot
        self.q0 = r.check_arm(self.q0, "initial q")
        self.K = _square(self.K, r.m, "gains K")
        self.G_b = _square(self.G_b, r.k, "gains g_b")
        if self.equilibrium not in EQUILIBRIUM_MODES:
            raise SimulationError(
                f"equilibrium: expected one of {list(EQUILIBRIUM_MODES)}, got {self.equilibrium!r}"
            )
        if self.xi0 is not None and self.xi_offset is not None:
            raise SimulationError("initial xi: give xi0 (absolute) or xi_offset, not both")
        if self.limit_guard is not None:
            self.limit_guard = _bound_guard(self.limit_guard, r, self.simulator.control_period)
        self.xi_eq = static_equilibrium(r, self.q0).xi
        offset = np.zeros(r.k) if self.xi_offset is None else np.asarray(self.xi_offset, float)
        self.xi_offset = offset.reshape(-1)
        if self.xi0 is None and self.xi_offset.shape[0] == r.k:
            self.xi0 = self.xi_eq + self.xi_offset
        self.xi0 = np.asarray(self.xi_eq if self.xi0 is None else self.xi0, float).reshape(-1)
        self.dxi0 = np.zeros(r.k) if self.dxi0 is None else np.asarray(self.dxi0, float).reshape(-1)
        for what, a in (
            ("initial xi", self.xi0),
            ("initial xi_offset", self.xi_offset),
            ("initial dxi", self.dxi0),
        ):
            if a.shape[0] != r.k:
                raise DimensionError(
                    f"{what}: expected {r.k} values for base joints {list(r.base_joints)}, "
                    f"got {a.shape[0]}"
                )
        if not self.duration > 0.0:
            raise SimulationError(f"duration: expected > 0 s, got {self.duration}")
        bad = [
            f"{j} = {math.degrees(v):.2f} deg not in [{math.degrees(lo):.2f}, {math.degrees(hi):.2f}]"
            for j, v, lo, hi in zip(r.arm_joints, self.q0, r.q_min, r.q_max)
            if not lo <= v <= hi
        ]
        if bad:
            raise SimulationError(
                "unreachable start: initial q outside joint limits: " + "; ".join(bad)
            )
        p0 = r.tip_position(self.xi0, self.q0)
        pd0, _ = self.path.sample(0.0)
        if pd0.shape[0] != r.m:
            raise DimensionError(
                f"path: has {pd0.shape[0]} coordinates, the task has {r.m} ({list(r.task.axes)})"
            )
        gap = float(np.linalg.norm(pd0 - p0))
        if gap > self.start_tolerance:
            raise SimulationError(
                f"unreachable start: the path starts at {pd0.round(4).tolist()} m but the end "
                f"tip starts at {p0.round(4).tolist()} m ({gap * 1e3:.1f} mm apart, tolerance "
                f"{self.start_tolerance * 1e3:.1f} mm); move the path or the initial q"
            )

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.simulator.control_period))


def _bound_guard(guard: LimitGuard, robot: Robot, dt: float) -> LimitGuard:
    """The guard with the robot's limits (unless it has its own), checked against the robot."""
    if not isinstance(guard, LimitGuard):
        raise SimulationError(f"limit_guard: expected a LimitGuard or None, got {guard!r}")
    if guard.limits is None:
        guard = guard.for_robot(robot)
    if guard.limits.n != robot.n:
        raise DimensionError(
            f"limit_guard: limits for {guard.limits.n} joints, the arm has {robot.n}"
        )
    if guard.horizon < dt:
        raise SimulationError(
            f"limit_guard: horizon {guard.horizon} s is shorter than the control period {dt} s; "
            "the position bounds keep a joint within its range only for horizon >= period"
        )
    return guard


def _square(value, n: int, what: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return np.eye(n) * float(a)
    if a.ndim == 1 and a.shape[0] == n:
        return np.diag(a)
    if a.shape == (n, n):
        return a
    raise DimensionError(
        f"{what}: expected a scalar, {n} diagonal values or a {n}x{n} matrix, got shape {a.shape}"
    )


@dataclass
class Trajectory:
    r"""Recorded run: one row per control step (state at the start of the step).

    Array attributes have ``count`` rows once the run ended.  ``p`` and
    ``pd`` are task coordinates (positions [m]; on orientation axes the
    components of :math:`\log_3 R` and :math:`\log_3 R_d` [rad]), ``e`` the
    true task error of :meth:`~trep_pin.robot.Task.error` (no sensor noise;
    the rotation-error components on orientation axes).  ``det_JJt``,
    ``det_Jvs`` and ``as_measure`` are those of :class:`~trep_pin.robot.Kinematics`
    (``as_measure``: the algorithmic-singularity measure, any ``n``, ``m``, ``k``).
    ``dq_cmd`` is the command sent (after the limit guard), ``dq_res`` the
    resolver's own command (before it; the same where the guard is off or
    did not act), ``limited`` (count,
    n) whether the guard changed it, per joint; the guard's task scaling
    factor is the diagnostic ``limit_scale``.
    """

    robot: Robot
    t: np.ndarray
    xi: np.ndarray
    dxi_rate: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    dq_cmd: np.ndarray
    tau: np.ndarray
    p: np.ndarray
    pd: np.ndarray
    det_JJt: np.ndarray
    det_Jvs: np.ndarray
    as_measure: np.ndarray
    diagnostics: dict[str, np.ndarray]
    e: np.ndarray | None = None
    count: int = 0
    completed: bool = False
    diverged: bool = False
    interrupted: bool = False
    failed: bool = False
    reason: str = ""
    wall_time_s: float = 0.0
    xi_eq: np.ndarray | None = None  # the equilibrium Δξ was measured from, per row
    #: per step and arm joint: the servo torque was at its effort limit / the joint touched
    #: its end stop during the step's control period
    torque_saturated: np.ndarray | None = None
    in_contact: np.ndarray | None = None

    @property
    def status(self) -> str:
        """``completed``, ``diverged``, ``interrupted`` or ``failed`` (:mod:`trep_pin.validity`)."""
        return status_of(self)

    limited: np.ndarray | None = None  # (count, n): the limit guard changed the command
    dq_res: np.ndarray | None = None  # (count, n): the resolver's own command

    @classmethod
    def allocate(cls, robot: Robot, steps: int) -> Trajectory:
        n, m, k = robot.n, robot.m, robot.k

        def z(*shape):
            return np.full((steps, *shape), np.nan)

        return cls(
            robot,
            t=np.full(steps, np.nan),
            xi=z(k),
            dxi_rate=z(k),
            q=z(n),
            dq=z(n),
            dq_cmd=z(n),
            tau=z(n),
            p=z(m),
            pd=z(m),
            det_JJt=np.full(steps, np.nan),
            det_Jvs=np.full(steps, np.nan),
            as_measure=np.full(steps, np.nan),
            diagnostics={},
            e=z(m),
            xi_eq=z(k),
            dq_res=z(n),
            torque_saturated=np.zeros((steps, n), dtype=bool),
            in_contact=np.zeros((steps, n), dtype=bool),
            limited=np.zeros((steps, n), dtype=bool),
        )

    def trim(self) -> Trajectory:
        """Drop the rows that were never reached."""
        c = self.count
        if self.dq_res is None:  # a trajectory built without it: the command sent
            self.dq_res = self.dq_cmd
        for name in (
            "t",
            "xi",
            "dxi_rate",
            "q",
            "dq",
            "dq_cmd",
            "dq_res",
            "tau",
            "p",
            "pd",
            "det_JJt",
            "det_Jvs",
            "as_measure",
            "e",
            "xi_eq",
            "torque_saturated",
            "in_contact",
            "limited",
        ):
            value = getattr(self, name)
            if value is not None:  # the optional per-step flags of a hand-built trajectory
                setattr(self, name, value[:c])
        self.diagnostics = {k: v[:c] for k, v in self.diagnostics.items()}
        return self

    @property
    def dxi(self) -> np.ndarray:
        """Base deflection from the static equilibrium of each row (see ``xi_eq``)."""
        return self.xi - (self.robot.xi_eq if self.xi_eq is None else self.xi_eq)

    @property
    def e_track(self) -> np.ndarray:
        """Position tracking error norm :math:`\\|p_d - p\\|` over the position axes [m]."""
        task = self.robot.task
        if not task.orientation_axes:
            return np.linalg.norm(self.pd - self.p, axis=1)
        return np.linalg.norm(self.e[:, task.position_index], axis=1)

    @property
    def e_rot(self) -> np.ndarray:
        """Orientation error norm over the orientation axes [rad] (0 without them)."""
        return np.linalg.norm(self.e[:, self.robot.task.orientation_index], axis=1)


def simulate(
    exp: Experiment,
    progress: Callable[[int, int], None] | None = None,
    progress_every: int = 100,
) -> Trajectory:
    """Run an experiment; never raises on divergence or Ctrl-C (see Trajectory).

    Any other exception (a resolver's bug, a wrong command shape) is raised
    with the trajectory recorded so far attached as ``exc.trajectory``
    (``failed`` set, ``reason`` saying what happened).

    The trajectory has one row per control step plus a last row with the
    final state (its command is nan).

    Args:
        exp: The experiment.
        progress: Called as ``progress(step, steps)`` every ``progress_every``
            steps.
    """
    robot, sim, resolver, path = exp.robot, exp.simulator, exp.resolver, exp.path
    guard = exp.limit_guard
    resolver.setup(robot, sim.control_period)
    sim.reset(exp.xi0, exp.q0, exp.dxi0)
    eq = EquilibriumTracker(robot, exp.equilibrium, sim.gravity)
    eq.xi = exp.xi_eq.copy()
    robot.xi_eq = eq.xi  # Δξ of kinematics() is measured from here
    steps = exp.steps
    tr = Trajectory.allocate(robot, steps + 1)
    if guard is not None:  # the guard's task scaling factor, a diagnostic
        scale_col = tr.diagnostics["limit_scale"] = np.full(steps + 1, np.nan)
    dt = sim.control_period
    K, G_b = exp.K, exp.G_b
    tracking = eq.tracking
    max_dxi = exp.limits.max_deflection
    max_dq = exp.limits.max_velocity_factor * np.where(robot.dq_max > 0, robot.dq_max, np.inf)
    nan_cmd = np.full(robot.n, np.nan)
    noise_std = exp.sensor_noise.deflection
    noise = np.random.default_rng(exp.sensor_noise.seed) if noise_std > 0.0 else None
    task = robot.task
    oriented = bool(task.orientation_axes)
    if oriented and path.reference(0.0)[2] is None:
        raise DimensionError(
            f"path: the task has orientation axes {list(task.orientation_axes)}; expected a "
            f"path with an orientation reference (trep_pin.paths.TaskPath), got {path!r}"
        )
    oi = task.orientation_index
    error = _error_function(task)
    references = _references(path, oriented, dt, steps)
    shape, n, k = (robot.n,), robot.n, robot.k
    max_dxi_k = np.full(k, max_dxi)  # compared as arrays: no scalar conversion per step
    wall0 = time.perf_counter()
    i = 0
    try:
        for i in range(steps):
            t = i * dt
            if tracking:
                robot.xi_eq = eq.update(sim.q)
            kin = robot.kinematics(sim.xi, sim.q)
            meas = kin  # what the controller measures
            if noise is not None:
                w = noise.normal(0.0, noise_std, robot.k)
                dp = kin.J_base @ w
                meas = kin._replace(xi=kin.xi + w, dxi=kin.dxi + w, p=kin.p + dp)
                if oriented:  # first order, rotation about the task's orientation axes
                    dw = np.zeros(3)
                    dw[[ORIENTATION_AXES.index(a) for a in task.orientation_axes]] = dp[oi]
                    meas = meas._replace(R=pin.exp3(dw) @ kin.R)
            if oriented:
                pd, vd, R_d = next(references)
                e = error(pd, meas.p, R_d, meas.R)
                e_true = e if meas is kin else error(pd, kin.p, R_d, kin.R)
            else:
                pd, vd = next(references)
                e = pd - meas.p
                e_true = e if meas is kin else pd - kin.p
            v_ref = vd + K @ e
            res = resolver.solve(meas, v_ref, meas.dxi, G_b)
            dq_cmd = np.asarray(res.dq, dtype=float)
            if dq_cmd.shape != shape:
                raise DimensionError(
                    f"resolver {resolver!r} returned a command of shape {dq_cmd.shape}, "
                    f"expected ({robot.n},)"
                )
            tr.dq_res[i] = dq_cmd
            finite = np.count_nonzero(np.isfinite(dq_cmd)) == n
            if guard is not None and finite:  # the same joint limits for every resolver
                g = guard.enforce(meas, dq_cmd)
                if g.changed:
                    tr.limited[i] = g.dq != dq_cmd
                    dq_cmd = g.dq
                scale_col[i] = g.scale
            _record(tr, i, t, sim, kin, pd, dq_cmd, e_true)
            for key, val in res.diagnostics.items():
                col = tr.diagnostics.get(key)
                if col is None:
                    col = tr.diagnostics[key] = np.full(steps + 1, np.nan)
                col[i] = val
            if not finite:
                tr.diverged, tr.reason = (
                    True,
                    f"resolver returned a non-finite command at t = {t:.3f} s",
                )
                break
            # the servo's M_ii: the arm block of the mass matrix kinematics() just computed
            # at this very state
            sim.step(dq_cmd, kin.H_m.diagonal())
            tr.torque_saturated[i] = sim.saturated
            tr.in_contact[i] = sim.in_contact
            if progress is not None and (i + 1) % progress_every == 0:
                progress(i + 1, steps)
            # one cheap test per step (nan fails it too); the reason only when it fails
            # (the physical deflection, from the unloaded rest, against the beam's range)
            if (
                np.count_nonzero(np.abs(sim.xi) <= max_dxi_k) != k
                or np.count_nonzero(np.abs(sim.dq) <= max_dq) != n
            ):
                tr.diverged = True
                tr.reason = f"{_divergence(sim, robot, max_dxi, max_dq)} at t = {sim.t:.3f} s"
                break
        else:
            tr.completed = True
    except KeyboardInterrupt:
        tr.interrupted = True
        tr.reason = f"interrupted by the user at t = {i * dt:.3f} s"
    except Exception as exc:
        # a bug (in a user's resolver, say): hand back what was recorded with the error
        tr.failed = True
        tr.reason = f"{type(exc).__name__} at t = {i * dt:.3f} s: {exc}"
        tr.wall_time_s = time.perf_counter() - wall0
        exc.trajectory = tr.trim()
        raise
    if tr.count and not tr.interrupted and sim.t > tr.t[tr.count - 1]:
        # the state the last step reached, when it is still a state
        if np.isfinite(sim.x).all() and np.isfinite(sim.v).all():
            if tracking:
                robot.xi_eq = eq.update(sim.q)
            kin = robot.kinematics(sim.xi, sim.q)
            pd, _, R_d = path.reference(sim.t)
            e = task.error(pd, kin.p, R_d, kin.R) if oriented else pd - kin.p
            _record(tr, tr.count, sim.t, sim, kin, pd, nan_cmd, e)
    tr.wall_time_s = time.perf_counter() - wall0
    if progress is not None:
        progress(min(tr.count, steps), steps)
    return tr.trim()


def _record(tr: Trajectory, i: int, t: float, sim: Simulator, kin, pd, dq_cmd, e) -> None:
    tr.t[i] = t
    tr.xi[i] = kin.xi
    tr.dxi_rate[i] = sim.dxi
    tr.q[i] = kin.q
    tr.dq[i] = sim.dq
    tr.dq_cmd[i] = dq_cmd
    tr.tau[i] = sim.tau_arm
    tr.xi_eq[i] = tr.robot.xi_eq
    tr.p[i] = kin.p
    tr.pd[i] = pd
    tr.e[i] = e
    tr.det_JJt[i] = kin.det_JJt
    tr.det_Jvs[i] = kin.det_Jvs
    tr.as_measure[i] = kin.as_measure
    tr.count = i + 1


def _error_function(task):
    """:meth:`~trep_pin.robot.Task.error` with its indices worked out once, for the loop.

    The same operations on the same numbers (bit for bit); ``None`` for a
    position-only task, whose error is ``pd - p``.
    """
    oi = task.orientation_index
    if not oi:
        return None
    rows = _index(oi)
    comps = _index([TASK_AXES.index(task.axes[i]) - 3 for i in oi])

    def error(pd, p, R_d, R):
        e = pd - p
        e[rows] = pin.log3(R_d @ R.T)[comps]
        return e

    return error


def _index(idx: list[int]):
    """A slice for increasing contiguous indices, else an index array (both faster than a list)."""
    if idx == list(range(idx[0], idx[0] + len(idx))):
        return slice(idx[0], idx[0] + len(idx))
    return np.array(idx)


def _references(path, oriented: bool, dt: float, steps: int, size: int = 200):
    """The path's reference at ``i * dt`` for ``i`` in ``range(steps)``, as the loop asks.

    Paths of :mod:`trep_pin.paths` compute ``size`` rows at a time
    (``sample_many``, ``reference_many``: the same numbers as one at a time);
    any other path is asked one time at a time (:func:`_batched`).
    """
    many = getattr(path, "reference_many" if oriented else "sample_many", None)
    own = type(path).__module__ == Path.__module__  # a path of trep_pin.paths
    if many is None or not own:
        yield from _batched(path.reference if oriented else path.sample, dt, steps, size)
        return
    for start in range(0, steps, size):
        t = np.arange(start, min(start + size, steps)) * dt
        rows = many(t)
        yield from zip(*rows)


def _batched(reference: Callable, dt: float, steps: int, size: int = 200):
    """``reference(i * dt)`` for ``i`` in ``range(steps)``, computed ``size`` at a time.

    The path does not depend on the state, and a tight loop over it runs
    faster than its calls spread through the control loop.  An exception in
    ``reference`` is raised at the step that asked for that value.
    """
    for start in range(0, steps, size):
        batch = []
        try:
            for i in range(start, min(start + size, steps)):
                batch.append(reference(i * dt))
        except Exception:
            yield from batch
            raise
        yield from batch


def _divergence(sim: Simulator, robot: Robot, max_dxi: float, max_dq: np.ndarray) -> str:
    if not (np.isfinite(sim.x).all() and np.isfinite(sim.v).all()):
        return "non-finite state"
    dxi = sim.xi
    worst = float(np.max(np.abs(dxi)))
    if worst > max_dxi:
        return f"base deflection {worst:.4g} beyond {max_dxi:.4g}"
    over = np.abs(sim.dq) > max_dq
    if np.any(over):
        j = int(np.argmax(over))
        return (
            f"joint {robot.arm_joints[j]} velocity {sim.dq[j]:.4g} beyond "
            f"{max_dq[j]:.4g} (velocity limit x factor)"
        )
    return ""
