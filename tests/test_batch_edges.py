"""Lockstep batches off the common path: joint limits reached without a guard, guards and
parts of the user's own, Ctrl-C, commands that are no commands, a guard solve that fails.
In each, every member's trajectory is the one its run records alone."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest
from lockstep import RECIPES, arm_recipe, assert_same_run, in_lockstep, trep_r

import trep_pin.batch.loop as loop
from trep_pin import build_experiment, load_recipe, simulate
from trep_pin.batch import MIN_BATCH, LockstepWarning, simulate_batch
from trep_pin.exceptions import DimensionError, ResolverError, SimulationError
from trep_pin.limits import GuardedCommand, LimitGuard
from trep_pin.paths import Hold, ReferencePath
from trep_pin.references import many_rows
from trep_pin.resolvers import Pinv, Resolution
from trep_pin.robot import Robot
from trep_pin.servo import Servo
from trep_pin.simulation import Simulator
from trep_pin.task import Task


def both_ways(make, count=MIN_BATCH, warns=None, **kwargs):
    """``make(i)``: member ``i``'s experiment, made twice: run alone and in one batch (which
    warns ``LockstepWarning`` with ``warns`` in its message, where given)."""
    alone = []
    for i in range(count):
        try:
            alone.append(simulate(make(i)))
        except Exception as exc:  # noqa: BLE001 - compared with the batch's below
            alone.append(exc)
    exps = [make(i) for i in range(count)]
    if warns is None:
        batched = simulate_batch(exps, **kwargs)
    else:
        with pytest.warns(LockstepWarning, match=warns):
            batched = simulate_batch(exps, **kwargs)
    for a, b in zip(alone, batched):
        assert type(a) is type(b), (a, b)
        if isinstance(a, BaseException):
            assert str(a) == str(b)
            if not hasattr(a, "trajectory"):  # raised before its first step
                assert not hasattr(b, "trajectory")
                continue
            a, b = a.trajectory, b.trajectory
        assert_same_run(a, b, atol=0.0)
    return alone, batched


class Halving(LimitGuard):
    """Halves every command, within the bounds or not."""

    def enforce(self, kin, dq):
        g = super().enforce(kin, dq)
        return GuardedCommand(0.5 * g.dq, g.scale, g.saturated, True)


class Narrow(LimitGuard):
    """The built-in guard with bounds half as wide."""

    def bounds(self, q):
        lb, ub = super().bounds(q)
        return 0.5 * lb, 0.5 * ub


class BreaksLater(LimitGuard):
    """Raises at its 120th command."""

    calls = 0

    def enforce(self, kin, dq):
        self.calls += 1
        if self.calls == 120:
            raise RuntimeError("guard broken")
        return super().enforce(kin, dq)


def own_guard(exp, cls):
    g = exp.limit_guard
    exp.limit_guard = cls(g.limits, g.horizon, g.velocity_scale, g.margin)
    return exp


def test_guards_of_their_own_are_enforced_at_every_step_as_in_their_runs_alone():
    """A guard subclass may change commands within the bounds, or the bounds: the batch
    calls its ``enforce`` at every step, beside built-in guards of the same parameters
    solved over the batch; one that raises fails its member only."""
    sweep = load_recipe(RECIPES / "sweeps" / "trep_r_gains.yaml")
    riding = sweep.with_overrides({"simulation.duration": 0.6, "gains.g_b": 20.0, "gains.b_b": 3e8})
    kinds = [None, Halving, Narrow, BreaksLater, None]

    def make(i):
        exp = build_experiment(riding)
        return exp if kinds[i] is None else own_guard(exp, kinds[i])

    alone, batched = both_ways(make, count=len(kinds))
    plain = alone[0]
    for i in (1, 2):
        assert np.abs(alone[i].q - plain.q).max() > 1e-3  # the guard changes the run
    assert isinstance(batched[3], RuntimeError) and batched[3].trajectory.count == 119
    assert in_lockstep([batched[i] for i in (0, 1, 2, 4)])


class Kicked(Simulator):
    """A simulator whose base is pushed at its 100th step."""

    def step(self, dq_cmd, M_ii=None):
        super().step(dq_cmd, M_ii)
        if self.steps == 100:
            self.v = self.v.copy()
            self.v[self._bv] += 0.01


class Softening(Servo):
    """A servo whose gains fall as it is used."""

    def gain_factors(self):
        calls = self.__dict__.get("calls", 0) + 1
        object.__setattr__(self, "calls", calls)
        c_p, c_d = super().gain_factors()
        return c_p / (1.0 + 1e-3 * calls), c_d / (1.0 + 1e-3 * calls)


class Offset(Robot):
    """A robot whose tip is measured 0.1 mm off along x."""

    def kinematics(self, xi, q, xi_eq=None):
        kin = super().kinematics(xi, q, xi_eq)
        return kin._replace(p=kin.p + np.array([1e-4, 0.0]))


class Halved(Task):
    """A task whose error is half the true one."""

    def error(self, pd, p, R_d=None, R=None):
        return 0.5 * super().error(pd, p, R_d, R)


def with_energy(exp):
    exp.simulator.track_energy = True
    return exp


def unactuated(exp):
    exp.simulator.servo = None  # the arm joints free: a free-motion check
    return exp


def unclipped(exp):
    """A servo that does not clip: its simulator keeps each period's largest torque."""
    import dataclasses

    sim = exp.simulator
    sim.servo = dataclasses.replace(sim.servo, saturate_torque=False)
    sim._init_servo()
    return exp


