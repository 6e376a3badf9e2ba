"""Lockstep batches (trep_pin.batch): each run's trajectory is the one it records alone."""

from __future__ import annotations

import numpy as np
import pytest
from lockstep import (
    RECIPES,
    arm_recipe,
    assert_same_run,
    in_lockstep,
    runs_both_ways,
    trep_r,
)

from trep_pin import SimulationError, build_experiment, load_recipe, simulate
from trep_pin.batch import MIN_BATCH, LockstepWarning, check_batch_size, simulate_batch
from trep_pin.batch.kinematics import KinematicsBatch
from trep_pin.batch.resolvers import batched_form
from trep_pin.paths import ReferencePath
from trep_pin.resolvers import Pinv, Resolution


def test_members_with_their_own_parameters_equal_their_runs_alone():
    """Gains, resolver parameters, base stiffness and damping, start, noise seed, path."""
    recipes = [
        trep_r(),
        trep_r(**{"gains.K": 14.0, "gains.g_b": 25.0}),
        trep_r(**{"resolver.params.lam": 1e-4, "robot.base.stiffness": 150.0}),
        trep_r(**{"robot.base.damping": 1.0, "initial.xi_offset": [0.002]}),
        trep_r(**{"simulation.sensor_noise.deflection": 1e-4, "simulation.sensor_noise.seed": 3}),
        trep_r(**{"path.radius": 0.06, "resolver.params.mode": "proportional"}),
        trep_r(**{"resolver.name": "pinv", "resolver.params": {}}),
    ]
    alone, batched = runs_both_ways(recipes, batch_size=4)  # two batches
    assert all(tr.completed for tr in alone)
    assert in_lockstep(batched[:4]) and in_lockstep(batched[4:])


def test_members_with_a_relative_lam_take_it_from_their_own_start():
    """``lam_rel`` multiplies each member's |det J_vs| at its own start: members whose
    starts differ run with different lambdas, each the one it takes alone."""
    rel = {"resolver.params": {"mode": "damped", "lam_rel": 0.3}}
    recipes = [
        trep_r(**rel),
        trep_r(**rel, **{"initial.q_deg.1": -50}),
        trep_r(**{"resolver.params": {"mode": "damped", "lam_rel": 0.1}}),
        trep_r(),
    ]
    alone = [build_experiment(r) for r in recipes]
    trs = [simulate(e) for e in alone]
    batched = [build_experiment(r) for r in recipes]
    for a, b in zip(trs, simulate_batch(batched)):
        assert_same_run(a, b, atol=0.0)
    lams = [e.resolver.resolved().get("lam") for e in batched]
    assert lams == [e.resolver.resolved().get("lam") for e in alone]
    assert lams[0] != lams[1] and lams[3] is None  # the last one's lam is absolute
    dets = [abs(e.robot.kinematics(e.xi_eq, e.q0, e.xi_eq).det_Jvs) for e in alone[:3]]
    assert lams[:3] == pytest.approx([0.3 * dets[0], 0.3 * dets[1], 0.1 * dets[2]], rel=1e-9)


def test_a_member_that_diverges_leaves_the_batch_with_its_reason():
    """The shipped sweep's pumping corner (b_b < 0) diverges at 0.7 s."""
    sweep = load_recipe(RECIPES / "sweeps" / "trep_r_gains.yaml")
    recipes = [
        sweep.with_overrides({"simulation.duration": 1.0, "gains.g_b": g, "gains.b_b": b})
        for g, b in ((30.0, -1e8), (10.0, 1e8), (30.0, 3e7), (20.0, 1e7))
    ]
    alone, batched = runs_both_ways(recipes)
    assert in_lockstep(batched)
    assert batched[0].diverged and batched[0].reason.startswith("base deflection")
    assert batched[0].count < batched[1].count and batched[1].completed


def test_the_full_paper_run_is_bit_for_bit_the_run_alone():
    recipes = [trep_r(8.0, **{"gains.g_b": g}) for g in (10.0, 20.0, 5.0, 30.0)]
    alone = [simulate(build_experiment(r)) for r in recipes]
    batched = simulate_batch([build_experiment(r) for r in recipes])
    assert in_lockstep(batched)
    for a, b in zip(alone, batched):
        assert_same_run(a, b, atol=0.0)


