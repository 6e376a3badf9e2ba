"""Joint limits as every resolver must respect them (trep_pin.limits).

The guard's claims are checked against independent computations written here:
a feasibility QP (quadprog) decides whether a task velocity is possible within
the bounds, and bisection on it gives the largest feasible scaling.
"""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
import quadprog
from conftest import ROOT, make_trep_r, robot_data_file

from trep_pin import (
    GuardedCommand,
    JointLimits,
    LimitGuard,
    RecipeError,
    Resolution,
    Resolver,
    build_experiment,
    load_recipe,
    make_resolver,
    simulate,
)
from trep_pin.exceptions import JointLimitError, LimitError, SimulationError
from trep_pin.guard_solver import guard_command, max_scale
from trep_pin.limits import null_space_avoidance
from trep_pin.paths import Reference
from trep_pin.resolvers import Gains, available_resolvers, nullspace_projector, resolver_class
from trep_pin.robot import Robot

RECIPES = ROOT / "recipes"
JOINT1_170 = {"robot.joint_limits": {"joint1": [-2.967, 2.967]}}  # +-170 deg
UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"


# ------------------------------------------------------------ independent checks
def feasible(J, v, lb, ub) -> bool:
    """Whether some ``lb <= x <= ub`` has ``J x = v`` (a small QP; quadprog says no)."""
    n = J.shape[1]
    fl, fh = np.isfinite(lb), np.isfinite(ub)
    C = np.hstack((J.T, np.eye(n)[:, fl], -np.eye(n)[:, fh]))
    b = np.concatenate((v, lb[fl], -ub[fh]))
    try:
        quadprog.solve_qp(np.eye(n), np.zeros(n), C, b, J.shape[0])
    except ValueError:
        return False
    return True


def largest_scale(J, v, lb, ub) -> float:
    """The largest ``s`` in [0, 1] with ``s v`` feasible, by bisection on :func:`feasible`."""
    if feasible(J, v, lb, ub):
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if feasible(J, mid * v, lb, ub) else (lo, mid)
    return lo


def sns_scale(J, v, lb, ub) -> float:
    """The task scaling of Saturation in the Null Space (Flacco et al. 2015, Alg. 1-2).

    Greedy: saturate the most critical joint at its bound, solve the task with
    the others, keep the best scaling met until the free joints lose rank.
    """
    n = J.shape[1]
    free, dq_n, best = np.ones(n, bool), np.zeros(n), 0.0
    while True:
        Jw_pinv = np.linalg.pinv(J[:, free])
        a = np.zeros(n)
        a[free] = Jw_pinv @ v
        b = dq_n.copy()
        b[free] -= Jw_pinv @ (J @ dq_n)
        dq = a + b
        if np.all(dq >= lb - 1e-12) and np.all(dq <= ub + 1e-12):
            return 1.0
        scale = np.full(n, np.inf)
        for i in np.flatnonzero(free):
            room = (ub[i] if a[i] > 0 else lb[i]) - b[i]
            scale[i] = 1.0 if a[i] == 0 or room / a[i] >= 1 else max(room / a[i], 0.0)
        j = int(np.argmin(scale))
        best = max(best, float(scale[j]))
        free[j] = False
        dq_n[j] = ub[j] if dq[j] > ub[j] else lb[j]
        if np.linalg.matrix_rank(J[:, free]) < J.shape[0]:
            return best


def momentum_cost(kin, x, dq) -> float:
    e = kin.H_bm @ (x - dq)
    return float(e @ np.linalg.solve(kin.H_b, e))


def best_momentum_cost(kin, dq, s, lb, ub) -> float:
    """Level 3 alone, independently: min ||H_bm (x - dq)||_{H_b^-1} s.t. J x = s J dq, bounds."""
    n = kin.n
    P = kin.H_bm.T @ np.linalg.solve(kin.H_b, kin.H_bm) + 1e-10 * np.eye(n)
    a = P @ dq
    C = np.hstack((kin.J.T, np.eye(n), -np.eye(n)))
    b = np.concatenate((s * (kin.J @ dq), lb, -ub))
    x = quadprog.solve_qp(P, a, C, b, kin.m)[0]
    return momentum_cost(kin, x, dq)


# ---------------------------------------------------------------------- robots
def _trep_r() -> Robot:
    return make_trep_r()


def _planar_4r() -> Robot:  # mounted, n = 4, m = 2, k = 2 (k = n - m)
    return build_experiment(load_recipe(RECIPES / "planar_4r_pinv_sc.yaml")).robot