#: The experiment's parts a user may replace by a subclass, by name.
PARTS = {
    "simulator": lambda exp: exp.simulator,
    "servo": lambda exp: exp.simulator.servo,
    "robot": lambda exp: exp.robot,
    "task": lambda exp: exp.robot.task,
}


def subclassed(part, cls):
    def change(exp):
        object.__setattr__(PARTS[part](exp), "__class__", cls)  # frozen dataclasses too
        return exp

    return change


@pytest.mark.parametrize(
    ("change", "why"),
    [
        (with_energy, r"track_energy \(the batch keeps no energy account\)"),
        (unactuated, "no servo"),
        (
            unclipped,
            r"a servo that does not clip its torque \(its simulator keeps each period.s peak\)",
        ),
        (subclassed("simulator", Kicked), r"a Simulator of its own \(Kicked\)"),
        (subclassed("servo", Softening), r"a Servo of its own \(Softening\)"),
        (subclassed("robot", Offset), r"a Robot of its own \(Offset\)"),
        (subclassed("task", Halved), r"a Task of its own \(Halved\)"),
    ],
    ids=["track_energy", "no_servo", "unclipped", "simulator", "servo", "robot", "task"],
)
def test_members_the_batch_does_not_step_as_they_step_run_alone(change, why):
    """Energy tracking, no servo, or a simulator, servo, robot or task of the user's own (the batch
    computes what they compute in its own code): that member runs alone, the others in
    lockstep; the batch says why."""

    def make(i):
        exp = build_experiment(trep_r(0.3))
        return change(exp) if i == 1 else exp

    alone, batched = both_ways(make, count=5, warns=f"runs with {why} run one by one")
    assert not in_lockstep(batched) and in_lockstep([batched[i] for i in (0, 2, 3, 4)])
    if change is unclipped:  # the same motion (no torque reaches the limit), its peaks kept
        assert alone[1].tau_peak is not None and batched[1].tau_peak is not None
        assert alone[0].tau_peak is None
    elif change is not with_energy:  # the part changes the run
        assert np.abs(alone[1].q - alone[0].q).max() > 1e-6


def test_a_member_with_a_coupled_base_runs_alone():
    """Off-diagonal base stiffness (planar 4R on a two-direction base): the batch steps
    diagonal springs only, so that member runs alone, as itself."""
    base = load_recipe(RECIPES / "planar_4r_pinv_sc.yaml").with_overrides(
        {"simulation.duration": 0.3}
    )
    coupled = base.with_overrides({"robot.mount.stiffness": [[200.0, 60.0], [60.0, 300.0]]})

    def make(i):
        return build_experiment(coupled if i == 0 else base.with_overrides({"gains.K": 9.0 + i}))

    _, batched = both_ways(make, count=5, warns="runs with a base with off-diagonal stiffness")
    assert not in_lockstep(batched) and in_lockstep(batched[1:])


class NanLater(ReferencePath):
    """The experiment's path, with a velocity of 1e308 from ``t_nan`` on: finite (a path
    that is not is refused), but the command a resolver makes of it is not."""

    def __init__(self, inner, t_nan):
        self.inner, self.duration, self.t_nan = inner, inner.duration, t_nan

    def sample(self, t):
        p, v = self.inner.sample(t)
        return p, (v + 1e308 if t >= self.t_nan else v)