class Halved(Pinv):
    """A resolver of one's own (no batched form): run member by member."""

    def solve(self, kin, v_ref, ref):
        return Resolution(0.5 * super().solve(kin, v_ref, ref).dq, {"half": 0.5})


class Huge(Pinv):
    """Commands of 1e300 rad/s from 0.05 s on: the guard takes their direction."""

    def solve(self, kin, v_ref, ref):
        dq = super().solve(kin, v_ref, ref).dq
        return Resolution(dq * 1e300 if ref.t >= 0.05 else dq, {})


class Failing(Pinv):
    def solve(self, kin, v_ref, ref):
        if ref.t >= 0.05:
            raise RuntimeError("broken")
        return super().solve(kin, v_ref, ref)


def test_pinv_sc_in_its_projector_form_and_the_other_laws_equal_their_runs_alone():
    """Members of forms the batch has no batched form of (direction-wise pinv_sc, the laws
    from the literature) mixed with batched ones: each as alone."""
    recipes = [
        trep_r(**{"resolver.params.form": "projector", "resolver.params.lam": 1e-3}),
        trep_r(),
        trep_r(**{"resolver.name": "wpinv", "resolver.params": {"lam": 1e-3}}),
        trep_r(**{"resolver.name": "exact_dls", "resolver.params": {"epsilon": 3e-3}}),
        trep_r(**{"resolver.name": "rns", "resolver.params": {}}),
    ]
    alone, _ = runs_both_ways(recipes, batch_size=5)
    assert all(tr.completed for tr in alone)


def test_resolvers_without_a_batched_form_and_other_integrators_run_as_alone():
    exps = [build_experiment(trep_r(0.2)) for _ in range(5)]
    exps[0].resolver = Halved()
    exps[2].simulator.integrator = "rk4"  # the batch steps verlet: this one runs alone
    alone = [simulate(build_experiment(trep_r(0.2))) for _ in range(5)]
    ref0 = build_experiment(trep_r(0.2))
    ref0.resolver = Halved()
    alone[0] = simulate(ref0)
    ref2 = build_experiment(trep_r(0.2))
    ref2.simulator.integrator = "rk4"
    alone[2] = simulate(ref2)
    with pytest.warns(LockstepWarning, match=r"runs with integrator 'rk4' \(the batch steps"):
        batched = simulate_batch(exps)
    for a, b in zip(alone, batched):
        assert_same_run(a, b)
    assert "half" in alone[0].diagnostics
    assert in_lockstep([batched[i] for i in (0, 1, 3, 4)]) and not in_lockstep(batched)


def test_members_whose_commands_overflow_the_guard_equal_their_runs_alone():
    """The guard over the batch scales a command too large for floats as LimitGuard does."""
    exps = [build_experiment(trep_r(0.2)) for _ in range(4)]
    ref = build_experiment(trep_r(0.2))
    exps[1].resolver, ref.resolver = Huge(), Huge()
    alone = simulate(ref)
    batched = simulate_batch(exps)
    assert_same_run(alone, batched[1])
    late = alone.t >= 0.05
    assert np.abs(alone.dq_cmd[late][:-1]).max() > 1.0  # moving at its bounds, not frozen


def test_an_error_in_a_members_resolver_fails_that_member_only():
    exps = [build_experiment(trep_r(0.2)) for _ in range(4)]
    exps[1].resolver = Failing()
    out = simulate_batch(exps)
    assert isinstance(out[1], RuntimeError) and out[1].trajectory.failed
    assert out[1].trajectory.reason == "RuntimeError at t = 0.050 s: broken"
    assert out[1].trajectory.count == 50
    assert out[0].completed and out[2].completed and in_lockstep([out[0], out[2], out[3]])


def test_panda_members_equal_their_runs_alone():
    base = arm_recipe("panda_pinv_sc", 0.1)
    variants = [{"gains.g_b": 400.0 - 100.0 * i, "gains.K": 10.0 - i} for i in range(4)]
    _, batched = runs_both_ways([base.with_overrides(v) for v in variants])
    assert in_lockstep(batched)