def _ur5() -> Robot:  # mounted, n = 6, m = 3, k = 2 (k < n - m: level 4 breaks ties)
    robot_data_file(UR5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build_experiment(load_recipe(RECIPES / "ur5_pinv_sc.yaml")).robot


ROBOTS = {"trep_r": _trep_r, "planar_4r": _planar_4r, "ur5": _ur5}


@pytest.fixture(scope="module", params=list(ROBOTS))
def robot(request) -> Robot:
    return ROBOTS[request.param]()


def random_case(robot, rng, spread=3.0):
    """A state inside the limits, one joint near a limit, and a command that may not fit."""
    q = rng.uniform(np.maximum(robot.q_min, -3.0), np.minimum(robot.q_max, 3.0))
    j = rng.integers(robot.n)
    if np.isfinite(robot.q_max[j]):
        q[j] = robot.q_max[j] - rng.uniform(0.0, 0.05)
    kin = robot.kinematics(rng.uniform(-1e-3, 1e-3, robot.k), q)
    return kin, rng.normal(0.0, spread, robot.n)


# ---------------------------------------------------------------------- bounds
def test_joint_limits_from_robot_read_zero_velocity_as_none(trep_r):
    lim = JointLimits.from_robot(trep_r)
    np.testing.assert_array_equal(lim.lower, trep_r.q_min)
    np.testing.assert_array_equal(lim.upper, trep_r.q_max)
    np.testing.assert_array_equal(lim.velocity, [6.0, 6.0, 6.0])
    trep_r.dq_max = np.array([6.0, 0.0, 6.0])
    assert JointLimits.from_robot(trep_r).velocity[1] == np.inf
    with pytest.raises(ValueError):
        lim.lower[0] = 0.0  # read-only
    with pytest.raises(LimitError, match="lower <= upper"):
        JointLimits([1.0], [0.0], [1.0])
    with pytest.raises(LimitError, match="positive velocity"):
        JointLimits([0.0], [1.0], [0.0])


def test_bounds_closed_form_and_exponential_approach():
    lim = JointLimits([-1.0, -np.inf], [1.0, np.inf], [2.0, np.inf])
    # with a margin the bounds approach the limit less it: (1 - 0.01 - 0.95) / 0.1
    margined = LimitGuard(lim, horizon=0.1, velocity_scale=0.5, margin=0.01)
    assert margined.bounds(np.array([0.95, 5.0]))[1][0] == pytest.approx(0.4)
    guard = LimitGuard(lim, horizon=0.1, velocity_scale=0.5, margin=0.0)  # the closed form
    lb, ub = guard.bounds(np.array([0.95, 5.0]))
    np.testing.assert_allclose(lb, [-1.0, -np.inf])  # velocity limit 2 x 0.5
    np.testing.assert_allclose(ub, [0.5, np.inf])  # (1 - 0.95) / 0.1
    lb, ub = guard.bounds(np.array([1.02, 0.0]))  # past the limit: back, not faster than 1
    assert ub[0] == pytest.approx(-0.2) and lb[0] == -1.0
    lb, ub = guard.bounds(np.array([3.0, 0.0]))
    assert lb[0] == ub[0] == -1.0
    # driven at its bound, the gap shrinks by (1 - dt/h) per period: never reached
    dt, q, gaps = 0.01, 0.0, []
    for _ in range(500):
        q += dt * guard.bounds(np.array([q, 0.0]))[1][0]
        gaps.append(1.0 - q)
    gaps = np.array(gaps)
    assert (gaps >= 0).all() and gaps[-1] < 1e-15
    # at the speed cap (1) until 0.1 from the limit (90 periods), then geometric
    np.testing.assert_allclose(gaps[:80], 1.0 - 0.01 * np.arange(1, 81))
    np.testing.assert_allclose(gaps[101:200] / gaps[100:199], 1.0 - dt / 0.1)


def test_guard_without_limits_and_bad_parameters():
    with pytest.raises(LimitError, match="no joint limits"):
        LimitGuard().bounds(np.zeros(3))
    for kw, key in (
        ({"horizon": 0.0}, "horizon"),
        ({"horizon": math.inf}, "horizon"),
        ({"velocity_scale": 0.0}, "velocity_scale"),
        ({"velocity_scale": 1.5}, "velocity_scale"),
        ({"horizon": True}, "horizon"),
        ({"margin": -1e-3}, "margin"),
        ({"margin": math.nan}, "margin"),
    ):
        with pytest.raises(LimitError) as info:
            LimitGuard(**kw)
        assert info.value.key == key
    assert repr(LimitGuard()) == "LimitGuard(horizon=0.05, velocity_scale=1.0, margin=0.0005)"


# ------------------------------------------------------------------ the guard
def test_within_bounds_the_command_is_returned_unchanged(trep_r, q0, rng):
    guard = LimitGuard().for_robot(trep_r)
    kin = trep_r.kinematics(np.zeros(1), q0)
    lb, ub = guard.bounds(q0)
    for _ in range(50):
        dq = rng.uniform(lb, ub)
        g = guard.enforce(kin, dq)
        assert isinstance(g, GuardedCommand)
        assert g.dq is dq and g.scale == 1.0 and not g.changed and not g.saturated.any()


@pytest.mark.parametrize("size", [1e300, -1e200, 1e101])
def test_a_command_too_large_for_floats_is_guarded_by_its_direction(trep_r, q0, size):
    """1e300 rad/s overflowed J dq: the guard sent 0 (the arm froze, 'saturated'); it sends
    what it sends for the same direction at a size floats hold."""
    guard = LimitGuard().for_robot(trep_r)
    kin = trep_r.kinematics(np.zeros(1), q0)
    direction = np.array([1.0, -0.5, 0.25])
    g = guard.enforce(kin, size * direction)
    ref = guard.enforce(kin, math.copysign(1e100, size) * direction)
    assert np.abs(g.dq).max() > 1.0 and np.isfinite(g.dq).all()
    np.testing.assert_allclose(g.dq, ref.dq, rtol=1e-9, atol=1e-12)
    lb, ub = guard.bounds(q0)
    assert np.all(g.dq >= lb) and np.all(g.dq <= ub)


def test_guarded_command_keeps_bounds_then_task_then_momentum(robot, rng):
    """Random states and commands: bounds never exceeded; J dq the command's task velocity
    whenever that is feasible, else scaled by the largest feasible factor; then the base
    momentum as close as the remaining freedom allows."""
    guard = LimitGuard().for_robot(robot)
    changed = scaled = 0
    for _ in range(80):
        kin, dq = random_case(robot, rng)
        lb, ub = guard.bounds(kin.q)
        g = guard.enforce(kin, dq)
        assert np.all(g.dq >= lb) and np.all(g.dq <= ub)
        v = kin.J @ dq
        s_ref = largest_scale(kin.J, v, lb, ub)
        assert g.scale == pytest.approx(s_ref, abs=1e-9)
        np.testing.assert_allclose(kin.J @ g.dq, g.scale * v, atol=1e-9 * np.abs(v).max())
        if not g.changed:
            assert g.dq is dq
            continue
        changed += 1
        scaled += g.scale < 1.0
        assert g.saturated.any() and np.all(g.dq[g.saturated] != dq[g.saturated])
        assert np.all(
            (g.dq[g.saturated] == lb[g.saturated]) | (g.dq[g.saturated] == ub[g.saturated])
        )
        if g.scale == 1.0:  # (below 1 the task leaves about a point)
            best = best_momentum_cost(kin, dq, 1.0, lb, ub)
            assert momentum_cost(kin, g.dq, dq) <= best + 1e-7
    assert changed >= 20 and scaled >= 3  # both branches were met


def test_task_kept_exactly_on_trep_r_and_momentum_by_closed_form(trep_r, rng):
    """n - m = k = 1: dq = dq_r + z n_b in the null space, z from an interval, closed form."""
    guard = LimitGuard().for_robot(trep_r)
    kept = 0
    for _ in range(100):
        kin, dq = random_case(trep_r, rng, spread=2.0)
        g = guard.enforce(kin, dq)
        if not g.changed or g.scale < 1.0:
            continue
        kept += 1
        lb, ub = guard.bounds(kin.q)
        nb = kin.n_b / np.linalg.norm(kin.n_b)
        with np.errstate(divide="ignore"):
            z_lo = np.max(np.where(nb > 0, (lb - dq) / nb, (ub - dq) / nb))
            z_hi = np.min(np.where(nb > 0, (ub - dq) / nb, (lb - dq) / nb))
        assert z_lo <= z_hi  # feasible with the task kept, so the guard kept it
        np.testing.assert_allclose(kin.J @ g.dq, kin.J @ dq, atol=1e-12)
        z_star = np.clip(0.0, z_lo, z_hi)  # closest momentum: closest z to 0 (k = 1)
        np.testing.assert_allclose(g.dq, dq + z_star * nb, atol=1e-9)
    assert kept >= 10


def test_the_guard_makes_no_use_of_weights(robot, rng):
    """New units for the task rows (any D) and the base coordinates (any C): same command."""
    guard = LimitGuard().for_robot(robot)
    done = 0
    for _ in range(40):
        kin, dq = random_case(robot, rng)
        g = guard.enforce(kin, dq)
        if not g.changed:
            continue
        D = np.diag(rng.uniform(1e-3, 1e3, robot.m))  # m/s -> mm/s, rad/s -> deg/s, ...
        C = np.diag(rng.uniform(1e-2, 1e2, robot.k))  # base coordinate xi' = C xi
        Ci = np.linalg.inv(C)
        kin2 = kin._replace(J=D @ kin.J, H_bm=Ci @ kin.H_bm, H_b=Ci @ kin.H_b @ Ci)
        g2 = guard.enforce(kin2, dq)
        assert g2.scale == pytest.approx(g.scale, abs=1e-9)
        np.testing.assert_allclose(g2.dq, g.dq, atol=1e-6 * np.abs(g.dq).max())
        done += 1
    assert done >= 10


def test_past_a_limit_the_command_heads_back(trep_r, q0, rng):
    guard = LimitGuard().for_robot(trep_r)
    q = q0.copy()
    q[0] = trep_r.q_max[0] + 0.002  # the servo lagged past the limit
    kin = trep_r.kinematics(np.zeros(1), q)
    lb, ub = guard.bounds(q)
    assert ub[0] < 0.0
    for _ in range(20):
        dq = rng.normal(0.0, 1.0, 3)
        dq[0] = abs(dq[0])
        g = guard.enforce(kin, dq)
        assert g.dq[0] <= ub[0] < 0.0 and np.all(g.dq >= lb) and np.all(g.dq <= ub)
        v = kin.J @ dq
        if feasible(kin.J, v, lb, ub):
            assert g.scale == 1.0
            np.testing.assert_allclose(kin.J @ g.dq, v, atol=1e-9)


def test_sns_greedy_order_can_stop_short_of_the_largest_scaling():
    """The exact dual solve against Saturation in the Null Space, on random small problems:
    never smaller, sometimes larger."""
    rng = np.random.default_rng(7)
    larger = 0
    for _ in range(400):
        J = rng.normal(size=(2, 4))
        ub = rng.uniform(0.1, 1.0, 4)
        lb = -rng.uniform(0.1, 1.0, 4)
        v = J @ rng.normal(0.0, 2.0, 4)
        s = max_scale(J, v, lb, ub)
        assert s == pytest.approx(largest_scale(J, v, lb, ub), abs=1e-9)
        s_sns = sns_scale(J, v, lb, ub)
        assert s_sns <= s + 1e-9
        larger += s > s_sns + 1e-6
    assert larger >= 5


def test_max_scale_with_unlimited_joints():
    J = np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 1.0]])
    lb, ub = np.array([-1.0, -np.inf, -1.0]), np.array([1.0, np.inf, 1.0])
    assert max_scale(J, np.array([50.0, 50.0]), lb, ub) == 1.0  # joint 2 does it all
    assert max_scale(J, np.array([4.0, -4.0]), lb, ub) == pytest.approx(
        largest_scale(J, np.array([4.0, -4.0]), lb, ub), abs=1e-9
    )
    dq = np.array([2.0, 9.0, 0.0])
    x, s, sat = guard_command(J, np.ones((1, 3)), np.eye(1), dq, lb, ub)
    assert s == 1.0 and np.all(x >= lb) and np.all(x <= ub) and sat[0]
    np.testing.assert_allclose(J @ x, J @ dq)