def test_members_whose_command_turns_non_finite_diverge_as_their_runs_alone():
    """A huge reference velocity makes the batched pinv_sc's command inf: each member
    diverges at its own step, the last one ends the batch before its end."""

    def make(i):
        exp = build_experiment(trep_r(0.5))
        exp.path = NanLater(exp.path, 0.1 + 0.05 * i)
        return exp

    alone, _ = both_ways(make)
    ends = [tr.count for tr in alone]  # the row of the nan command is the last one
    assert all(tr.diverged for tr in alone) and ends == sorted(set(ends)) and ends[-1] < 500
    t_end = alone[3].t[ends[-1] - 1]
    assert t_end >= 0.25 and alone[3].reason == (
        f"resolver returned a non-finite command at t = {t_end:.3f} s"
    )


class Rows(ReferencePath):
    """The experiment's path with its velocity nan from ``t_nan`` on, one row at a time or
    (``many``) 200 at a time."""

    def __init__(self, inner, t_nan, many):
        self.inner, self.duration, self.t_nan = inner, inner.duration, t_nan
        if many:
            self.__class__ = RowsMany

    def sample(self, t):
        p, v = self.inner.sample(t)
        return p, (v * np.nan if t >= self.t_nan else v)


class RowsMany(Rows):
    def sample_many(self, t):
        rows = [self.sample(float(ti)) for ti in t]
        return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])


@pytest.mark.parametrize("many", [False, True])
def test_members_whose_path_turns_non_finite_fail_as_their_runs_alone(many):
    """A path of one's own that gives nan fails its run where it does (a chunk of rows at
    its first step), saying so, in a batch as alone."""

    def make(i):
        exp = build_experiment(trep_r(0.5))
        exp.path = Rows(exp.path, 0.1005 + 0.1 * i, many)
        return exp

    alone, _ = both_ways(make)
    assert all(isinstance(a, SimulationError) for a in alone)
    ends = [a.trajectory.count for a in alone]
    assert ends == ([0, 200, 200, 400] if many else [101, 201, 301, 401])
    assert "gave a reference that is not finite" in str(alone[0])


def test_guarded_members_without_a_command_at_their_first_step_keep_their_columns_order():
    """Every member's command nan from the start: each diverges at step 0 with the
    guard's diagnostic first among its columns, as alone (where the guard acted on no
    step)."""

    def make(i):
        exp = build_experiment(trep_r(0.1, **{"gains.K": 8.0 + i}))
        exp.path = NanLater(exp.path, 0.0)
        return exp

    alone, _ = both_ways(make)
    assert all(tr.count == 1 and tr.diverged for tr in alone)
    assert list(alone[0].diagnostics)[0] == "limit_scale"


def test_members_driven_into_their_joint_limits_without_a_guard_equal_their_runs_alone(
    monkeypatch,
):
    """No guard, a fast circle: the servo's reference is cut at the software limits
    (``Servo.reference_rate``), the joints reach their end stops and the servo torque
    saturates; the batch does each as the member's simulator does."""
    recipes = [
        load_recipe(RECIPES / "trep_r_pinv_sc.yaml").with_overrides(
            {
                "resolver.joint_limits": False,
                "gains.g_b": g_b,
                "path.duration": 2.0,
                "simulation.duration": 1.6,
            }
        )
        for g_b in (20.0, 25.0, 30.0, 35.0)
    ]
    alone = [simulate(build_experiment(r)) for r in recipes]
    cut = []
    rate = Servo.reference_rate

    def counted(*args):
        cut.append(args)
        return rate(*args)

    monkeypatch.setattr(Servo, "reference_rate", staticmethod(counted))
    batched = simulate_batch([build_experiment(r) for r in recipes])
    for a, b in zip(alone, batched):
        assert_same_run(a, b, atol=0.0)
    assert all(tr.torque_saturated.any() for tr in alone)
    assert sum(tr.in_contact.any() for tr in alone) >= 3
    assert len(cut) > 100 and in_lockstep(batched)


