r"""Kinematic rollout: the joint path a recipe's resolver follows, without dynamics.

A rigid-base, perfect-servo picture of a run: at :math:`t_i = i\,\Delta t`
(the recipe's control period),

.. math:: v_{ref} = v_d + K\,(p_d - p(q_i)), \qquad
          \dot q_i = \mathrm{sat}\big(\mathrm{resolver}(q_i, v_{ref}, \Delta\xi = 0)\big),
          \qquad q_{i+1} = q_i + \Delta t\,\dot q_i,

with the feedback of eq. (23), the base held at its static equilibrium
:math:`\xi_{eq}(q)` (zero deflection, so the vibration-suppression term of
every resolver vanishes) and :math:`\mathrm{sat}` the servo's saturation at
the URDF velocity limit.  :math:`q_{i+1}` is the servo's position reference
(:mod:`trep_pin.simulation`): the rollout is the run an ideal servo on a rigid
base would make.  On orientation axes :math:`p_d - p` is the rotation error of
:meth:`~trep_pin.robot.Task.error`.

Along the rolled-out :math:`q(t)`, in full joint space, it records
:math:`\det J_{vs}` (algorithmic singularities, sign changes are crossings),
:math:`\det JJ^T` (kinematic singularities) and the general measure
``as_measure`` (:class:`~trep_pin.kinematics.Kinematics`).  A real run's joint
path (the ``q_*`` columns of its ``timeseries.csv``) gives the same
quantities through :func:`path_measures`.

How far it follows a simulated run depends on how much of the run's motion
the deflection drives.  With :math:`b_b = 0` (``trep_r_pinv``, Exp. 1) only
the feedback sees the deflection, and the rollout's first sign change of
:math:`\det J_{vs}` (0.742 s) is within 3 control periods of the simulated
run's (0.744 s); so it is, where the deflection stays small, on the Panda's
``panda_pinv_sc`` (1.545 s against 1.548 s).  With
vibration suppression (``trep_r_pinv_sc``, Exp. 2) the self-motion
:math:`b_b n_b` is driven by :math:`\Delta\xi`, which the rollout holds at
zero: its path is the pseudoinverse's (0.742 s again), while the simulated
run, whose start transient drives the arm along its self-motion, crosses at
0.125 s.  ``tests/test_rollout.py`` checks both against simulations.  For a
run's own crossings use the run's joint path (:func:`path_measures` on its
``q`` or its ``timeseries.csv``, :func:`read_run_path`).  Cost: one
:meth:`~trep_pin.robot.Robot.kinematics` and one resolver call per control
period, about 0.25 s for TREP-R's 8 s at 1 ms.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .equilibrium import EquilibriumTracker
from .exceptions import ResolverError, TrepPinError
from .experiment import Experiment
from .paths import Reference
from .resolvers.command import solve_step
from .robot import Robot


class RolloutError(TrepPinError):
    """A joint path that cannot be evaluated (a run folder without it, bad columns).

    Attributes:
        source: Where the path came from (a file, or ``"rollout"``).
    """

    def __init__(self, message: str, source: str = "rollout"):
        super().__init__(f"{source}: {message}")
        self.source = source


class RolloutResult(NamedTuple):
    r"""A joint path and the singularity measures along it, one row per sample.

    Attributes:
        t: Times [s], (N,).
        q: Arm joint positions [rad or m], (N, n).
        p: End-tip task coordinates with the base at equilibrium, (N, m).
        det_JJt: :math:`\det(JJ^T)` at ``q``, zero at kinematic singularities.
        det_Jvs: :math:`\det J_{vs}` at ``q`` (``nan`` when :math:`J_{vs}` is
            not square), sign changes are crossings of algorithmic singularities.
        as_measure: The algorithmic-singularity measure :math:`w_{as} \ge 0`.
        source: ``"rollout"`` or the run folder the joint path was read from.
        dq_cmd: The resolver's command [rad/s or m/s] at ``q``, before the
            saturation (N, n; the last row ``nan``); ``None`` for a joint path read
            from a run.
        e: The task error :math:`p_d - p` at ``q`` (N, m; rotation error on
            orientation axes); ``None`` for a joint path read from a run.
        non_finite_at: The time [s] at which the resolver's command became
            non-finite: the rollout stops there (its last row), as a run would
            diverge; ``None`` where it went the whole way.
    """

    t: np.ndarray
    q: np.ndarray
    p: np.ndarray
    det_JJt: np.ndarray
    det_Jvs: np.ndarray
    as_measure: np.ndarray
    source: str = "rollout"
    dq_cmd: np.ndarray | None = None
    e: np.ndarray | None = None
    non_finite_at: float | None = None

    def crossings(self) -> np.ndarray:
        """Times [s] where :math:`\\det J_{vs}` changes sign (see :func:`sign_changes`)."""
        return sign_changes(self.t, self.det_Jvs)


def sign_changes(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    r"""Times [s] where a sampled series changes sign, by linear interpolation.

    Between samples :math:`i` and :math:`i+1` of opposite signs the zero is put
    at :math:`t_i + (t_{i+1} - t_i)\,x_i / (x_i - x_{i+1})`.  Exact zeros and
    non-finite samples are skipped (a series that touches zero and comes back
    has no sign change).
    """
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    keep = np.isfinite(x) & (x != 0.0)
    t, x = t[keep], x[keep]
    i = np.flatnonzero(np.sign(x[:-1]) != np.sign(x[1:]))
    return t[i] + (t[i + 1] - t[i]) * x[i] / (x[i] - x[i + 1])


def rollout(experiment: Experiment) -> RolloutResult:
    """Integrate the recipe's resolver along its path, kinematically (see the module).

    Args:
        experiment: The experiment (robot, path, resolver, ``K``, ``G_b``,
            ``q0``, duration and control period).  Its resolver is set up
            again (:meth:`~trep_pin.resolvers.Resolver.begin`), as
            :func:`~trep_pin.run.simulate` does; the robot is not changed.

    Returns:
        One row per control period from 0 to the experiment's duration, or to the
        step whose command was not finite (``non_finite_at``).

    Raises:
        ResolverError, DimensionError: The resolver returned something that is not a
            command (:func:`~trep_pin.resolvers.solve_step`), or raised (at which time).
    """
    exp = experiment
    robot, path, resolver = exp.robot, exp.path, exp.resolver
    dt = exp.simulator.control_period
    steps = exp.steps
    resolver.begin(robot, dt, exp.gains)
    eq = EquilibriumTracker(robot, exp.equilibrium, exp.simulator.gravity)
    eq.xi = exp.xi_eq.copy()
    task = robot.task
    vmax = np.where(robot.dq_max > 0, robot.dq_max, np.inf)
    n = robot.n
    t = np.arange(steps + 1) * dt
    Q, P = np.empty((steps + 1, n)), np.empty((steps + 1, robot.m))
    JJ, Jvs, w = np.empty(steps + 1), np.empty(steps + 1), np.empty(steps + 1)
    DQ, E = np.full((steps + 1, n), np.nan), np.empty((steps + 1, robot.m))
    q = exp.q0.copy()
    non_finite_at = None
    for i in range(steps + 1):
        xi_eq = eq.update(q)
        kin = robot.kinematics(xi_eq, q, xi_eq)  # the base at rest there: dxi = 0
        ref = Reference(float(t[i]), *path.reference(float(t[i])))
        e = task.error(ref.p_d, kin.p, ref.R_d, kin.R)
        Q[i], P[i], JJ[i], Jvs[i], w[i] = q, kin.p, kin.det_JJt, kin.det_Jvs, kin.as_measure
        E[i] = e
        if i == steps:
            break
        try:
            dq, _ = solve_step(resolver, kin, ref.v_d + exp.K @ e, ref, n)
        except TrepPinError:
            raise
        except Exception as exc:  # noqa: BLE001 - the resolver's own code: said where
            raise ResolverError(
                f"{type(resolver).__name__}.solve() raised {type(exc).__name__} at "
                f"t = {t[i]:.3f} s: {exc}"
            ) from exc
        if not np.isfinite(dq).all():  # the run would stop here too
            steps, non_finite_at = i, float(t[i])
            break
        DQ[i] = dq
        q = q + dt * np.clip(dq, -vmax, vmax)
    c = steps + 1
    return RolloutResult(
        t[:c], Q[:c], P[:c], JJ[:c], Jvs[:c], w[:c], "rollout", DQ[:c], E[:c], non_finite_at
    )


def path_measures(
    robot: Robot, t: np.ndarray, q: np.ndarray, equilibrium: str = "track", source: str = "rollout"
) -> RolloutResult:
    r"""The singularity measures along a joint path, base at its static equilibrium.

    Args:
        robot: The robot.
        t: Times [s], (N,).
        q: Arm joint positions [rad or m], (N, n).
        equilibrium: ``"track"`` (the base at :math:`\xi_{eq}(q)` of each
            row) or ``"start"`` (at that of the first row); see
            :mod:`trep_pin.equilibrium`.
        source: What the path is, for records.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape != (t.shape[0], robot.n):
        raise RolloutError(
            f"expected {t.shape[0]} rows of {robot.n} joint values "
            f"({list(robot.arm_joints)}), got shape {q.shape}",
            source,
        )
    eq = EquilibriumTracker(robot, equilibrium)
    if len(q):
        eq.start(q[0])
    N = t.shape[0]
    P = np.empty((N, robot.m))
    JJ, Jvs, w = np.empty(N), np.empty(N), np.empty(N)
    for i in range(N):
        kin = robot.kinematics(eq.update(q[i]), q[i])
        P[i], JJ[i], Jvs[i], w[i] = kin.p, kin.det_JJt, kin.det_Jvs, kin.as_measure
    return RolloutResult(t, q, P, JJ, Jvs, w, source)