def test_null_space_avoidance_moves_away_from_limits_without_moving_the_tip(trep_r, q0):
    lim = JointLimits.from_robot(trep_r)
    q = np.array([2.8, -0.3, 0.1])
    kin = trep_r.kinematics(np.zeros(1), q)
    P = nullspace_projector(kin.J)
    dq = null_space_avoidance(lim, q, P, gain=1.0)
    np.testing.assert_allclose(kin.J @ dq, 0.0, atol=1e-14)

    def w(q):
        mid, span = 0.5 * (lim.lower + lim.upper), lim.upper - lim.lower
        return float(np.sum(((q - mid) / span) ** 2) / (2 * lim.n))

    np.testing.assert_allclose(
        lim.range_gradient(q), [(w(q + h) - w(q - h)) / 2e-7 for h in np.eye(3) * 1e-7], rtol=1e-6
    )
    assert w(q + 1e-3 * dq) < w(q)


# --------------------------------------------------------------- in the loop
def _run(name: str, overrides: dict):
    path = RECIPES / f"trep_r_{name}.yaml"
    if not path.exists():  # a built-in with no recipe of its own: the paper's circle with it
        path = RECIPES / "trep_r_pinv_sc.yaml"
        overrides = {"resolver.name": name, "resolver.params": {}, **overrides}
    recipe = load_recipe(path).with_overrides(overrides)
    exp = build_experiment(recipe)
    return exp, simulate(exp)