def test_ctrl_c_in_a_batch_keeps_what_each_member_recorded_as_its_run_alone():
    """Ctrl-C (here from the progress callback at step 300) ends every member as
    interrupted, with the rows it recorded: those of its run interrupted there."""

    def ctrl_c():
        pressed = []

        def progress(step, steps):
            if step == 300 and not pressed:
                pressed.append(step)
                raise KeyboardInterrupt

        return progress

    recipes = [trep_r(0.5, **{"gains.K": 8.0 + i}) for i in range(MIN_BATCH)]
    alone = [simulate(build_experiment(r), progress=ctrl_c()) for r in recipes]
    batched = simulate_batch([build_experiment(r) for r in recipes], progress=ctrl_c())
    for a, b in zip(alone, batched):
        assert_same_run(a, b, atol=0.0)
        assert b.interrupted and b.count == 300
        assert b.reason == "interrupted by the user at t = 0.299 s"


class Shortened(Pinv):
    """Pinv that returns a command one joint short from t = 0.1 s on."""

    def solve(self, kin, v_ref, ref=None):
        res = super().solve(kin, v_ref, ref)
        if ref is not None and ref.t >= 0.1:
            return Resolution(res.dq[:-1], res.diagnostics)
        return res


def one_member_with(member: int, resolver_class):
    """``both_ways``'s ``make``: 0.3 s TREP-R runs, member ``member``'s resolver replaced."""

    def make(i):
        exp = build_experiment(trep_r(0.3))
        if i == member:
            exp.resolver = resolver_class()
        return exp

    return make


def test_a_command_of_the_wrong_shape_fails_that_member_as_its_run_alone():
    alone, batched = both_ways(one_member_with(2, Shortened))
    assert isinstance(batched[2], DimensionError)
    assert batched[2].trajectory.count == 100 and "shape (2,)" in str(batched[2])
    assert in_lockstep([batched[i] for i in (0, 1, 3)])


class ReturnsNone(Pinv):
    """Pinv that returns None from t = 0.1 s on."""

    def solve(self, kin, v_ref, ref=None):
        res = super().solve(kin, v_ref, ref)
        return None if ref is not None and ref.t >= 0.1 else res


def test_a_solve_that_returns_no_resolution_fails_that_member_as_its_run_alone():
    alone, batched = both_ways(one_member_with(1, ReturnsNone))
    assert isinstance(batched[1], ResolverError) and str(batched[1]) == str(alone[1])
    assert str(batched[1]) == (
        "resolver ReturnsNone.solve() returned NoneType; expected a trep_pin.Resolution "
        "(dq, diagnostics)"
    )
    assert batched[1].trajectory.count == 100 and batched[1].trajectory.status == "failed"
    assert in_lockstep([batched[i] for i in (0, 2, 3)])


def test_a_batch_whose_guards_are_all_of_their_own_reads_no_built_in_bounds():
    """Every member with a guard subclass: no built-in bounds to group, each guard's own
    ``enforce`` at every step."""
    sweep = load_recipe(RECIPES / "sweeps" / "trep_r_gains.yaml")
    riding = sweep.with_overrides({"simulation.duration": 0.3, "gains.g_b": 20.0, "gains.b_b": 3e8})

    def make(i):
        return own_guard(build_experiment(riding), (Halving, Narrow)[i % 2])

    _, batched = both_ways(make)
    assert in_lockstep(batched)


def test_a_guard_solve_over_the_batch_that_fails_leaves_each_member_to_its_guard(monkeypatch):
    """An SVD that does not converge in the guard over the batch: every member's command
    is its guard's, as alone."""

    def fails(*args):
        raise np.linalg.LinAlgError("SVD did not converge")

    sweep = load_recipe(RECIPES / "sweeps" / "trep_r_gains.yaml")
    recipes = [
        sweep.with_overrides({"simulation.duration": 0.6, "gains.g_b": g, "gains.b_b": 3e8})
        for g in (15.0, 20.0, 25.0, 30.0)
    ]
    alone = [simulate(build_experiment(r)) for r in recipes]
    monkeypatch.setattr(loop, "guard_rows", fails)
    batched = simulate_batch([build_experiment(r) for r in recipes])
    for a, b in zip(alone, batched):
        assert_same_run(a, b, atol=0.0)
    assert all(tr.limited.any() for tr in alone)


