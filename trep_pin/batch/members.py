"""The members of a lockstep batch: each one's experiment, set up as its run sets it up,
and what the loop reads of them in arrays.

:func:`prepare` does for one experiment what the start of
:func:`trep_pin.run.simulate` does (the resolver's ``begin``, the
simulator's ``reset``, the path's check) and raises what it raises;
:class:`Members` holds the prepared ones.
"""

from __future__ import annotations

import pickle

import numpy as np

from ..equilibrium import EquilibriumTracker
from ..exceptions import DimensionError
from ..experiment import Experiment
from ..limits import LimitGuard
from ..linalg import fast_index
from ..resolvers.command import GUARD_DIAGNOSTIC
from ..simulation import Simulator
from ..trajectory import Status
from .guard import handles
from .kinematics import KinematicsBatch
from .physics import BatchPhysics
from .record import BatchRecord
from .resolvers import FormGroups

__all__ = ["Members", "prepare"]


def prepare(exp: Experiment) -> None:
    """Set up ``exp`` for its run: ``resolver.begin``, ``simulator.reset``, the path's
    orientation reference checked (raises as :func:`trep_pin.run.simulate` does)."""
    robot, sim = exp.robot, exp.simulator
    exp.resolver.begin(robot, sim.control_period, exp.gains)
    sim.reset(exp.xi0, exp.q0, exp.xi_rate0)
    task = robot.task
    if task.orientation_axes and exp.path.reference(0.0)[2] is None:
        raise DimensionError(
            f"path: the task has orientation axes {list(task.orientation_axes)}; "
            f"expected a path with an orientation reference (trep_pin.paths.TaskPath), "
            f"got {exp.path!r}",
            field="path",
        )


def _guard_key(guard) -> bytes:
    """Equal for built-in guards that give the same bounds; empty for no guard and for a
    guard of another type, which the batch does not read bounds of (:attr:`Members.own_guard`)."""
    if type(guard) is not LimitGuard:
        return b""
    return pickle.dumps((guard.horizon, guard.velocity_scale, guard.margin, guard.limits))


class Members:
    """Prepared experiments (:func:`prepare`) of one robot's structure, control period and
    length, their state and record in arrays."""

    def __init__(self, exps: list[Experiment]):
        self.exps = exps
        self.robots = [e.robot for e in exps]
        r = self.robots[0]
        self.n, self.m, self.k = r.n, r.m, r.k
        self.av, self.bv = fast_index(r.arm_v), fast_index(r.base_v)
        self.dt = exps[0].simulator.control_period
        self.steps = exps[0].steps
        self.oriented = bool(r.task.orientation_axes)
        self.eqs = []
        for e in exps:
            eq = EquilibriumTracker(e.robot, e.equilibrium, e.simulator.gravity)
            eq.xi = e.xi_eq.copy()
            self.eqs.append(eq)
        self.xi_eq = np.stack([eq.xi for eq in self.eqs])
        self.tracking = np.array([eq.tracking for eq in self.eqs])
        self.resolvers = [e.resolver for e in exps]
        self.forms = FormGroups(self.resolvers)
        self.guards = [e.limit_guard for e in exps]
        self.guarded = np.array([g is not None for g in self.guards])
        self.guard_keys = [_guard_key(g) for g in self.guards]
        # guards the batch solves over the batch (batch.guard): the built-in one, on tasks
        # it handles, where a command is outside its bounds; any other guard (a subclass may
        # change enforce and bounds) by its own enforce at every step, as in its run alone
        builtin = np.array([type(g) is LimitGuard for g in self.guards])
        self.batch_guard = builtin & handles(self.m, self.n)
        self.own_guard = self.guarded & ~builtin
        self.K = np.stack([e.K for e in exps])
        self.kinematics = KinematicsBatch(self.robots)
        self.phys = BatchPhysics([e.simulator for e in exps])
        self.record = BatchRecord(r, len(exps), self.steps + 1)
        if self.guarded.any():  # the guard's diagnostic comes first, as in a run alone
            self.record.column(GUARD_DIAGNOSTIC, np.flatnonzero(self.guarded))
        self.failed: set[int] = set()
        self._grouped: tuple[bytes, list] = (b"", [])

    def equilibria(self, act: np.ndarray) -> np.ndarray:
        """:math:`\\xi_{eq}` of ``act``, one Newton step for the members that track it."""
        for b in act[self.tracking[act]].tolist():
            self.xi_eq[b] = self.eqs[b].update(self.phys.x[b, self.av])
        return self.xi_eq[act]

    def bounds(self, act: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The joint velocity bounds at ``q`` (rows of ``act``) of each member with a built-in
        guard; infinite for the others."""
        groups = self._guard_rows(act)
        if len(groups) == 1 and groups[0][1].size == act.size:  # one guard for every member
            return groups[0][0].bounds(q)
        lb, ub = np.full(q.shape, -np.inf), np.full(q.shape, np.inf)
        for guard, rows in groups:
            lb[rows], ub[rows] = guard.bounds(q[rows])
        return lb, ub

    def _guard_rows(self, act: np.ndarray) -> list[tuple[LimitGuard, np.ndarray]]:
        """The rows of ``act`` by guard bounds (:func:`_guard_key`), each with the guard of
        its first row: the same at every step until a member leaves."""
        key = act.tobytes()
        if self._grouped[0] != key:
            keys = [self.guard_keys[b] for b in act.tolist()]
            out = []
            for k in dict.fromkeys(keys):
                if k:
                    rows = np.array([j for j, x in enumerate(keys) if x == k])
                    out.append((self.guards[int(act[rows[0]])], rows))
            self._grouped = (key, out)
        return self._grouped[1]

    def synced(self, b: int) -> Simulator:
        """Member ``b``'s simulator with the batch's state of it."""
        s, phys = self.exps[b].simulator, self.phys
        s.x, s.v, s.x_ref = phys.x[b].copy(), phys.v[b].copy(), phys.x_ref[b].copy()
        s.steps = int(phys.steps[b])
        s.t = s.steps * s.control_period
        s.tau_arm = phys.tau_arm[b].copy()
        return s

    def final_state(self, b: int, status: Status) -> None:
        """``_Run.record_final_state``: the state the last step reached as a last row
        (command nan), when it is a state."""
        rec, sim, exp = self.record, self.synced(b), self.exps[b]
        c = int(rec.count[b])
        if not c or status == Status.INTERRUPTED or not sim.t > rec.t[c - 1, b]:
            return
        if not (np.isfinite(sim.x).all() and np.isfinite(sim.v).all()):
            return
        if self.tracking[b]:
            self.xi_eq[b] = self.eqs[b].update(sim.q)
        kin = exp.robot.kinematics(sim.xi, sim.q, self.xi_eq[b])
        pd, _, R_d = exp.path.reference(sim.t)
        e = exp.robot.task.error(pd, kin.p, R_d, kin.R)
        for name, value in (
            ("t", sim.t),
            ("xi", kin.xi),
            ("xi_rate", sim.xi_rate),
            ("q", kin.q),
            ("dq", sim.dq),
            ("tau", sim.tau_arm),
            ("xi_eq", self.xi_eq[b]),
            ("p", kin.p),
            ("pd", pd),
            ("e", e),
            ("det_JJt", kin.det_JJt),
            ("det_Jvs", kin.det_Jvs),
            ("as_measure", kin.as_measure),
        ):
            getattr(rec, name)[c, b] = value
        rec.count[b] = c + 1