#: Servo lag allowed past the limit [rad] (0.06 deg).  The velocity servo is a PD loop
#: on the integral of the command with the command as velocity reference, so it follows
#: a ramp without steady error; what is left is transient: the joint decelerates as the
#: bound closes in (at up to (6 rad/s) / (0.05 s), the velocity limit over the horizon),
#: and a PD servo of bandwidth 150 rad/s lags an acceleration a by about a / 150^2, with
#: the reaction of the base and of the other links on top.  Measured: at most 5e-5 rad.
SERVO_LAG = 1e-3

#: The built-in resolvers of the registry, and the user resolver of examples/ (its recipe).
BUILT_IN = [
    n for n in available_resolvers() if resolver_class(n).__module__.startswith("trep_pin.")
]


def test_the_registry_has_the_built_in_resolvers():
    assert {"pinv", "pinv_sc", "exact", "qp"} <= set(BUILT_IN)


@pytest.mark.parametrize("name", [*BUILT_IN, "user_resolver"])
def test_every_resolver_keeps_joint1_within_170_deg_on_the_circle(name):
    exp, tr = _run(name, JOINT1_170)
    if name != "user_resolver":
        assert exp.resolver.name == name
    q_max = exp.robot.q_max[0]
    assert q_max == 2.967 and exp.limit_guard is not None
    q1, cmd = tr.q[:, 0], tr.dq_cmd[:, 0]
    assert q1.max() <= q_max + SERVO_LAG
    assert q1.min() >= -q_max - SERVO_LAG
    # the commanded motion over each period stays inside (exactly) where the joint is
    # inside, and heads back where the servo lagged past the limit
    c = tr.count - 1
    inside = q1[:c] <= q_max
    dt = exp.simulator.control_period
    assert np.all(q1[:c][inside] + dt * cmd[:c][inside] <= q_max + 1e-12)
    assert np.all(cmd[:c][~inside] < 0.0)
    lb, ub = zip(*(exp.limit_guard.bounds(q) for q in tr.q[:c]))
    assert np.all(tr.dq_cmd[:c] >= np.array(lb)) and np.all(tr.dq_cmd[:c] <= np.array(ub))
    assert tr.limited.shape == (tr.count, 3) and tr.limited.dtype == bool
    assert "limit_scale" in tr.diagnostics
    s = tr.diagnostics["limit_scale"][:c]
    assert np.all((s >= 0.0) & (s <= 1.0))


