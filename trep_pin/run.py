r"""The control loop: reference, feedback (23), resolver, simulation, record.

One control step at :math:`t_i = i\,\Delta t`:

1. measure :math:`\xi`, :math:`q` and update the kinematics (the controller
   sees the deflection with the :class:`SensorNoise`, if any),
2. :math:`v_{ref} = v_d + K e`, :math:`e = p_d - p` (eq. 23, :math:`p`
   with the base deflected); on orientation axes :math:`e` is the
   world-frame rotation error :math:`\log_3(R_d R^T)` and :math:`v_d` the
   angular velocity :math:`\omega_d` in world axes
   (:meth:`~trep_pin.task.Task.error`),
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

The experiment (:mod:`trep_pin.experiment`) is what runs; the loop keeps its
state in a :class:`_Run` for the run's length and in nothing that outlives it.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from .equilibrium import EquilibriumTracker
from .exceptions import DimensionError
from .experiment import Experiment, Limits, SensorNoise
from .kinematics import Kinematics
from .references import references
from .resolvers.command import GUARD_DIAGNOSTIC, solve_step
from .robot import Robot
from .signals import interruptible
from .simulation import Simulator
from .task import ORIENTATION_AXES
from .trajectory import Status, Trajectory

__all__ = ["Experiment", "Limits", "SensorNoise", "Trajectory", "simulate"]


def simulate(
    exp: Experiment,
    progress: Callable[[int, int], None] | None = None,
    progress_every: int = 100,
) -> Trajectory:
    """Run an experiment; never raises on divergence or Ctrl-C (see Trajectory).

    Any other exception (a resolver's bug, a wrong command shape) is raised
    with the trajectory recorded so far attached as ``exc.trajectory``
    (``failed`` set, ``reason`` saying what happened).

    The trajectory has one row per control step plus a last row with the final
    state (its command is nan); a failed run's ends at the last step it completed.

    Args:
        exp: The experiment.
        progress: Called as ``progress(step, steps)`` every ``progress_every``
            steps.
    """
    run = _Run(exp)
    tr, steps, dt = run.tr, run.steps, run.dt
    wall0 = time.perf_counter()
    i = 0
    try:
        with interruptible():  # a stop signal ends the run here, and only here
            for i in range(steps):
                if not run.step(i):
                    break
                if progress is not None and (i + 1) % progress_every == 0:
                    progress(i + 1, steps)
            else:
                tr.end(Status.COMPLETED)
    except KeyboardInterrupt as exc:
        tr.end(Status.INTERRUPTED, f"interrupted by the user at t = {i * dt:.3f} s")
        tr.stop_signal = getattr(exc, "signum", signal.SIGINT)  # a Stop says which
    except Exception as exc:
        # a bug (in a user's resolver, say): hand back what was recorded with the error
        tr.end(Status.FAILED, f"{type(exc).__name__} at t = {i * dt:.3f} s: {exc}")
        tr.wall_time_s = time.perf_counter() - wall0
        exc.trajectory = tr.trim()
        raise
    run.record_final_state()
    tr.wall_time_s = time.perf_counter() - wall0
    if progress is not None:
        progress(min(tr.count, steps), steps)
    return tr.trim()


class _Run:
    """One run of the loop: the experiment's parts, set up, and the trajectory being filled."""

    def __init__(self, exp: Experiment):
        robot, sim = exp.robot, exp.simulator
        self.robot, self.sim, self.path = robot, sim, exp.path
        self.resolver, self.guard = exp.resolver, exp.limit_guard
        self.dt = dt = sim.control_period
        self.steps = steps = exp.steps
        self.K = exp.K
        self.resolver.begin(robot, dt, exp.gains)
        sim.reset(exp.xi0, exp.q0, exp.xi_rate0)
        self.eq = EquilibriumTracker(robot, exp.equilibrium, sim.gravity)
        self.eq.xi = exp.xi_eq.copy()
        self.xi_eq = self.eq.xi  # Δξ = ξ - ξ_eq, ξ_eq updated per step when tracking
        self.tr = Trajectory.allocate(robot, steps + 1)
        if sim._peaks:  # a servo that does not clip: each period's largest torque
            self.tr.tau_peak = np.zeros((steps + 1, robot.n))
        self.scale = None
        if self.guard is not None:  # the guard's task scaling factor, a diagnostic
            self.scale = self.tr.diagnostics[GUARD_DIAGNOSTIC] = np.full(steps + 1, np.nan)
        self.task = robot.task
        self.oriented = bool(self.task.orientation_axes)
        if self.oriented and exp.path.reference(0.0)[2] is None:
            raise DimensionError(
                f"path: the task has orientation axes {list(self.task.orientation_axes)}; "
                f"expected a path with an orientation reference (trep_pin.paths.TaskPath), "
                f"got {exp.path!r}",
                field="path",
            )
        self.measure = measurement(robot, exp.sensor_noise)
        self.references = references(exp.path, self.oriented, dt, steps, m=robot.m)
        self.divergence = divergence_test(robot, exp.limits)
        self.n = robot.n

    def kinematics(self) -> Kinematics:
        """The true kinematics at the simulator's state (ξ_eq updated first when tracking)."""
        sim = self.sim
        if self.eq.tracking:
            self.xi_eq = self.eq.update(sim.q)
        return self.robot.kinematics(sim.xi, sim.q, self.xi_eq)

    def step(self, i: int) -> bool:
        """Control step ``i``: measure, command, record, integrate; False when the run stops."""
        kin = self.kinematics()
        meas = self.measure(kin)  # what the controller measures
        ref = next(self.references)
        e = self.task.error(ref.p_d, meas.p, ref.R_d, meas.R)
        e_true = e if meas is kin else self.task.error(ref.p_d, kin.p, ref.R_d, kin.R)
        dq_cmd, diagnostics = solve_step(self.resolver, meas, ref.v_d + self.K @ e, ref, self.n)
        tr = self.tr
        tr.dq_res[i] = dq_cmd
        finite = np.count_nonzero(np.isfinite(dq_cmd)) == self.n
        if self.guard is not None and finite:  # the same joint limits for every resolver
            g = self.guard.enforce(meas, dq_cmd)
            if g.changed:
                tr.limited[i] = g.dq != dq_cmd
                dq_cmd = g.dq
            self.scale[i] = g.scale
        self.record(i, ref.t, kin, ref.p_d, dq_cmd, e_true)
        for key, val in diagnostics.items():
            col = tr.diagnostics.get(key)
            if col is None:
                col = tr.diagnostics[key] = np.full(self.steps + 1, np.nan)
            col[i] = val
        if not finite:
            tr.end(Status.DIVERGED, f"resolver returned a non-finite command at t = {ref.t:.3f} s")
            return False
        # the servo's M_ii: the arm block of the mass matrix kinematics() just computed
        self.sim.step(dq_cmd, kin.H_m.diagonal())
        tr.torque_saturated[i] = self.sim.saturated
        tr.in_contact[i] = self.sim.in_contact
        if tr.tau_peak is not None:
            tr.tau_peak[i] = self.sim.tau_peak
        if self.sim.dq_peak is not None:  # a period of sub-steps: their largest speed
            if tr.dq_peak is None:
                tr.dq_peak = np.zeros((self.steps + 1, self.n))
            tr.dq_peak[i] = self.sim.dq_peak
        reason = self.divergence(self.sim)
        if reason:
            tr.end(Status.DIVERGED, f"{reason} at t = {self.sim.t:.3f} s")
            return False
        return True

    def record(self, i: int, t: float, kin: Kinematics, pd, dq_cmd, e) -> None:
        """Row ``i`` of the trajectory: the state at the start of the step and its command."""
        tr, sim = self.tr, self.sim
        tr.t[i] = t
        tr.xi[i] = kin.xi
        tr.xi_rate[i] = sim.xi_rate
        tr.q[i] = kin.q
        tr.dq[i] = sim.dq
        tr.dq_cmd[i] = dq_cmd
        tr.tau[i] = sim.tau_arm
        tr.xi_eq[i] = self.xi_eq
        tr.p[i] = kin.p
        tr.pd[i] = pd
        tr.e[i] = e
        tr.det_JJt[i] = kin.det_JJt
        tr.det_Jvs[i] = kin.det_Jvs
        tr.as_measure[i] = kin.as_measure
        tr.count = i + 1

    def record_final_state(self) -> None:
        """The state the last step reached as a last row (command nan), when it is a state."""
        tr, sim = self.tr, self.sim
        if not tr.count or tr.interrupted or not sim.t > tr.t[tr.count - 1]:
            return
        if not (np.isfinite(sim.x).all() and np.isfinite(sim.v).all()):
            return
        kin = self.kinematics()
        pd, _, R_d = self.path.reference(sim.t)
        e = self.task.error(pd, kin.p, R_d, kin.R)
        self.record(tr.count, sim.t, kin, pd, np.full(self.robot.n, np.nan), e)


def measurement(robot: Robot, noise: SensorNoise) -> Callable[[Kinematics], Kinematics]:
    """What the controller measures of the kinematics: themselves, or with sensor noise.

    The noise :math:`w` is added to :math:`\\xi` and :math:`\\Delta\\xi`, and the tip
    moves by :math:`J_{base} w` (its rotation, to first order, about the task's
    orientation axes).
    """
    if not noise.deflection > 0.0:
        return lambda kin: kin
    rng = np.random.default_rng(noise.seed)
    task = robot.task
    oi = task.orientation_index
    axes = [ORIENTATION_AXES.index(a) for a in task.orientation_axes]

    def measure(kin: Kinematics) -> Kinematics:
        w = rng.normal(0.0, noise.deflection, robot.k)
        dp = kin.J_base @ w
        meas = kin._replace(xi=kin.xi + w, dxi=kin.dxi + w, p=kin.p + dp)
        if oi:
            dw = np.zeros(3)
            dw[axes] = dp[oi]
            meas = meas._replace(R=pin.exp3(dw) @ kin.R)
        return meas

    return measure


def divergence_test(robot: Robot, limits: Limits) -> Callable[[Simulator], str]:
    """A test of the simulator's state after a step: ``""`` or why the run diverged.

    Diverged: a non-finite state, a physical base deflection (from the unloaded
    rest) beyond the beam's range, or a joint velocity beyond its limit times the
    factor.  One cheap test per step (nan fails it too); the reason only when it
    fails.
    """
    max_xi = limits.max_deflection
    max_dq = limits.max_velocity_factor * np.where(robot.dq_max > 0, robot.dq_max, np.inf)
    max_xi_k = np.full(robot.k, max_xi)  # compared as arrays: no scalar conversion
    n, k = robot.n, robot.k
    prismatic = [robot.is_prismatic(b) for b in robot.base_joints]

    def test(sim: Simulator) -> str:
        if (
            np.count_nonzero(np.abs(sim.xi) <= max_xi_k) == k
            and np.count_nonzero(np.abs(sim.dq) <= max_dq) == n
        ):
            return ""
        if not (np.isfinite(sim.x).all() and np.isfinite(sim.v).all()):
            return "non-finite state"
        b = int(np.argmax(np.abs(sim.xi)))
        worst = float(abs(sim.xi[b]))
        if worst > max_xi:
            scale, unit = (1e3, "mm") if prismatic[b] else (1.0, "rad")
            where = f" ({robot.base_joints[b]})" if k > 1 else ""
            return (
                f"base deflection {worst * scale:.4g} {unit}{where} beyond "
                f"{max_xi * scale:.4g} {unit}"
            )
        j = int(np.argmax(np.abs(sim.dq) > max_dq))
        unit = "m/s" if robot.is_prismatic(robot.arm_joints[j]) else "rad/s"
        return (
            f"joint {robot.arm_joints[j]} velocity {sim.dq[j]:.4g} {unit} beyond "
            f"{max_dq[j]:.4g} {unit} (velocity limit x factor)"
        )

    return test


def first_command(exp: Experiment) -> np.ndarray:
    """The resolver's command at the start, as the run's first step asks for it (without
    sensor noise), the resolver reset after: what a run of ``exp`` would refuse at its
    first step (``lam_rel`` of a start at an algorithmic singularity, ...) raised before
    the run.  Raises what the resolver raises."""
    robot, res, sim = exp.robot, exp.resolver, exp.simulator
    kin = robot.kinematics(exp.xi0, exp.q0, exp.xi_eq)
    oriented = bool(robot.task.orientation_axes)
    ref = next(references(exp.path, oriented, sim.control_period, 1, m=robot.m))
    v_ref = ref.v_d + exp.K @ robot.task.error(ref.p_d, kin.p, ref.R_d, kin.R)
    res.begin(robot, sim.control_period, exp.gains)
    try:
        return solve_step(res, kin, v_ref, ref, robot.n)[0]
    finally:
        res.reset()