def test_two_joints_and_a_task_of_one_row_equal_their_runs_alone():
    """TREP-R with joint 3 locked and the tip's x alone (n = 2, m = 1, J_vs square): the
    null vector of J by its cofactors over the batch, as alone."""
    line = trep_r(
        0.3,
        **{
            "robot.locked_joints": {"joint3": -1.047},
            "robot.task.axes": ["x"],
            "initial.q_deg": [139, -53],
            "path": {"type": "line", "end": [0.02], "duration": 0.5},
        },
    )

    def make(i):
        return build_experiment(line.with_overrides({"gains.K": 8.0 + i}))

    assert (make(0).robot.n, make(0).robot.m) == (2, 1)
    _, batched = both_ways(make)
    assert in_lockstep(batched) and all(tr.completed for tr in batched)


def one_at_a_time(path):
    """``path`` as a subclass that changes ``reference`` only: asked one time at a time."""
    cls = type(path)
    path.__class__ = type(f"OneAtATime{cls.__name__}", (cls,), {"reference": cls.reference})
    return path


def test_an_oriented_task_whose_path_gives_one_row_at_a_time_equals_its_runs_alone():
    """The Panda's 6-D pose task with a path asked one time at a time: the batch gathers
    each member's orientation references as its run alone asks them."""
    base = arm_recipe("panda_pinv_sc", 0.1)

    def make(i):
        exp = build_experiment(base.with_overrides({"gains.K": 8.0 + i}))
        exp.path = one_at_a_time(exp.path)
        return exp

    assert many_rows(make(0).path, oriented=True) is None
    _, batched = both_ways(make)
    assert in_lockstep(batched)


class Failing(Pinv):
    """Pinv that raises at t = 0.05 s."""

    def solve(self, kin, v_ref, ref=None):
        if ref is not None and ref.t >= 0.05:
            raise RuntimeError("broken")
        return super().solve(kin, v_ref, ref)


@pytest.mark.parametrize("count", [MIN_BATCH - 1, MIN_BATCH + 1])
def test_a_run_that_raises_at_its_start_or_on_its_way_is_handed_back_as_alone(count):
    """A pose task given a path without orientation (raised before the first step) and a
    resolver that raises on its way: in a batch and below its size (runs alone), each
    member's exception is its run's, with what it recorded."""
    base = arm_recipe("panda_pinv_sc", 0.1)

    def make(i):
        exp = build_experiment(base.with_overrides({"gains.K": 8.0 + i}))
        if i == 0:
            exp.path = Hold(np.zeros(3), 1.0)
        if i == 1:
            exp.resolver = Failing()
        return exp

    _, batched = both_ways(make, count=count)
    assert isinstance(batched[0], DimensionError) and "orientation reference" in str(batched[0])
    assert isinstance(batched[1], RuntimeError) and batched[1].trajectory.count == 50
    assert all(tr.completed for tr in batched[2:])


def test_members_with_their_own_masses_limits_and_start_equal_their_runs_alone():
    """Each member on its own model: the planar 4R on bases of four masses, with joint
    limits and start configurations of its own (servo gains, end stops and the guard's
    bounds per member)."""
    base = load_recipe(RECIPES / "planar_4r_pinv_sc.yaml").with_overrides(
        {"simulation.duration": 0.401}  # an odd number of steps, and the last state's row
    )
    changes = [
        {"robot.mount.mass": 0.5},
        {"robot.mount.mass": 1.2, "robot.joint_limits": {"joint2": [-1.0, -0.5]}},
        {"robot.mount.mass": 2.0, "initial.q_deg": [112, -36, -38, -22]},
        {"robot.mount.mass": 0.8, "robot.joint_limits": {"joint4": [-0.6, -0.2]}},
    ]

    def make(i):
        return build_experiment(base.with_overrides(changes[i]))

    alone, batched = both_ways(make)
    masses = [pin.computeTotalMass(make(i).robot.model) for i in range(4)]
    assert len(set(masses)) == 4 and in_lockstep(batched)
    assert alone[1].limited.any() and alone[3].limited.any() and not alone[0].limited.any()


def test_a_task_of_one_row_on_three_joints_rides_its_limits_as_alone():
    """TREP-R with the tip's x alone (m = 1, two null-space directions): the guard over the
    batch handles two rows and three joints only, so each member's guard acts by itself
    (at nearly every step here), as in its run alone."""
    sweep = load_recipe(RECIPES / "sweeps" / "trep_r_gains.yaml")
    line = {"type": "line", "end": [0.05], "duration": 0.5}

    def make(i):
        return build_experiment(
            sweep.with_overrides({"simulation.duration": 0.3, "gains.g_b": 15.0 + 5.0 * i,
                                  "gains.b_b": 3e8, "robot.task.axes": ["x"], "path": line})
        )  # fmt: skip

    alone, batched = both_ways(make)
    assert make(0).robot.m == 1 and all(tr.limited.any(axis=1).sum() > 250 for tr in alone)
    assert in_lockstep(batched)