def test_without_the_guard_the_resolver_pushes_into_the_limit():
    """Control case: without the guard pinv_sc commands joint 1 on towards 217 deg; only
    the servo's software limit and the end stop hold it at 170 deg, and the resolver's
    law is not what the arm does (the joint sits at its limit, commanded outwards)."""
    exp, tr = _run("pinv_sc", {**JOINT1_170, "resolver.joint_limits": False})
    assert exp.limit_guard is None
    assert not tr.limited.any() and "limit_scale" not in tr.diagnostics
    q1, cmd = tr.q[:, 0], tr.dq_cmd[:, 0]
    at_limit = q1 > 2.967 - 1e-3
    assert at_limit.sum() * 1e-3 > 0.5  # more than half a second on the limit
    assert np.mean(cmd[at_limit] > 0.05) > 0.5  # while commanded on, outwards
    assert q1.max() < 2.967 + 2e-3  # held by the end stop


def test_guard_on_by_default_and_configurable_per_recipe():
    recipe = load_recipe(RECIPES / "trep_r_pinv_sc.yaml")
    exp = build_experiment(recipe)
    assert (exp.limit_guard.horizon, exp.limit_guard.velocity_scale) == (0.05, 1.0)
    np.testing.assert_array_equal(exp.limit_guard.limits.upper, exp.robot.q_max)
    guard = {"resolver.joint_limits": {"horizon": 0.1, "velocity_scale": 0.5}}
    exp = build_experiment(recipe.with_overrides(guard))
    assert (exp.limit_guard.horizon, exp.limit_guard.velocity_scale) == (0.1, 0.5)


def test_a_user_resolver_can_call_the_guard_itself(q0):
    class Guarded(Resolver):
        def setup(self, robot, control_period, gains):
            super().setup(robot, control_period, gains)
            self.guard = LimitGuard().for_robot(robot)

        def solve(self, kin, v_ref, ref):
            g = self.guard.enforce(kin, np.full(kin.n, 100.0))
            return Resolution(g.dq, {"own_scale": g.scale})

    robot = make_trep_r()
    res = make_resolver(Guarded)
    res.setup(robot, 1e-3, Gains(np.eye(2), np.eye(1)))
    kin = robot.kinematics(np.zeros(1), q0)
    out = res.solve(kin, np.zeros(2), Reference(0.0, kin.p, np.zeros(2)))
    lb, ub = res.guard.bounds(q0)
    assert np.all(out.dq >= lb) and np.all(out.dq <= ub)


def test_experiment_refuses_a_horizon_shorter_than_the_period():
    exp = build_experiment(load_recipe(RECIPES / "trep_r_pinv.yaml"))
    with pytest.raises(SimulationError, match="shorter than the control period"):
        type(exp)(
            exp.robot, exp.path, exp.resolver, exp.K, exp.G_b, exp.q0, 1.0, exp.simulator,
            limit_guard=LimitGuard(horizon=1e-4),
        )  # fmt: skip