def noisy(recipe, sigma, seed):
    return recipe.with_overrides({"simulation.sensor_noise.deflection": sigma,
                                  "simulation.sensor_noise.seed": seed})  # fmt: skip


def test_members_with_sensor_noise_draw_their_runs_noise():
    """Each noisy member's noise is its run's, step by step over several blocks of draws
    (500 steps), whichever members are noisy, with the guard acting (g_b = 40) and a
    clean member between them: bit for bit on TREP-R (k = 1)."""
    recipes = [noisy(trep_r(0.5), 1e-4, 0), trep_r(0.5), noisy(trep_r(0.5), 3e-5, 1),
               noisy(trep_r(0.5, **{"gains.g_b": 40.0}), 2e-4, 0)]  # fmt: skip
    alone = [simulate(build_experiment(r)) for r in recipes]
    batched = simulate_batch([build_experiment(r) for r in recipes])
    assert in_lockstep(batched)
    for a, b in zip(alone, batched):
        assert_same_run(a, b, atol=0.0)
    # the noise reaches the resolver: the same member without it runs differently
    assert not np.array_equal(alone[0].dq_res, simulate(build_experiment(trep_r(0.5))).dq_res)
    assert alone[3].limited.any() and not alone[0].limited.any()  # the guard acted


@pytest.mark.parametrize("name", ["xarm7_pinv_sc", "planar_4r_pinv_sc"])
def test_noisy_members_with_a_turning_base_or_two_base_coordinates(name):
    """The xArm7's base turns about y under a 6-D task (the noise turns the measured tip);
    the 4R's base moves along x and y (k = 2)."""
    base = arm_recipe(name, 0.25)
    recipes = [noisy(base, 1e-4 * (i + 1), i) for i in range(3)] + [base]
    _, batched = runs_both_ways(recipes)
    assert in_lockstep(batched)


@pytest.mark.parametrize("mode", ["damped", "constant", "proportional"])
def test_the_square_form_with_two_base_coordinates_equals_its_runs_alone(mode):
    """The 4R on its x-y base (n = m + k = 4): pinv_sc's batched square form, b_b
    adj(J_vs)[:, m:] w, for each mode that has one (exact runs alone)."""
    base = load_recipe(RECIPES / "planar_4r_pinv_sc.yaml").with_overrides(
        {"simulation.duration": 0.3, "resolver.params": {"mode": mode}})  # fmt: skip
    exp = build_experiment(base)
    assert (exp.robot.n, exp.robot.m, exp.robot.k) == (4, 2, 2)
    assert batched_form(exp.resolver) == f"pinv_sc:square:{mode}"
    recipes = [base.with_overrides({"gains.g_b": 2.0 * i + 1.0}) for i in range(4)]
    _, batched = runs_both_ways(recipes)
    assert in_lockstep(batched)


@pytest.mark.parametrize("mode", ["exact", "constant", "proportional", "damped"])
def test_the_cofactor_form_in_each_mode_equals_its_runs_alone(mode):
    """TREP-R (n - m = k = 1): pinv_sc's batched cofactor form, b_b w n_b, in each mode of
    b_b, members with their own g_b."""
    recipes = [
        trep_r(**{"resolver.params": {"mode": mode}, "gains.g_b": 5.0 + 5.0 * i}) for i in range(4)
    ]
    assert batched_form(build_experiment(recipes[0]).resolver) == f"pinv_sc:cofactor:{mode}"
    _, batched = runs_both_ways(recipes)
    assert in_lockstep(batched)