def read_run_path(robot: Robot, run_dir: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The time and ``q_<joint>`` columns of a run's ``timeseries.csv``.

    Raises:
        RolloutError: No such file, joint columns that are not those of the robot's
            arm joints (a run of another robot), or no rows of values.
    """
    path = Path(run_dir) / "timeseries.csv"
    if not path.is_file():
        raise RolloutError("expected a run folder with a timeseries.csv", str(path))
    with path.open(newline="") as f:
        header = next(csv.reader(f), [])
        body = f.read()
    wanted = [f"q_{j}" for j in robot.arm_joints]
    joints = [c for c in header if c.startswith("q_")]
    if "t" not in header or sorted(joints) != sorted(wanted):
        have = f"joint columns {joints}" if joints else "no joint columns (q_*)"
        if sorted(joints) == sorted(wanted):
            have = "no time column t"
        raise RolloutError(
            f"{have}; expected t and the {robot.n} arm joints of the recipe's robot "
            f"({Path(robot.source).name}): {wanted}; is it a run of another robot?",
            str(path),
        )
    cols = [header.index(c) for c in ["t", *wanted]]
    data = np.empty((0, len(cols)))
    if body.strip():  # genfromtxt warns of an empty input
        try:
            data = np.genfromtxt(io.StringIO(body), delimiter=",", usecols=cols, ndmin=2)
        except ValueError as exc:
            raise RolloutError(
                f"unreadable rows: {' '.join(str(exc).split())}", str(path)
            ) from None
    data = data[np.isfinite(data).all(axis=1)]
    if not len(data):
        raise RolloutError(
            "no rows of values below the header: expected one row per control step", str(path)
        )
    return data[:, 0], data[:, 1:]