def test_qp_bounds_are_the_guards(trep_r, q0):
    qp = make_resolver("qp", {"limit_horizon": 0.1, "velocity_scale": 0.5})
    qp.setup(trep_r, 1e-3, Gains(np.eye(2), np.eye(1)))
    guard = LimitGuard(horizon=0.1, velocity_scale=0.5).for_robot(trep_r)
    for q in (q0, np.array([2.96, 0.0, -2.9]), np.array([2.99, 0.0, 0.0])):
        for a, b in zip(qp.bounds(q), guard.bounds(q)):
            np.testing.assert_array_equal(a, b)


# -------------------------------------------------------------- recipe keys
def _recipe_error(path: Path, overrides: dict) -> RecipeError:
    with pytest.raises(RecipeError) as info:
        build_experiment(load_recipe(path).with_overrides(overrides))
    return info.value


BAD_GUARD = {
    "negative margin": ({"margin": -1e-3}, "resolver.joint_limits.margin", r"distance >= 0"),
    "margin not a number": ({"margin": "1 mm"}, "resolver.joint_limits.margin", "distance"),
    "negative horizon": ({"horizon": -0.05}, "resolver.joint_limits.horizon", "positive time"),
    "infinite horizon": (
        {"horizon": math.inf},
        "resolver.joint_limits.horizon",
        "expected a finite number",
    ),
    "horizon under the period": (
        {"horizon": 1e-4},
        "resolver.joint_limits.horizon",
        "control period",
    ),
    "zero velocity scale": (
        {"velocity_scale": 0.0},
        "resolver.joint_limits.velocity_scale",
        r"\(0, 1\]",
    ),
    "velocity scale over 1": (
        {"velocity_scale": 1.2},
        "resolver.joint_limits.velocity_scale",
        r"\(0, 1\]",
    ),
    "unknown key": ({"horizn": 0.1}, "resolver.joint_limits.horizn", "unknown key"),
}


@pytest.mark.parametrize("value,key,expect", BAD_GUARD.values(), ids=BAD_GUARD.keys())
def test_bad_guard_values_name_file_and_key(value, key, expect):
    path = RECIPES / "trep_r_pinv_sc.yaml"
    err = _recipe_error(path, {"resolver.joint_limits": value})
    assert (err.source, err.key) == (str(path), key)
    assert str(err).startswith(f"{path}: {key}: ")
    assert re.search(expect, str(err)), str(err)


def test_guard_key_takes_true_false_or_a_mapping():
    path = RECIPES / "trep_r_pinv_sc.yaml"
    err = _recipe_error(path, {"resolver.joint_limits": "yes"})
    assert err.key == "resolver.joint_limits" and "true or false or a mapping" in str(err)


BAD_LIMITS = {
    "unknown joint": ({"joint9": [-1.0, 1.0]}, "robot.joint_limits.joint9", "unknown joint"),
    "base joint": ({"base_x": [-0.01, 0.01]}, "robot.joint_limits.base_x", "base joint"),
    "lower over upper": ({"joint1": [1.0, -1.0]}, "robot.joint_limits.joint1", "lower < upper"),
    "equal": ({"joint1": [1.0, 1.0]}, "robot.joint_limits.joint1", "lower < upper"),
    "not finite": ({"joint1": [-math.inf, 1.0]}, "robot.joint_limits.joint1[0]", "finite"),
    "one number": ({"joint1": 1.0}, "robot.joint_limits.joint1", r"\[lower, upper\]"),
    "start outside": ({"joint1": [-1.0, 1.0]}, "initial.q_deg", "outside joint limits"),
}


@pytest.mark.parametrize("value,key,expect", BAD_LIMITS.values(), ids=BAD_LIMITS.keys())
def test_bad_position_limits_name_file_and_key(value, key, expect):
    path = RECIPES / "trep_r_pinv_sc.yaml"
    err = _recipe_error(path, {"robot.joint_limits": value})
    assert (err.source, err.key) == (str(path), key)
    assert re.search(expect, str(err)), str(err)


def test_position_limits_reach_robot_and_model_urdf_case():
    recipe = load_recipe(RECIPES / "trep_r_pinv_sc.yaml")
    robot = build_experiment(
        recipe.with_overrides({"robot.joint_limits": {"joint2": [-1.5, 0.5]}})
    ).robot
    np.testing.assert_array_equal(robot.q_min, [-4.363, -1.5, -2.618])  # the URDF's, and joint2's
    np.testing.assert_array_equal(robot.q_max, [4.363, 0.5, 2.618])
    i = robot.model.joints[robot.model.getJointId("joint2")].idx_q
    assert (robot.model.lowerPositionLimit[i], robot.model.upperPositionLimit[i]) == (-1.5, 0.5)


