r"""The control loop of :mod:`trep_pin.run` for B experiments of one robot, in lockstep.

Every member runs the steps of :func:`trep_pin.run.simulate` — measure, the
feedback of eq. (23), the resolver, the joint-limit guard, record, the
physics — with the work over the batch in arrays (:mod:`.kinematics`,
:mod:`.resolvers`, :mod:`.physics`) and the rest member by member, with the
member's own objects: its resolver where it has no batched form, its guard
where a command leaves the bounds (a guard of its own at every step), its
sensor noise, its path, its equilibrium tracker.  A member leaves the batch
when its run stops (divergence, an error in its resolver); the trajectory of
each member is the one its run alone records, to rounding
(``tests/test_batch.py`` and ``tests/test_batch_edges.py`` compare them to
1e-12).  Wall time is the batch's, shared equally.
"""

from __future__ import annotations

import itertools
import signal
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..limits import within_floats
from ..paths import Reference
from ..references import checked_rows, chunk_times, many_rows, references
from ..resolvers import solve_step
from ..resolvers.command import GUARD_DIAGNOSTIC
from ..run import divergence_test
from ..signals import interruptible
from ..task import ORIENTATION_AXES
from ..trajectory import Status, Trajectory
from .guard import guard_rows
from .kinematics import BatchKinematics, mat_vec
from .members import Members
from .record import StepDiagnostics
from .resolvers import solve_batch

__all__ = ["run_lockstep"]

#: Rows of each member's reference computed at a time.
CHUNK = 200