@pytest.mark.parametrize(
    "n, m, k, form",
    [(3, 2, 1, "cofactor"), (7, 6, 1, "cofactor"), (2, 1, 1, "cofactor"), (4, 2, 2, "square"),
     (6, 3, 3, "square"), (5, 2, 1, ""), (7, 3, 1, ""), (7, 2, 1, ""), (4, 2, 1, ""),
     (2, 2, 1, ""), (3, 3, 1, ""), (3, 2, 2, "")],
)  # fmt: skip
def test_the_batched_form_of_pinv_sc_follows_the_arms_redundancy(n, m, k, form):
    """Cofactor where n - m = k = 1, square where n = m + k, none elsewhere (n % m = 1 is
    not n - m = 1)."""
    from types import SimpleNamespace

    from trep_pin.resolvers import PinvSC

    res = PinvSC()
    res.robot = SimpleNamespace(n=n, m=m, k=k)
    assert batched_form(res) == (f"pinv_sc:{form}:{res.mode}" if form else "")


def test_the_batched_solves_flag_their_singular_members():
    """solve_rows (closed forms for 1 x 1 and 2 x 2, LU beyond, more members than rows):
    each regular member's solution that of trep_pin.linalg.solve to the last bit, each
    singular one flagged to be solved alone."""
    from trep_pin import linalg
    from trep_pin.batch.resolvers import solve_rows

    rng = np.random.default_rng(0)
    for n in (1, 2, 3):
        A = rng.normal(size=(5, n, n))
        A = A @ A.transpose(0, 2, 1) + np.eye(n)
        A[3] = 0.0
        y = rng.normal(size=(5, n))
        x, bad = solve_rows(A, y)
        assert bad.tolist() == [False, False, False, True, False]
        for i in (0, 1, 2, 4):
            np.testing.assert_array_equal(x[i], linalg.solve(A[i], y[i]))


@pytest.mark.parametrize("mode", ["exact", "constant", "proportional", "damped"])
def test_solve_batch_takes_b_b_of_each_member_and_flags_a_singular_jacobian(mode):
    """The cofactor form's b_b is PinvSC.b_b_of at each member's det J_vs (here 0, 1,
    -1 and a run's own), and a member whose J J^T is singular is left to its resolver."""
    from trep_pin.batch.members import Members, prepare
    from trep_pin.batch.resolvers import solve_batch

    exps = [build_experiment(trep_r(**{"resolver.params.mode": mode})) for _ in range(4)]
    for e in exps:
        prepare(e)
    mem = Members(exps)
    act = np.arange(4)
    kin = mem.kinematics(act, mem.phys.x, mem.xi_eq)
    det = np.array([0.0, 1.0, -1.0, kin.det_Jvs[3]])
    J = kin.J.copy()
    J[2] = 0.0
    kin = kin._replace(det_Jvs=det, J=J)
    ((key, rows, resolvers, constants),) = mem.forms(act)
    with np.errstate(invalid="ignore"):  # mode exact: b_b = inf at det 0, times 0
        _, diags, bad = solve_batch(key, resolvers, kin, np.ones((4, 2)), constants)
    assert bad.tolist() == [False, False, True, False]
    assert diags["b_b"].tolist() == [r.b_b_of(d) for r, d in zip(resolvers, det.tolist())]
    with np.errstate(invalid="ignore"):  # the constants, computed when not given
        again = solve_batch(key, resolvers, kin, np.ones((4, 2)))
    assert again[1]["b_b"].tolist() == diags["b_b"].tolist() and again[2].tolist() == bad.tolist()


@pytest.mark.parametrize("mode", ["constant", "proportional", "damped"])
def test_solve_batch_leaves_singular_members_of_the_square_form_to_their_resolver(mode):
    """The 4R on its x-y base (square J_vs): a member at det J_vs = 0, or whose J is
    zero, is left to its resolver; the others are not, b_b is b_b_of at their det."""
    from trep_pin.batch.members import Members, prepare
    from trep_pin.batch.resolvers import solve_batch

    base = load_recipe(RECIPES / "planar_4r_pinv_sc.yaml").with_overrides(
        {"simulation.duration": 0.3, "resolver.params.mode": mode})  # fmt: skip
    exps = [build_experiment(base) for _ in range(5)]
    for e in exps:
        prepare(e)
    mem = Members(exps)
    act = np.arange(5)
    kin = mem.kinematics(act, mem.phys.x, mem.xi_eq)
    ((key, rows, resolvers, constants),) = mem.forms(act)
    _, _, first = solve_batch(key, resolvers, kin, np.ones((5, 2)), constants)
    if mode == "damped":  # the first step: each member's own solve fixes lam_rel's scale
        assert first.all()
        for j, r in enumerate(resolvers):
            r.lam_of(abs(float(kin.det_Jvs[j])))
    det = np.array([0.0, 1.0, -1.0, kin.det_Jvs[3], kin.det_Jvs[4]])
    J = kin.J.copy()
    J[4] = 0.0
    kin = kin._replace(det_Jvs=det, J=J, J_vs=np.concatenate((J, kin.H_bm), axis=1))
    assert key == f"pinv_sc:square:{mode}"
    _, diags, bad = solve_batch(key, resolvers, kin, np.ones((5, 2)), constants)
    assert bad.tolist() == [True, False, False, False, True]
    assert diags["b_b"].tolist() == [r.b_b_of(d) for r, d in zip(resolvers, det.tolist())]