def test_position_limits_reach_robot_and_model_mounted_case():
    path = RECIPES / "planar_4r_pinv_sc.yaml"
    recipe = load_recipe(path).with_overrides({"robot.joint_limits": {"joint3": [-1.0, 0.2]}})
    exp = build_experiment(recipe)
    robot = exp.robot
    assert robot.q_min[2] == -1.0 and robot.q_max[2] == 0.2
    i = robot.model.joints[robot.model.getJointId("joint3")].idx_q
    assert robot.model.upperPositionLimit[i] == 0.2
    np.testing.assert_array_equal(exp.limit_guard.limits.upper, robot.q_max)
    err = _recipe_error(path, {"robot.joint_limits": {"base_y": [-0.01, 0.01]}})
    assert err.key == "robot.joint_limits.base_y" and "planar_4r.urdf" in str(err)


def test_position_limits_from_python(q0):
    robot = make_trep_r(joint_limits={"joint1": (-1.0, 2.5)})
    assert robot.q_max[0] == 2.5
    with pytest.raises(JointLimitError) as info:
        make_trep_r(joint_limits={"joint7": (-1.0, 1.0)})
    assert info.value.joint == "joint7" and "joint1" in str(info.value)


def test_the_margin_keeps_joints_off_their_stops():
    """The bounds approach each limit less the margin (5e-4 rad by default), so the servo's
    lag never reaches the end stop; a narrow range is held at its middle."""
    robot = make_trep_r()
    kin = robot.kinematics(np.zeros(1), np.array([robot.q_max[0] - 1e-4, -0.5, 0.5]))
    lb, ub = LimitGuard().for_robot(robot).bounds(kin.q)
    assert ub[0] < 0.0  # inside the margin: the bound leads back out of it
    lb0, ub0 = LimitGuard(margin=0.0).for_robot(robot).bounds(kin.q)
    assert ub0[0] > 0.0  # without a margin it may still go on
    narrow = JointLimits(np.array([0.0, -1, -1]), np.array([2e-4, 1, 1]), np.full(3, 6.0))
    g = LimitGuard(narrow)
    lo, hi = g.bounds(np.array([1e-4, 0.0, 0.0]))
    assert lo[0] == hi[0] == 0.0  # held at the middle of the 0.2 mrad range


def test_the_one_direction_null_space_solve_is_quadprog_s():
    """A null space of one direction (TREP-R's, any n = m + 1 arm's) is solved in closed
    form: the level 3-4 optimum as quadprog finds it, and no solution where the bounds
    leave no point on the line; cases of each kind (a free optimum, an active bound, an
    empty interval) are met."""
    from trep_pin.guard_solver import TIE_BREAK, _null_space_qp

    kinds = {"free": 0, "bound": 0, "empty": 0}
    for seed in range(60):
        rng = np.random.default_rng(seed)
        n, k = 3 + seed % 3, 1 + seed % 2
        w = rng.normal(size=n)
        w[rng.random(n) < 0.2] = 0.0  # joints off the line
        w[:2] = np.where(w[:2] == 0.0, 1.0, w[:2])  # two joints on it at least
        w /= np.linalg.norm(w)
        H_bm, L = rng.normal(size=(k, n)), rng.normal(size=(k, k))
        H_b = L @ L.T + k * np.eye(k)
        y_r, y_p = rng.normal(size=n) * 2.0, rng.normal(size=n) * 0.3
        width = 20.0 if seed % 3 == 2 else 1.0  # a wide box: the optimum inside it
        lo, hi = -width * rng.random(n) - 0.05, width * rng.random(n) + 0.05
        lo[rng.random(n) < 0.2] = -np.inf
        lo, hi = np.minimum(lo, y_p - 1e-3), np.maximum(hi, y_p + 1e-3)  # y_p inside
        if seed % 5 in (0, 1):  # y_p just below joint j's range: z must move it up
            j = int(np.argmax(np.abs(w)))
            lo[j] = y_p[j] + 1e-3
            up = np.sign(w[j])  # the sign of z that does
            i = next(i for i in range(n) if i != j and w[i] != 0.0)
            if seed % 5 == 1:  # joint i at the bound that z of that sign leaves: empty
                if up * w[i] > 0:
                    hi[i] = y_p[i]
                else:
                    lo[i] = y_p[i]
        y = _null_space_qp(H_bm, H_b, w[:, None], y_p, y_r, lo, hi)
        # the same problem for quadprog: min 1/2 g z^2 - a z, lo <= y_p + w z <= hi
        A = H_bm @ w
        MA = np.linalg.solve(H_b, A)
        g3 = A @ MA
        delta = TIE_BREAK * g3
        d = y_p - y_r
        a = -(MA @ (H_bm @ d) + delta * (w @ d))
        fl, fh = np.isfinite(lo), np.isfinite(hi)
        C = np.concatenate((w[None, fl], -w[None, fh]), axis=1)
        b = np.concatenate((lo[fl] - y_p[fl], y_p[fh] - hi[fh]))
        try:
            z = quadprog.solve_qp(np.array([[g3 + delta]]), np.array([a]), C, b, 0)[0][0]
        except ValueError:  # inconsistent constraints
            assert y is None, seed
            kinds["empty"] += 1
            continue
        assert y is not None, seed
        np.testing.assert_allclose(y, y_p + w * z, rtol=0, atol=1e-9, err_msg=str(seed))
        assert np.all(y >= lo - 1e-12) and np.all(y <= hi + 1e-12), seed
        kinds["free" if np.isclose(z, a / (g3 + delta), rtol=1e-12) else "bound"] += 1
    assert min(kinds.values()) >= 3, kinds