class _Lockstep:
    """The loop's state over the batch (:class:`~.members.Members` holds the members)."""

    def __init__(self, mem: Members):
        self.mem = mem
        self.dt, self.steps = mem.dt, mem.steps
        B = len(mem.exps)
        # each member's path: its many-rows method, asked CHUNK rows at a time (the chunks of
        # its run alone), or the references of its run one by one
        self.many = [many_rows(e.path, mem.oriented) for e in mem.exps]
        self.refs = [
            None
            if f is not None
            else references(e.path, mem.oriented, self.dt, self.steps, CHUNK, e.robot.m)
            for e, f in zip(mem.exps, self.many)
        ]
        self.chunk = np.full(B, -1)  # the chunk of steps each member's arrays hold
        self.stop_signal = None  # what stopped the loop (Trajectory.stop_signal)
        noise = [e.sensor_noise for e in mem.exps]
        self.noisy = np.array([x.deflection > 0.0 for x in noise])
        self.sigma = np.array([x.deflection for x in noise])
        # each noisy member's generator, drawn CHUNK steps at a time: the same numbers, in
        # the same order, as its run's one draw per step (Generator.normal fills in order)
        self.rngs = {
            b: np.random.default_rng(x.seed) for b, x in enumerate(noise) if x.deflection > 0.0
        }
        self.noise = np.zeros((B, CHUNK, mem.k))
        self.block = np.full(B, -1)
        task = mem.robots[0].task
        self.turn = [ORIENTATION_AXES.index(a) for a in task.orientation_axes]
        self.oi = task.orientation_index
        self.tests = [divergence_test(e.robot, e.limits) for e in mem.exps]
        lim = [e.limits for e in mem.exps]
        self.max_xi = np.array([[x.max_deflection] * mem.k for x in lim])
        self.max_dq = np.stack(
            [x.max_velocity_factor * np.where(r.dq_max > 0, r.dq_max, np.inf)
             for x, r in zip(lim, mem.robots)]
        )  # fmt: skip
        m = mem.m
        self.t, self.rows = np.zeros((B, CHUNK)), np.zeros(B, dtype=int)
        self.p_d, self.v_d = np.zeros((B, CHUNK, m)), np.zeros((B, CHUNK, m))
        self.R_d = np.zeros((B, CHUNK, 3, 3)) if mem.oriented else None
        self.pending: dict[int, BaseException] = {}
        self.ended: dict[int, tuple[Status, str]] = {}
        self.errors: dict[int, BaseException] = {}
        self.active = np.arange(B)
        if mem.guarded.any():  # the guard's column first, as a run alone makes it at its start
            mem.record.column(GUARD_DIAGNOSTIC, mem.guarded.nonzero()[0])

    def references(self, i: int, act: np.ndarray):
        """The references of step ``i`` of ``act``: times, p_d, v_d, R_d (or None)."""
        j = i % CHUNK
        if j == 0:  # each member's chunk once: the step is run again when a member fails
            for b in act[self.chunk[act] != i // CHUNK].tolist():
                self._pull(b, i)
                self.chunk[b] = i // CHUNK
        short = act[self.rows[act] <= j]
        for b in short.tolist():  # the path raised at this step: the run fails here, as alone
            raise _MemberError(b, self.pending.pop(b))
        Rd = self.R_d[act, j] if self.mem.oriented else None
        return self.t[act, j].tolist(), self.p_d[act, j], self.v_d[act, j], Rd

    def _pull(self, b: int, start: int) -> None:
        """Member ``b``'s :data:`CHUNK` references from step ``start`` on into the arrays of
        the chunk."""
        many = self.many[b]
        if many is not None:  # as references() computes them: the same chunks, no objects
            t = chunk_times(start, CHUNK, self.steps, self.dt)
            try:
                rows = checked_rows(self.mem.exps[b].path, t, many(t), self.mem.exps[b].robot.m)
            except Exception as exc:  # noqa: BLE001 - raised at the chunk's first step
                self.pending[b] = exc
                self.rows[b] = 0
                return
            c = self.rows[b] = t.size
            self.t[b, :c] = t
            self.p_d[b, :c] = rows[0]
            self.v_d[b, :c] = rows[1]
            if self.mem.oriented:
                self.R_d[b, :c] = rows[2]
            return
        refs: list[Reference] = []
        try:
            refs.extend(itertools.islice(self.refs[b], CHUNK))
        except Exception as exc:  # noqa: BLE001 - raised at its step (see references)
            self.pending[b] = exc
        c = self.rows[b] = len(refs)
        if c:
            self.t[b, :c] = [r.t for r in refs]
            self.p_d[b, :c] = [r.p_d for r in refs]
            self.v_d[b, :c] = [r.v_d for r in refs]
            if self.mem.oriented:
                self.R_d[b, :c] = [r.R_d for r in refs]


class _MemberError(Exception):
    """An exception of one member's code (resolver, path, guard), raised at its step."""

    def __init__(self, member: int, exc: BaseException):
        super().__init__(member, exc)
        self.member, self.exc = member, exc


def _measured(ls: _Lockstep, i: int, act, kin: BatchKinematics) -> BatchKinematics:
    """What the controller measures at step ``i``: the kinematics, with each noisy member's
    noise (``measurement`` of :mod:`trep_pin.run`, over the batch)."""
    rows = ls.noisy[act].nonzero()[0]
    if not rows.size:
        return kin
    b, k = act[rows], ls.mem.k
    for m in b[ls.block[b] != i // CHUNK].tolist():
        ls.noise[m] = ls.rngs[m].normal(0.0, ls.sigma[m], (CHUNK, k))
        ls.block[m] = i // CHUNK
    w = ls.noise[b, i % CHUNK]
    dp = mat_vec(kin.J_base[rows], w)
    xi, dxi, p = kin.xi.copy(), kin.dxi.copy(), kin.p.copy()
    xi[rows] += w
    dxi[rows] += w
    p[rows] += dp
    R = kin.R
    if ls.oi:  # the tip's rotation, to first order, about the task's orientation axes
        R = R.copy()
        for j, d in zip(rows.tolist(), dp[:, ls.oi]):
            dw = np.zeros(3)
            dw[ls.turn] = d
            R[j] = pin.exp3(dw) @ kin.R[j]
    return kin._replace(xi=xi, dxi=dxi, p=p, R=R)


def _errors(ls: _Lockstep, act, pd, Rd, meas: BatchKinematics, kin: BatchKinematics):
    """The task error the controller sees, and the true one (eq. 23, Task.error)."""
    task = ls.mem.robots[0].task
    if not ls.mem.oriented:
        e = pd - meas.p
        return e, (e if meas is kin else pd - kin.p)
    e = np.stack([task.error(pd[j], meas.p[j], Rd[j], meas.R[j]) for j in range(act.size)])
    if meas is kin:
        return e, e
    return e, np.stack([task.error(pd[j], kin.p[j], Rd[j], kin.R[j]) for j in range(act.size)])


def _commands(ls: _Lockstep, act, t, pd, vd, Rd, meas, v_ref):
    """Each member's resolver command (rows of ``act``) and diagnostics
    (:class:`~.record.StepDiagnostics`): batched forms by key, the others one by one."""
    dq = np.full((act.size, ls.mem.n), np.nan)
    diags = StepDiagnostics()
    for key, rows, resolvers, constants in ls.mem.forms(act):
        if key:
            sub = meas  # every row, or the rows of this form
            if rows.size < act.size:
                sub = BatchKinematics(*[None if f is None else f[rows] for f in meas])
            out, d, bad = solve_batch(key, resolvers, sub, v_ref[rows], constants)
            dq[rows] = out
            if d:
                diags.add(rows[~bad].tolist(), {k: v[~bad].tolist() for k, v in d.items()})
            rows = rows[bad]
        for j in rows.tolist():
            _alone(ls, act, j, t, pd, vd, Rd, meas, v_ref, dq, diags)
    return dq, diags


def _alone(ls, act, j, t, pd, vd, Rd, meas, v_ref, dq, diags) -> None:
    """Row ``j``'s command by its member's resolver (an error: the member fails)."""
    mem, b = ls.mem, int(act[j])
    kin = meas.member(j)
    ref = Reference(t[j], pd[j], vd[j], None if Rd is None else Rd[j])
    try:
        cmd, d = solve_step(mem.resolvers[b], kin, v_ref[j], ref, mem.n)
    except Exception as exc:  # noqa: BLE001 - this member's run fails, as alone
        ls.errors[b] = exc
        return
    dq[j] = cmd
    if d:
        diags.add_one(j, d)


def run_lockstep(
    mem: Members, progress: Callable[[int, int], None] | None = None, progress_every: int = 100
) -> list[Trajectory | BaseException]:
    """Run the members to their ends; each member's trajectory, or the exception of its
    code with what it recorded as ``exc.trajectory`` (as :func:`trep_pin.run.simulate`)."""
    ls = _Lockstep(mem)
    wall0 = time.perf_counter()
    i = 0
    try:
        with interruptible():  # as a run's loop alone
            for i in range(ls.steps):
                if not ls.active.size:
                    break
                _step(ls, i)
                if progress is not None and (i + 1) % progress_every == 0:
                    progress(i + 1, ls.steps)
    except KeyboardInterrupt as exc:
        ls.stop_signal = getattr(exc, "signum", signal.SIGINT)  # a Stop says which
        for b in ls.active.tolist():
            ls.ended[b] = (Status.INTERRUPTED, f"interrupted by the user at t = {i * ls.dt:.3f} s")
        ls.active = ls.active[:0]
    for b in ls.active.tolist():
        ls.ended[b] = (Status.COMPLETED, "")
    out = _results(ls, (time.perf_counter() - wall0) / len(mem.exps))
    if progress is not None:
        progress(ls.steps, ls.steps)
    return out


def _step(ls: _Lockstep, i: int) -> None:
    """Control step ``i`` of every active member (``_Run.step`` of :mod:`trep_pin.run`)."""
    mem, act = ls.mem, ls.active
    try:
        t, pd, vd, Rd = ls.references(i, act)
    except _MemberError as err:
        _fail(ls, err.member, err.exc, i)
        return _step(ls, i) if ls.active.size else None
    xi_eq = mem.equilibria(act)
    kin = mem.kinematics(act, mem.phys.x[act], xi_eq)
    meas = _measured(ls, i, act, kin)
    e, e_true = _errors(ls, act, pd, Rd, meas, kin)
    v_ref = vd + mat_vec(mem.K[act], e)
    dq_res, diags = _commands(ls, act, t, pd, vd, Rd, meas, v_ref)
    rec = mem.record
    rec.dq_res[i, act] = dq_res
    finite = np.isfinite(dq_res).all(axis=1)
    dq_cmd = _guarded(ls, i, act, finite, meas, dq_res)
    failing = [j for j, b in enumerate(act.tolist()) if b in ls.errors]
    for j in failing:
        _fail(ls, int(act[j]), ls.errors[int(act[j])], i)
    kept = np.ones(act.size, dtype=bool)  # the rows of the members whose code did not raise
    kept[failing] = False
    keep = kept.nonzero()[0]
    _record(ls, i, act, keep, t, kin, pd, dq_cmd, e_true, xi_eq)
    diags.write(rec, i, act, kept)
    for j in keep[~finite[keep]].tolist():
        ls.ended[int(act[j])] = (
            Status.DIVERGED,
            f"resolver returned a non-finite command at t = {t[j]:.3f} s",
        )
    go = keep[finite[keep]]
    H_m = kin.H_m[go]
    mem.phys.step(act[go], dq_cmd[go], np.diagonal(H_m, axis1=1, axis2=2).copy())
    rec.torque_saturated[i, act[go]] = mem.phys.saturated[act[go]]
    rec.in_contact[i, act[go]] = mem.phys.in_contact[act[go]]
    rec.peaks(i, act[go], mem.phys)
    ls.active = _diverged(ls, act[go])
    return None


def _fail(ls: _Lockstep, b: int, exc: BaseException, i: int) -> None:
    """Member ``b``'s code raised at step ``i``: its run fails there."""
    ls.ended[b] = (Status.FAILED, f"{type(exc).__name__} at t = {i * ls.dt:.3f} s: {exc}")
    ls.errors[b] = exc
    ls.active = ls.active[ls.active != b]
    ls.mem.failed.add(b)


def _guarded(ls, i, act, finite, meas, dq_res) -> np.ndarray:
    """The commands within the joint limits (each member's guard, if any): unchanged where
    within a built-in guard's bounds, its solution elsewhere; a guard of another type's
    ``enforce`` at every step (:attr:`~.members.Members.own_guard`)."""
    mem, rec = ls.mem, ls.mem.record
    dq_cmd = dq_res.copy()
    guarded = mem.guarded[act] & finite
    if not guarded.any():
        return dq_cmd
    lb, ub = mem.bounds(act, meas.q)
    inside = ((dq_res >= lb) & (dq_res <= ub)).all(axis=1)
    scale = np.ones(act.size)
    todo = guarded & (~inside | mem.own_guard[act])
    rows = (todo & mem.batch_guard[act]).nonzero()[0]
    if rows.size:  # the built-in guard over the batch; what it leaves, one by one below
        cmd = within_floats(dq_res[rows])  # as LimitGuard.enforce
        try:
            x, s, done = guard_rows(
                meas.J[rows], meas.H_bm[rows], meas.H_b[rows], cmd, lb[rows], ub[rows]
            )
        except np.linalg.LinAlgError:  # an SVD that did not converge: each by its guard
            x, s, done = dq_res[rows], scale[rows], np.zeros(rows.size, dtype=bool)
        rows, x, s = rows[done], x[done], s[done]
        rec.limited[i, act[rows]] = x != dq_res[rows]
        dq_cmd[rows], scale[rows] = x, s
        todo[rows] = False
    for j in todo.nonzero()[0].tolist():
        b = act[j]
        kin = meas.member(j)
        try:
            g = mem.guards[b].enforce(kin, dq_res[j])
        except Exception as exc:  # noqa: BLE001 - this member's run fails, as alone
            ls.errors[b] = exc
            continue
        if g.changed:
            rec.limited[i, b] = g.dq != dq_res[j]
            dq_cmd[j] = g.dq
        scale[j] = g.scale
    rows = guarded.nonzero()[0]
    rec.column(GUARD_DIAGNOSTIC, act[rows])[i, act[rows]] = scale[rows]
    return dq_cmd


def _record(ls, i, act, keep, t, kin, pd, dq_cmd, e, xi_eq) -> None:
    """Row ``i`` of the members ``act[keep]`` (``keep``: rows of the step's arrays)."""
    rec, phys, av, bv = ls.mem.record, ls.mem.phys, ls.mem.av, ls.mem.bv
    b = act[keep]
    rec.t[i, b] = np.array(t)[keep]
    rec.xi[i, b] = kin.xi[keep]
    rec.xi_rate[i, b] = phys.v[b][:, bv]
    rec.q[i, b] = kin.q[keep]
    rec.dq[i, b] = phys.v[b][:, av]
    rec.dq_cmd[i, b] = dq_cmd[keep]
    rec.tau[i, b] = phys.tau_arm[b]
    rec.xi_eq[i, b] = xi_eq[keep]
    rec.p[i, b] = kin.p[keep]
    rec.pd[i, b] = pd[keep]
    rec.e[i, b] = e[keep]
    rec.det_JJt[i, b] = kin.det_JJt[keep]
    rec.det_Jvs[i, b] = kin.det_Jvs[keep]
    rec.as_measure[i, b] = kin.as_measure[keep]
    rec.count[b] = i + 1


def _diverged(ls: _Lockstep, act: np.ndarray) -> np.ndarray:
    """The members still running after their step: the others diverged (the reason from
    their run's own test, ``divergence_test`` of :mod:`trep_pin.run`)."""
    phys, mem = ls.mem.phys, ls.mem
    xi, dq = phys.x[act][:, mem.bv], phys.v[act][:, mem.av]
    ok = (np.abs(xi) <= ls.max_xi[act]).all(axis=1) & (np.abs(dq) <= ls.max_dq[act]).all(axis=1)
    for b in act[~ok].tolist():
        sim = mem.synced(b)
        ls.ended[b] = (Status.DIVERGED, f"{ls.tests[b](sim)} at t = {sim.t:.3f} s")
    return act[ok]


def _results(ls: _Lockstep, wall: float) -> list[Trajectory | BaseException]:
    """Each member's trajectory (its last state recorded as its run does) or its error."""
    mem, out = ls.mem, []
    for b in range(len(mem.exps)):
        status, reason = ls.ended[b]
        if b not in mem.failed:
            mem.final_state(b, status)
        tr = mem.record.trajectory(b, mem.robots[b])
        tr.end(status, reason)
        tr.wall_time_s = wall
        if status == Status.INTERRUPTED:
            tr.stop_signal = ls.stop_signal
        if b in mem.failed:
            exc = ls.errors[b]
            exc.trajectory = tr
            out.append(exc)
        else:
            out.append(tr)
    return out