ARM_RECIPES = sorted(p.stem for p in RECIPES.glob("*.yaml") if not p.stem.startswith("trep_r"))


@pytest.mark.parametrize("name", ARM_RECIPES)
def test_every_shipped_arm_in_a_batch_equals_its_runs_alone(name):
    """Each arm recipe (gravity on the base or the arm, locked joints, two or three base
    coordinates, oriented tasks, every form pinv_sc takes on them), four members with
    their own gains and one with sensor noise."""
    base = arm_recipe(name, 0.1)
    recipes = [base.with_overrides({"gains.K": 8.0 + i}) for i in range(3)] + [noisy(base, 1e-4, 1)]
    _, batched = runs_both_ways(recipes)
    assert in_lockstep(batched)


def test_batch_kinematics_are_the_robots():
    exp = build_experiment(trep_r(0.1))
    r = exp.robot
    rng = np.random.default_rng(0)
    q = exp.q0 + 0.3 * rng.standard_normal((5, r.n))
    xi = 1e-3 * rng.standard_normal((5, r.k))
    X = np.stack([r.full_q(a, b) for a, b in zip(xi, q)])
    bk = KinematicsBatch([r] * 5)(np.arange(5), X, np.zeros((5, r.k)))
    for j in range(5):
        one, batched = r.kinematics(xi[j], q[j]), bk.member(j)
        for field in one._fields:
            a, b = getattr(one, field), getattr(batched, field)
            assert np.array_equal(np.asarray(a), np.asarray(b)), field


@pytest.mark.parametrize("size", [0, -3, 2.5, True, "8", None])
def test_bad_batch_sizes_are_refused(size):
    with pytest.raises(SimulationError, match="batch size: expected a positive integer"):
        simulate_batch([build_experiment(trep_r(0.1))], batch_size=size)


def test_a_batch_beyond_memory_is_refused():
    exp = build_experiment(trep_r(8.0))
    with pytest.raises(SimulationError, match="more than half the memory available"):
        check_batch_size(10**9, exp)
    assert check_batch_size(8, exp) == 8


def test_a_batch_beyond_memory_is_refused_before_anything_runs():
    """Not even the runs that would run alone (another integrator) have started."""
    exps = [build_experiment(trep_r(8.0)) for _ in range(MIN_BATCH + 1)]
    exps[0].simulator.integrator = "rk4"
    with pytest.raises(SimulationError, match="more than half the memory available"):
        simulate_batch(exps, batch_size=10**9)
    assert all(e.simulator.steps == 0 for e in exps)


def test_a_few_runs_of_one_kind_run_alone():
    batched = simulate_batch([build_experiment(trep_r(0.1)) for _ in range(MIN_BATCH - 1)])
    assert not in_lockstep(batched)


class BrokenLater(ReferencePath):
    """The experiment's path, raising from t = 0.45 s on, one time at a time."""

    def __init__(self, inner):
        self.inner, self.duration = inner, inner.duration

    def sample(self, t):
        if t >= 0.45:
            raise RuntimeError("path broken")
        return self.inner.sample(t)


class BrokenLaterMany(BrokenLater):
    """The same, computing many rows at once (the loops ask it 200 steps at a time)."""

    def sample_many(self, t):
        if np.any(t >= 0.45):
            raise RuntimeError("path broken")
        return self.inner.sample_many(t)