def test_a_resolver_that_calls_the_guard_itself_is_warned_as_the_loops_guard_warns():
    """A resolver of one's own that keeps its command within the guard's bounds (as the
    README shows: guard.enforce in solve) sends the same commands as pinv_sc cut by the
    run's guard; the run was clean (the run's guard changed nothing), the other warned
    command_saturated. Both are warned now: the command is on the bound either way."""
    from trep_pin import build_experiment, load_recipe, simulate
    from trep_pin.job import run_warnings
    from trep_pin.resolvers import PinvSC

    class SelfGuarded(PinvSC):
        def setup(self, robot, control_period, gains):
            super().setup(robot, control_period, gains)
            self.own_guard = LimitGuard().for_robot(robot)

        def solve(self, kin, v_ref, ref):
            res = super().solve(kin, v_ref, ref)
            return Resolution(self.own_guard.enforce(kin, res.dq).dq, res.diagnostics)

    recipe = load_recipe(ROOT / "recipes" / "trep_r_pinv_sc.yaml").with_overrides(
        {"robot.joint_limits": {"joint1": [-2.967, 2.967]}, "path.duration": 2.0,
         "simulation.duration": 2.5}
    )  # fmt: skip
    cut = build_experiment(recipe)
    own = build_experiment(recipe)
    own.resolver = SelfGuarded(mode="damped", lam=3e-5)
    tr_cut, tr_own = simulate(cut), simulate(own)
    np.testing.assert_array_equal(tr_own.dq_cmd, tr_cut.dq_cmd)
    assert tr_cut.limited.any() and not tr_own.limited.any()  # the run's guard: idle here
    warned = [
        {w.code: w.figures for w in run_warnings(e, t)} for e, t in ((cut, tr_cut), (own, tr_own))
    ]
    # the run's guard changed every joint's command (it scales the task), the joint on its
    # bound is the same one, as often
    cut_fraction = warned[0]["command_saturated"]["fraction"]
    assert warned[1]["command_saturated"]["fraction"] == {"joint3": cut_fraction["joint3"]}


def test_a_command_beyond_any_the_bounds_resolve_is_scaled_into_them():
    """A pinv_sc with a round-off coupling asked 1e15 rad/s of self-motion on a planar 4R:
    the level 3-4 QP's constraints (a bound less that command) lost the bounds in rounding
    and quadprog cycled without end, the run deaf to Ctrl-C. A command beyond ABSURD times
    the bounds is scaled into them as a whole: its direction, task and self-motion, kept."""
    from trep_pin.guard_solver import ABSURD

    rng = np.random.default_rng(3)
    J = rng.standard_normal((2, 4))
    null = np.linalg.svd(J)[2][2:].T  # (4, 2)
    dq = 1e15 * null @ np.array([0.6, -0.8]) + rng.standard_normal(4)
    lb, ub = np.full(4, -3.0), np.full(4, 3.0)
    H_bm, H_b = 1e-20 * rng.standard_normal((1, 4)), np.array([[0.5]])
    assert np.abs(dq).max() > ABSURD * 3.0
    x, s, saturated = guard_command(J, H_bm, H_b, dq, lb, ub)
    assert (x >= lb).all() and (x <= ub).all() and saturated.any()
    np.testing.assert_allclose(x, s * dq, rtol=1e-12, atol=1e-12)  # one factor on all
    assert s == pytest.approx(np.min(3.0 / np.abs(dq)))
    # below ABSURD the exact solve: the task kept where the bounds allow it
    moderate = 5.0 * null[:, 0] + 0.1 * rng.standard_normal(4)
    x, s, _ = guard_command(J, np.ones((1, 4)), H_b, moderate, lb, ub)
    np.testing.assert_allclose(J @ x, s * (J @ moderate), atol=1e-9)
    assert (x >= lb - 1e-12).all() and (x <= ub + 1e-12).all()