@pytest.mark.parametrize(
    "shape",
    [
        {"robot.task.axes": ["x", "y", "rz"]},  # n = m = 3
        {"robot.locked_joints": {"joint3": -1.047}, "initial.q_deg": [139, -53]},  # n = m = 2
    ],
    ids=["three_rows_three_joints", "two_rows_two_joints"],
)
def test_square_arms_riding_their_limits_are_guarded_one_by_one_as_alone(shape):
    """No null space (pinv on n = m): the guard over the batch does not take these shapes;
    each member's guard acts by itself, at nearly every step of a circle run in 0.3 s."""
    fast = {"resolver.name": "pinv", "resolver.params": {}, "path.duration": 0.3}

    def make(i):
        return build_experiment(trep_r(0.3, **{**fast, **shape, "gains.K": 8.0 + i}))

    alone, batched = both_ways(make)
    assert make(0).robot.n == make(0).robot.m
    assert all(tr.limited.any(axis=1).sum() > 250 for tr in alone) and in_lockstep(batched)


def test_a_batch_of_one_member_left_over_by_the_batch_size_is_its_run_alone():
    """Five runs in batches of four: the last batch holds one member."""

    def make(i):
        return build_experiment(trep_r(0.2, **{"gains.K": 8.0 + i}))

    _, batched = both_ways(make, count=5, batch_size=4)
    assert in_lockstep(batched[:4]) and not in_lockstep(batched)


class CtrlCOnce(Pinv):
    """Pinv whose run is interrupted (Ctrl-C) at t = 0.1 s, once in all."""

    pressed: list = []

    def solve(self, kin, v_ref, ref=None):
        if ref is not None and ref.t >= 0.1 and not CtrlCOnce.pressed:
            CtrlCOnce.pressed.append(ref.t)
            raise KeyboardInterrupt
        return super().solve(kin, v_ref, ref)


@pytest.mark.parametrize(
    "how", ["batches", "alone first", "small group"], ids=lambda s: s.replace(" ", "-")
)
def test_ctrl_c_starts_no_further_run(monkeypatch, how):
    """Ctrl-C in one run of ``simulate_batch`` (its batch, or a run that goes alone) ends it
    as interrupted and starts no run after it: those not started come back interrupted,
    without rows, saying so, as a sweep's or ``trep-pin run``'s later runs are not
    started; a second Ctrl-C is not needed for each batch."""
    monkeypatch.setattr(CtrlCOnce, "pressed", [])
    count, size, rk4 = {"batches": (8, 4, 0), "alone first": (6, 4, 2), "small group": (3, 4, 0)}[
        how
    ]

    def make(i):
        r = trep_r(0.3, **{"gains.K": 8.0 + i})
        if i < rk4:  # run alone, before the batch
            r = r.with_overrides({"simulation.integrator": "rk4"})
        exp = build_experiment(r)
        if i == 0:
            exp.resolver = CtrlCOnce()
        return exp

    exps = [make(i) for i in range(count)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LockstepWarning)
        out = simulate_batch(exps, batch_size=size)
    assert CtrlCOnce.pressed == [pytest.approx(0.1)]
    CtrlCOnce.pressed.clear()
    first = simulate(make(0))  # the run alone, interrupted as in the batch
    assert first.interrupted and first.count == 100
    assert_same_run(first, out[0], atol=0.0)
    ran = {"batches": 4, "alone first": 1, "small group": 1}[how]
    for tr in out[1:ran]:  # the batch's other members, interrupted at the same step
        assert (tr.status, tr.reason, tr.count) == (first.status, first.reason, first.count)
    for tr in out[ran:]:
        assert tr.interrupted and tr.count == 0 and tr.t.shape == (0,), tr.reason
        assert tr.reason == "not started: interrupted by the user before its turn"