@pytest.mark.parametrize(("cls", "t_fail"), [(BrokenLater, 0.45), (BrokenLaterMany, 0.4)])
def test_a_members_path_that_raises_fails_it_where_its_run_alone_fails(cls, t_fail):
    """A path of many rows at once is asked in the chunks of its run alone: an error fails
    the member at the chunk's first step, as alone; one time at a time, at that time."""

    def exps():
        out = [build_experiment(trep_r(0.6)) for _ in range(MIN_BATCH)]
        out[1].path = cls(out[1].path)
        return out

    with pytest.raises(RuntimeError, match="path broken") as alone:
        simulate(exps()[1])
    batched = simulate_batch(exps())
    assert isinstance(batched[1], RuntimeError)
    assert_same_run(alone.value.trajectory, batched[1].trajectory, atol=0.0)
    assert batched[1].trajectory.count == round(t_fail / 1e-3)
    assert batched[1].trajectory.reason == f"RuntimeError at t = {t_fail:.3f} s: path broken"
    assert all(batched[i].completed for i in (0, 2, 3))
    assert in_lockstep([batched[i] for i in (0, 2, 3)])


def test_runs_riding_their_limits_equal_their_runs_alone_with_the_guard_over_the_batch(
    monkeypatch,
):
    """High gains drive the joints to their speed limits: the guard acts at hundreds
    of steps, solved over the batch (batch.guard), and every member is its run alone."""
    import trep_pin.batch.loop as loop

    solved = []
    guard_rows = loop.guard_rows

    def counted(*args):
        out = guard_rows(*args)
        solved.append(int(out[2].sum()))
        return out

    monkeypatch.setattr(loop, "guard_rows", counted)
    sweep = load_recipe(RECIPES / "sweeps" / "trep_r_gains.yaml")
    recipes = [
        sweep.with_overrides({"simulation.duration": 2.0, "gains.g_b": g, "gains.b_b": b})
        for g, b in ((20.0, 3e8), (35.0, 5e8), (25.0, 2e8), (15.0, 5e8))
    ]
    alone = [simulate(build_experiment(r)) for r in recipes]
    batched = simulate_batch([build_experiment(r) for r in recipes])
    for a, b in zip(alone, batched):
        assert_same_run(a, b, atol=0.0)
    assert sum(solved) > 300
    assert all(tr.limited.any() for tr in alone)