def test_ctrl_c_between_runs_keeps_the_runs_done_and_starts_no_other(monkeypatch):
    """A Ctrl-C that comes outside any run's loop (here as a batch's members are set up,
    after two runs alone) loses nothing: the runs done are returned, the others are
    interrupted without rows."""
    import trep_pin.batch as batch

    def make(i):
        r = trep_r(0.2, **{"gains.K": 8.0 + i})
        return build_experiment(r.with_overrides({"simulation.integrator": "rk4"}) if i < 2 else r)

    def ctrl_c(exp):
        raise KeyboardInterrupt

    alone = [simulate(make(i)) for i in range(2)]
    monkeypatch.setattr(batch, "prepare", ctrl_c)
    with pytest.warns(LockstepWarning, match="rk4"):
        out = simulate_batch([make(i) for i in range(2 + MIN_BATCH)])
    for a, b in zip(alone, out):
        assert b.completed
        assert_same_run(a, b, atol=0.0)
    for tr in out[2:]:
        assert tr.interrupted and tr.count == 0
        assert tr.reason == "not started: interrupted by the user before its turn"


def test_members_with_their_own_substeps_step_as_alone():
    """Members with 1, 2 and 3 verlet sub-steps a period in one batch (each count's
    members stepped together, once), two of them on a fast circle without a guard that
    takes them to their stops and effort limits (those periods by their simulators, the
    others of their count over the batch): each the run alone."""
    counts = [3, 1, 2, 2, 1, 3]  # the first member's not the smallest nor the only one
    fast = {1: 25.0, 2: 30.0}  # member -> g_b of the fast circle

    def make(i):
        r = trep_r(1.6, **{"simulation.substeps": counts[i]})
        if i in fast:
            r = r.with_overrides(
                {"resolver.joint_limits": False, "gains.g_b": fast[i], "path.duration": 2.0}
            )
        return build_experiment(r)

    alone, batched = both_ways(make, count=len(counts))
    assert in_lockstep(batched)
    for i in fast:
        assert alone[i].in_contact.any() or alone[i].torque_saturated.any()
    # the sub-steps matter: the runs of one count differ from those of another
    assert np.abs(alone[0].xi - alone[3].xi).max() > 1e-9


def test_clean_runs_take_the_fast_path():
    """A batch's members are stepped over the batch (``BatchPhysics._verlet``), not each by
    its own simulator, where nothing asks for it (no stop within reach, no torque at its
    limit the period before), and their servo references are cut at the limits only near
    them: on clean runs of the paper's circle (1, 2 and 3 sub-steps a period, limits
    centred and off centre), at every step. The results cannot tell (the simulator's step and the cut give the same
    numbers): a wrong fast path that sent members to their simulators would only be slow."""
    from trep_pin.batch.physics import BatchPhysics

    calls, cuts = [], []
    own, cut = BatchPhysics._alone, Servo.reference_rate

    def counted(self, b, dq_cmd, M_ii):
        calls.append(b)
        return own(self, b, dq_cmd, M_ii)

    def counted_cut(*args):
        cuts.append(args)
        return cut(*args)

    substeps = [1, 2, 3, 1, 2]
    # limits off centre (a stop's test that forgot the mid-range would misplace them)
    limits = {"joint1": [-0.5, 3.1], "joint2": [-2.9, 1.0], "joint3": [-2.9, 1.2]}
    recipes = [
        trep_r(1.0, **{"gains.K": 8.0 + i, "simulation.substeps": n}).with_overrides(
            {"robot.joint_limits": limits} if i % 2 else {}
        )
        for i, n in enumerate(substeps)
    ]
    alone = [simulate(build_experiment(r)) for r in recipes]
    for tr in alone:  # clean: never at a stop or an effort limit
        assert tr.completed and not tr.in_contact.any() and not tr.torque_saturated.any()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(BatchPhysics, "_alone", counted)
        mp.setattr(Servo, "reference_rate", staticmethod(counted_cut))
        batched = simulate_batch([build_experiment(r) for r in recipes])
    for a, b in zip(alone, batched):
        assert_same_run(a, b, atol=0.0)
    assert calls == [] and cuts == []


def test_an_integrator_named_at_run_time_runs_in_lockstep():
    """``integrator`` is compared by value: a name built at run time (as a recipe's text
    gives it) is the batch's ``verlet``."""
    name = "".join(["ver", "let"])

    def make(i):
        return build_experiment(trep_r(0.2, **{"simulation.integrator": name, "gains.K": 9 + i}))

    with warnings.catch_warnings():
        warnings.simplefilter("error", LockstepWarning)
        _, batched = both_ways(make)
    assert in_lockstep(batched)