def test_the_guard_over_the_batch_is_guard_command_row_by_row():
    """batch.guard against the solve of one command on random problems (one and two base
    coordinates, unlimited joints, commands far outside and just outside the bounds): the
    same command and scaling to the last bit where it says done (also where the null space
    is one joint alone: a line off the other joints); a rank-deficient J, a singular H_b and
    a line the bounds leave no point on are left to the guard."""
    from trep_pin.batch.guard import guard_rows
    from trep_pin.guard_solver import guard_command

    rng = np.random.default_rng(3)
    for k in (1, 2):
        B = 400
        J = rng.normal(size=(B, 2, 3))
        J[0, 1] = 2.0 * J[0, 0]  # rank 1
        H_bm = rng.normal(size=(B, k, 3))
        L = rng.normal(size=(B, k, k))
        H_b = L @ L.transpose(0, 2, 1) + np.eye(k)
        ub = rng.uniform(0.05, 2.0, (B, 3))
        lb = -rng.uniform(0.05, 2.0, (B, 3))
        lb[rng.random((B, 3)) < 0.1] = -np.inf
        ub[rng.random((B, 3)) < 0.1] = np.inf
        lb[1:40, 0] = ub[1:40, 0] = 0.3  # a joint that must move: past its stop's reach
        dq = rng.normal(0.0, 1.0, (B, 3)) * rng.choice([0.5, 3.0, 30.0], (B, 1))
        H_bm[40:60] = 0.0  # the null space does not move the base: no level 3 left
        dq[60:80, 1:] = 0.0  # one joint commanded: a vertex orthogonal to the task velocity
        dq[80:90] = np.minimum(np.maximum(0.0, lb[80:90]), ub[80:90])  # the hold command
        J[90:110, :, 2] = 0.0  # joint 2 does not move the tip: the null space is it alone
        lb[90:110], ub[90:110] = -1.0, 1.0
        dq[90:110] = rng.normal(0.0, 3.0, (20, 3))
        H_b[110:115] = 0.0  # singular: left to the guard (which raises, as its run does)
        lb[115:135, 0], ub[115:135, 0] = 0.1, 0.6  # joint 0 must move: its hold command is 0.1
        # joint 0 alone commanded (its vertex orthogonal to the task velocity to rounding),
        # joints 1 and 2 held at 0: that vertex must not count (it would give s = 0)
        dq[135:150] = 0.0
        dq[135:150, 0] = rng.choice([-3.0, 3.0], 15)
        lb[135:150, 1:] = ub[135:150, 1:] = 0.0
        dq[150:155] *= 1e12  # beyond ABSURD times the bounds: scaled whole by the guard
        x, s, done = guard_rows(J, H_bm, H_b, dq, lb, ub)
        assert not done[0] and done.sum() > 300 and done[40:110].all() and done[115:135].any()
        assert done[135:150].all() and (s[135:150] > 0.0).all()
        assert not done[110:115].any() and not done[150:155].any()
        # J of rank 1 to rounding (its second singular value at 1e-16 of the first, or 0):
        # below the rank tolerance, every one left to the guard
        J1 = rng.normal(size=(300, 2, 3))
        J1[:, 1] = rng.normal(size=(300, 1)) * J1[:, 0]
        wide = np.full((300, 3), 2.0)
        H1, Hb1 = rng.normal(size=(300, k, 3)), np.broadcast_to(np.eye(k), (300, k, k))
        _, _, done1 = guard_rows(J1, H1, Hb1, rng.normal(0.0, 3.0, (300, 3)), -wide, wide)
        assert not done1.any()
        for b in np.flatnonzero(done).tolist():
            x1, s1, _ = guard_command(J[b], H_bm[b], H_b[b], dq[b], lb[b], ub[b])
            assert np.array_equal(x[b], x1) and s[b] == s1, (k, b)
        for b in np.flatnonzero(~done[:110]).tolist():  # what guard_command does there holds
            x1, s1, _ = guard_command(J[b], H_bm[b], H_b[b], dq[b], lb[b], ub[b])
            assert np.all(x1 >= lb[b]) and np.all(x1 <= ub[b])


def test_members_with_different_guards_and_forms_as_the_batch_shrinks():
    """Members that ride their limits with guards of their own bounds (or none), next to a
    member without a batched form, while others diverge and leave the batch: the batch
    groups its members by form and by guard once per set of members, and each member is
    its run alone before and after the others leave."""
    sweep = load_recipe(RECIPES / "sweeps" / "trep_r_gains.yaml")
    riding = {"simulation.duration": 1.5, "gains.g_b": 20.0, "gains.b_b": 3e8}
    recipes = [
        sweep.with_overrides(riding),
        sweep.with_overrides({**riding, "resolver.joint_limits": {"horizon": 0.05}}),
        sweep.with_overrides({**riding, "resolver.joint_limits": {"velocity_scale": 0.8}}),
        sweep.with_overrides({**riding, "resolver.joint_limits": False}),
        sweep.with_overrides({**riding, "resolver.params.form": "projector"}),
        sweep.with_overrides({**riding, "gains.b_b": -3e8}),  # diverges at 0.86 s
        sweep.with_overrides({**riding, "gains.b_b": -1e8}),  # and the last one at 0.79 s
    ]
    alone, batched = runs_both_ways(recipes)
    ends = [tr.count for tr in alone]
    # the last member leaves first (the set's key then a prefix of the one before), then
    # one in the middle
    assert alone[5].diverged and alone[6].diverged and ends[6] < ends[5] < ends[0]
    assert all(alone[i].limited.any() for i in (0, 1, 2))
    assert not alone[3].limited.any()
    assert batched_form(build_experiment(recipes[4]).resolver) == ""
    assert in_lockstep(batched)