class Ordered(Pinv):
    """Pinv with two diagnostics, in the order its parameter says."""

    def __init__(self, first: str = "a"):
        self.first = first

    def solve(self, kin, v_ref, ref):
        res = super().solve(kin, v_ref, ref)
        d = {"a": 1.0, "b": 2.0} if self.first == "a" else {"b": 2.0, "a": 1.0}
        return Resolution(res.dq, d)


def test_each_member_keeps_the_order_of_its_diagnostics():
    """A member whose resolver names its diagnostics in another order than the others had
    its columns in the batch's order (the CSV's columns of a sweep point and of the run
    alone differed); each member now keeps its own."""

    def make(i):
        exp = build_experiment(trep_r(0.1))
        exp.resolver = Ordered("b" if i == 3 else "a")
        return exp

    alone, batched = both_ways(make)
    assert list(batched[3].diagnostics) == ["limit_scale", "b", "a"]
    assert list(batched[0].diagnostics) == ["limit_scale", "a", "b"]
    assert in_lockstep(batched)


def test_a_resolver_whose_object_replaces_solve_is_solved_by_it():
    """A Pinv whose solve() is set on the object: the batch took its batched pinv, the
    replaced solve never called, every command twice the member's own."""

    def make(i):
        exp = build_experiment(trep_r(0.2, **{"resolver.name": "pinv", "resolver.params": {}}))
        pinv = exp.resolver.solve
        exp.resolver.solve = lambda kin, v_ref, ref: Resolution(0.5 * pinv(kin, v_ref, ref).dq)
        return exp

    alone, batched = both_ways(make)
    assert np.nanmax(np.abs(alone[0].dq_res)) > 0.0


def test_a_simulator_that_replaces_a_method_runs_alone():
    def make(i):
        exp = build_experiment(trep_r(0.1))
        step = exp.simulator.step
        exp.simulator.step = lambda dq, M_ii: step(0.5 * dq, M_ii)
        return exp

    both_ways(make, warns="a Simulator with a method of its own \\(step\\)")


def test_one_experiment_or_its_parts_given_twice_is_refused():
    """The same experiment four times (or two sharing a resolver) stepped together shared
    its state, where runs one after another reset it: different results, no warning."""

    exp = build_experiment(trep_r(0.1))
    with pytest.raises(SimulationError, match="experiments 0 and 1 share one experiment object"):
        simulate_batch([exp] * 4)
    a, b, c = (build_experiment(trep_r(0.1)) for _ in range(3))
    c.resolver = a.resolver
    with pytest.raises(SimulationError, match="experiments 0 and 2 share one resolver object"):
        simulate_batch([a, b, c])
    assert all(not isinstance(x, BaseException) for x in simulate_batch([a, b]))


def test_a_numpy_integer_is_a_batch_size():
    exps = [build_experiment(trep_r(0.1)) for _ in range(4)]
    out = simulate_batch(exps, batch_size=np.arange(8)[4])
    assert all(not isinstance(x, BaseException) for x in out) and in_lockstep(out)


class LateKey(Pinv):
    """Pinv with a diagnostic from its sixth step on."""

    def reset(self):
        self.calls = 0

    def solve(self, kin, v_ref, ref):
        self.calls += 1
        res = super().solve(kin, v_ref, ref)
        return Resolution(res.dq, {"late": 1.0} if self.calls > 5 else {})


class BreaksAtSix(LimitGuard):
    def enforce(self, kin, dq):
        self.calls = getattr(self, "calls", 0) + 1
        if self.calls == 6:
            raise RuntimeError("guard broken")
        return super().enforce(kin, dq)


def test_a_member_whose_guard_raises_where_its_resolver_names_a_new_diagnostic_has_no_column():
    """Its run alone stops before it records that step's diagnostics, so it has no column
    of the new name; the batch made it one (all nan) while making columns in the member's
    own order, before the guard's error."""

    def make(i):
        exp = build_experiment(trep_r(0.1))
        exp.resolver = LateKey()
        return own_guard(exp, BreaksAtSix) if i == 2 else exp

    alone, batched = both_ways(make)
    assert list(alone[2].trajectory.diagnostics) == ["limit_scale"]
    assert list(batched[0].diagnostics) == ["limit_scale", "late"]
