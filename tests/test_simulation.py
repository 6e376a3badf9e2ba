"""Tests of the dynamics (trep_pin.simulation) and of the control loop (trep_pin.run).

Model checks against the paper's measured base mode, energy balances of both
integrators, the joint velocity servo, and how a run ends (completion,
divergence, Ctrl-C).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin
import pytest
from conftest import Q0, TREP_R_URDF, make_trep_r

from trep_pin.exceptions import DimensionError, SimulationError
from trep_pin.experiment import Experiment, Limits
from trep_pin.paths import Arc
from trep_pin.resolvers import Resolution, Resolver, make_resolver
from trep_pin.robot import Robot
from trep_pin.run import simulate
from trep_pin.simulation import Servo, Simulator
from trep_pin.task import Task

K_B, D_B, M_TOTAL = 191.0, 0.33, 1.19  # [N/m], [N s/m], [kg]
OMEGA_PAPER = 12.66  # [rad/s], measured natural frequency (paper)
ZETA_PAPER = 0.011  # [-], measured damping ratio (paper)
DQ_FREE = np.array([1.0, -1.5, 2.0])  # [rad/s], initial arm velocity of free runs
VERLET, IMPLICIT, EULER, RK4 = "verlet", "implicit_servo", "semi_implicit_euler", "rk4"


@pytest.fixture(scope="module")
def robot():
    return make_trep_r()


@pytest.fixture(scope="module")
def robot_undamped():
    return make_trep_r(damping=0.0)


def run_steps(sim, steps, cmd=None, record=None):
    cmd = np.zeros(sim.robot.n) if cmd is None else np.asarray(cmd, float)
    out = []
    for _ in range(steps):
        sim.step(cmd)
        if record is not None:
            out.append(record(sim))
    return np.array(out)


def moving_energy(sim):
    """Energy minus the (constant) gravity term: kinetic + base spring [J]."""
    return sim.energy() - pin.computePotentialEnergy(sim.model, sim.model.createData(), sim.x)


def paper_experiment(robot, resolver, duration, simulator=None, **kwargs):
    """The paper's circle (radius 0.08 m in 6 s, centre to -x), K = 10, g_b = 10."""
    p0 = robot.tip_position(np.zeros(robot.k), Q0)
    return Experiment(
        robot, Arc.through(p0, 0.08, 0.0, duration=6.0), resolver, 10.0, 10.0, Q0, duration,
        simulator or Simulator(robot), **kwargs,
    )  # fmt: skip


# ---------------------------------------------------------- base free response


def test_free_response_frequency_and_damping(robot):
    """Arm held by the servo at the start, base released from 5 mm."""
    dt, steps = 1e-3, 5000
    sim = Simulator(robot, control_period=dt)
    sim.reset([0.005], Q0)
    x = np.r_[0.005, run_steps(sim, steps, record=lambda s: s.xi[0])]
    t = dt * np.arange(steps + 1)
    # damped frequency from the zero crossings (linear interpolation)
    i = np.flatnonzero(np.sign(x[:-1]) * np.sign(x[1:]) < 0)
    tz = t[i] - x[i] * dt / (x[i + 1] - x[i])
    assert len(tz) >= 15
    omega_d = math.pi * (len(tz) - 1) / (tz[-1] - tz[0])
    # damping ratio from the logarithmic decrement of the peaks (parabolic fit)
    k = np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:])) + 1
    y0, y1, y2 = x[k - 1], x[k], x[k + 1]
    peaks = y1 + (y0 - y2) ** 2 / (8.0 * (2 * y1 - y0 - y2))
    assert len(peaks) >= 8
    delta = math.log(peaks[0] / peaks[-1]) / (len(peaks) - 1)
    zeta = delta / math.sqrt(4 * math.pi**2 + delta**2)

    zeta_model = D_B / (2.0 * math.sqrt(K_B * M_TOTAL))
    omega_model = math.sqrt(K_B / M_TOTAL) * math.sqrt(1.0 - zeta_model**2)
    assert omega_d == pytest.approx(OMEGA_PAPER, rel=5e-3)
    assert omega_d == pytest.approx(omega_model, rel=5e-3)
    assert zeta == pytest.approx(ZETA_PAPER, rel=0.05)
    assert zeta == pytest.approx(zeta_model, rel=0.05)
    # the servo held the arm: joints moved by much less than a degree
    assert np.abs(sim.q - Q0).max() < 1e-3


# ---------------------------------------------------------------- energy


def free_simulator(robot, **kwargs):
    """No servo and no end stops: the arm moves freely, energy is conserved."""
    return Simulator(robot, servo=None, end_stops=None, **kwargs)


@pytest.mark.parametrize(
    ("integrator", "substeps", "bound"),
    [(VERLET, 2, 3e-5), (EULER, 4, 2e-3), (RK4, 4, 1e-9)],
    ids=["verlet", "euler", "rk4"],
)
def test_energy_conserved_undamped_unforced(robot_undamped, integrator, substeps, bound):
    sim = free_simulator(robot_undamped, substeps=substeps, integrator=integrator)
    sim.reset([0.005], Q0, dq=DQ_FREE)
    e0 = moving_energy(sim)
    # the energy at the start, computed independently: 1/2 v' M v + 1/2 k xi^2
    M = _mass_matrix(sim)
    assert e0 == pytest.approx(0.5 * sim.v @ M @ sim.v + 0.5 * K_B * 0.005**2, rel=1e-12)
    E0 = sim.energy()
    err = np.abs(run_steps(sim, 2000, record=Simulator.energy) - E0) / e0
    assert err.max() < bound
    assert np.abs(sim.q - Q0).max() > 1.0  # the arm really moved
    if integrator == EULER:  # bounded, oscillating: no growth from the first to second second
        assert err[1000:].max() < 1.2 * err[:1000].max()


@pytest.mark.parametrize("robot_name", ["trep_r", "panda"])
def test_default_integrator_energy_drift_over_ten_seconds(robot_name, robot_undamped):
    """The default step keeps the free, undamped energy within 1e-4 of the moving energy
    over 10 s (measured: 3.2e-5 on TREP-R; semi-implicit Euler, first order, 3.4e-3)."""
    if robot_name == "trep_r":
        robot, q, dq, xi = robot_undamped, Q0, DQ_FREE, [0.005]
    else:  # the Panda recipe's robot, undamped, gravity off
        from conftest import PANDA_URI, ROOT, robot_data_file

        from trep_pin.recipe import build_robot, load_recipe

        robot_data_file(PANDA_URI)
        robot = build_robot(load_recipe(ROOT / "recipes" / "panda_pinv_sc.yaml"))
        robot.D_b = np.zeros_like(robot.D_b)
        robot.model.gravity.linear[:] = 0.0
        q, dq, xi = 0.5 * (robot.q_min + robot.q_max), np.full(robot.n, 0.5), [0.002]
    sim = free_simulator(robot)
    sim.reset(xi, q, dq=dq)
    E0, e0 = sim.energy(), moving_energy(sim)
    err = np.abs(run_steps(sim, 10000, record=Simulator.energy) - E0) / e0
    assert np.abs(sim.q - q).max() > 1.0  # the arm really moved
    assert err.max() < 1e-4
    assert err.max() > 1e-9  # and it is not exact: a second-order step


def test_energy_error_order_of_each_integrator(robot_undamped):
    """Energy error ~ h for semi-implicit Euler, ~ h^2 for verlet, ~ h^4 for RK4 (1 s runs)."""

    def max_err(integrator, substeps):
        sim = free_simulator(robot_undamped, substeps=substeps, integrator=integrator)
        sim.reset([0.005], Q0, dq=DQ_FREE)
        E0, e0 = sim.energy(), moving_energy(sim)
        return np.abs(run_steps(sim, 1000, record=Simulator.energy) - E0).max() / e0

    euler_ratio = max_err(EULER, 1) / max_err(EULER, 4)
    assert 3.0 < euler_ratio < 5.0
    verlet_ratio = max_err(VERLET, 1) / max_err(VERLET, 4)
    assert 10.0 < verlet_ratio < 22.0
    rk4_ratio = max_err(RK4, 1) / max_err(RK4, 2)
    assert rk4_ratio > 8.0


def test_damped_energy_decreases(robot):
    """Sanity check of the bounds above: with the damper the energy clearly drops."""
    sim = free_simulator(robot, track_energy=True)
    sim.reset([0.005], Q0, dq=DQ_FREE)
    E0, e0 = sim.energy(), moving_energy(sim)
    E = run_steps(sim, 2000, record=Simulator.energy)
    assert (E0 - E[-1]) / e0 > 0.1  # far beyond the 2e-3 Euler bound
    # it drops at every step, but for the step's own energy error where the base turns and
    # the damper takes almost nothing (measured 2.4e-8 of e0, against 3e-5 over 2 s undamped)
    assert np.all(np.diff(E) < 1e-7 * e0)
    # and the drop is the damper's dissipation
    assert E0 - E[-1] == pytest.approx(sim.dissipated, rel=0.01)
    assert sim.work_servo == 0.0 and sim.work_stops == 0.0


def test_servo_energy_balance_independent_quadrature(robot):
    """E(T) - E(0) = servo work - damper dissipation, with a midpoint-rule work.

    One physics step per control period so that each step's torque is
    visible; the work is integrated here with the mean of the velocities at
    both ends of each step, which matches the kinetic energy change of a
    constant-torque step.  The servo does not clip: a period with a torque
    held at its limit is run at a finer step (step_rule.HELD_STIFFNESS), whose
    last sub-step's torque is not the period's.
    """
    h = 0.25e-3
    sim = Simulator(robot, control_period=h, substeps=1, servo=Servo(saturate_torque=False))
    sim.reset([0.003], Q0)
    cmd = np.array([0.8, -0.6, 1.0])
    E0 = sim.energy()
    work = dissipated = 0.0
    for _ in range(2000):  # 0.5 s
        dq0, rate0 = sim.dq.copy(), sim.xi_rate.copy()
        sim.step(cmd)
        work += h * sim.tau_arm @ (0.5 * (dq0 + sim.dq))
        dissipated += h * D_B * float(np.mean([rate0[0], sim.xi_rate[0]]) ** 2)
    dE = sim.energy() - E0
    assert work > 0.0 and dissipated > 0.0
    assert dE == pytest.approx(work - dissipated, rel=0.01)


@pytest.mark.parametrize(
    "integrator,substeps", [(VERLET, 2), (IMPLICIT, 2), (IMPLICIT, 4), (EULER, 4), (RK4, 4)]
)
def test_servo_energy_balance_tracked(robot, integrator, substeps):
    sim = Simulator(robot, substeps=substeps, integrator=integrator, track_energy=True)
    sim.reset([0.003], Q0)
    E0 = sim.energy()
    run_steps(sim, 500, cmd=[0.8, -0.6, 1.0])
    dE = sim.energy() - E0
    # measured: 0.23 % and 0.11 % (implicit servo, 2 and 4 sub-steps), 0.11 % (Euler),
    # 0.03 % (RK4, stage powers); the power is the midpoint one except for RK4
    assert sim.work_stops == 0.0  # no joint reached a stop
    assert dE == pytest.approx(sim.work_servo - sim.dissipated, rel=0.005)


@pytest.mark.parametrize("damped", [False, True], ids=["undamped", "damped"])
def test_coupled_base_stiffness_and_damping(damped):
    """Two base joints with full (off-diagonal) K_b and D_b: the coupled torque path."""
    K = np.array([[191.0, 5.0], [5.0, 0.5]])
    D = np.array([[0.3, 0.05], [0.05, 0.01]]) if damped else 0.0
    robot2 = Robot.from_urdf(TREP_R_URDF, ["base_x", "joint1"], Task("tip"), stiffness=K, damping=D)
    sim = free_simulator(robot2, integrator=RK4, track_energy=True)
    sim.reset([0.005, 0.1], [0.3, -0.5], dq=[1.0, -1.0])
    E0, e0 = sim.energy(), moving_energy(sim)
    # the spring energy uses the full matrix
    assert e0 - 0.5 * sim.v @ _mass_matrix(sim) @ sim.v == pytest.approx(
        0.5 * np.array([0.005, 0.1]) @ K @ np.array([0.005, 0.1]), rel=1e-12
    )
    E = run_steps(sim, 1000, cmd=np.zeros(2), record=Simulator.energy)
    if not damped:
        assert np.abs(E - E0).max() / e0 < 1e-9
    else:
        assert (E0 - E[-1]) / e0 > 0.1
        assert np.all(np.diff(E) < 1e-12)
        assert E0 - E[-1] == pytest.approx(sim.dissipated, rel=1e-3)


def _mass_matrix(sim):
    M = pin.crba(sim.model, sim.model.createData(), sim.x)
    return np.triu(M) + np.triu(M, 1).T


# ----------------------------------------------------------------- the servo


def test_servo_tracks_command(robot):
    sim = Simulator(robot)
    sim.reset([0.0], Q0)
    cmd = np.array([0.8, -0.6, 1.0])  # below the 6 rad/s limit
    dq = run_steps(sim, 200, cmd=cmd, record=lambda s: s.dq.copy())
    rel_err = np.abs(dq - cmd).max(axis=1) / np.abs(cmd).max()
    assert rel_err[0] > 0.1  # not instantaneous
    assert rel_err[99:].max() < 0.01  # from 0.1 s on, within 1 %
    # the position reference is the integral of the command
    np.testing.assert_allclose(sim.q_c, Q0 + 0.2 * cmd, atol=1e-12)


@pytest.mark.parametrize("joint", [1, 2])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_servo_saturates_at_velocity_limit(robot, joint, sign):
    sim = Simulator(robot)
    sim.reset([0.0], Q0)
    cmd = np.zeros(3)
    cmd[joint] = sign * 10.0  # above the URDF limit of 6 rad/s
    rec = run_steps(sim, 200, cmd=cmd, record=lambda s: np.r_[s.dq, s.tau_arm, s.q_c])
    dq, tau, q_c = rec[:, :3], rec[:, 3:6], rec[:, 6:]
    limit = robot.dq_max[joint]
    assert limit == 6.0
    # once the joint runs at the limit speed the reference advances at exactly that rate
    np.testing.assert_allclose(np.diff(q_c[100:, joint]), sign * limit * 1e-3, rtol=1e-12)
    np.testing.assert_allclose(dq[100:, joint], sign * limit, rtol=0.01)
    assert np.all(np.abs(tau) <= robot.tau_max + 1e-12)  # effort limit 2 N m


def test_servo_none_leaves_arm_free(robot):
    sim = Simulator(robot, servo=None)
    sim.reset([0.0], Q0)
    run_steps(sim, 10, cmd=[5.0, 5.0, 5.0])
    np.testing.assert_array_equal(sim.tau_arm, 0.0)
    np.testing.assert_allclose(sim.dq, 0.0, atol=1e-15)  # at rest, nothing drives it


# ------------------------------------------------------- integrators compared


def test_euler_and_rk4_agree_on_the_paper_run(robot):
    def run(simulator):
        res = make_resolver("pinv_sc", {"mode": "damped", "lam": 3e-5})
        return simulate(paper_experiment(robot, res, 1.0, simulator))

    a = run(Simulator(robot, substeps=4, integrator=EULER))
    b = run(Simulator(robot, substeps=20, integrator=RK4))
    c = run(Simulator(robot))  # the default: implicit servo, 2 sub-steps
    assert a.completed and b.completed and c.completed
    assert np.abs(a.dxi).max() > 1e-4  # the base did deflect
    assert np.abs(a.dxi - b.dxi).max() < 10e-6
    assert np.abs(a.p - b.p).max() < 30e-6  # the stiff servo transient differs a little
    assert np.abs(c.dxi - b.dxi).max() < 10e-6
    assert np.abs(c.p - b.p).max() < 30e-6


def test_runs_are_deterministic(robot):
    def run():
        res = make_resolver("pinv_sc", {"mode": "constant", "b_b": 1e4})
        return simulate(paper_experiment(robot, res, 0.3))

    a, b = run(), run()
    for name in ("t", "xi", "xi_rate", "q", "dq", "dq_cmd", "tau", "p", "pd", "det_Jvs"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.diagnostics.keys() == b.diagnostics.keys() == {"b_b", "limit_scale"}
    np.testing.assert_array_equal(a.diagnostics["b_b"], b.diagnostics["b_b"])


# ------------------------------------------------------------- the run loop


def test_trajectory_layout(robot):
    exp = paper_experiment(robot, make_resolver("pinv"), 0.1)
    tr = simulate(exp)
    assert tr.completed and not tr.diverged and not tr.interrupted
    assert tr.count == exp.steps + 1 == 101
    np.testing.assert_allclose(tr.t, 1e-3 * np.arange(101), atol=1e-12)
    assert np.isfinite(tr.dq_cmd[:-1]).all() and np.isnan(tr.dq_cmd[-1]).all()
    for i in (0, 50, 100):
        np.testing.assert_allclose(tr.p[i], robot.tip_position(tr.xi[i], tr.q[i]), atol=1e-15)
        np.testing.assert_allclose(tr.pd[i], exp.path.sample(tr.t[i])[0], atol=1e-15)
        kin = robot.kinematics(tr.xi[i], tr.q[i])
        assert tr.det_Jvs[i] == pytest.approx(kin.det_Jvs, rel=1e-12)
    # pinv tracks the circle closely over 0.1 s
    assert tr.e_track.max() < 1e-3


def test_divergence_stops_the_run_and_keeps_the_rows(robot):
    limit = 2e-4  # [m]
    full = simulate(paper_experiment(robot, make_resolver("pinv"), 1.0))
    beyond = np.flatnonzero(np.abs(full.dxi[:, 0]) > limit)
    assert beyond.size, "the reference run must exceed the limit for this test"
    first = int(beyond[0])
    tr = simulate(paper_experiment(robot, make_resolver("pinv"), 1.0,
                                   limits=Limits(max_deflection=limit)))  # fmt: skip
    assert tr.diverged and not tr.completed and not tr.interrupted
    assert "deflection" in tr.reason
    assert "beyond 0.2 mm" in tr.reason  # the limit, in the base's mm
    # rows 0 .. first-1 as in the unlimited run, plus the final state row
    assert tr.count == first + 1
    for name in ("xi", "q", "dq", "p"):
        np.testing.assert_array_equal(getattr(tr, name), getattr(full, name)[: first + 1])
    np.testing.assert_array_equal(tr.dq_cmd[:-1], full.dq_cmd[:first])
    assert np.isnan(tr.dq_cmd[-1]).all()
    assert abs(tr.dxi[-1, 0]) > limit >= np.abs(tr.dxi[:-1, 0]).max()


def test_tiny_deflection_limit(robot):
    tr = simulate(paper_experiment(robot, make_resolver("pinv"), 1.0,
                                   limits=Limits(max_deflection=1e-5)))  # fmt: skip
    assert tr.diverged and "deflection" in tr.reason
    assert 1 < tr.count < 100
    assert np.isfinite(tr.xi).all() and np.isnan(tr.dq_cmd[-1]).all()


def test_non_finite_command_stops_the_run(robot):
    class Bad(Resolver):
        calls = 0

        def solve(self, kin, v_ref, ref):
            self.calls += 1
            return Resolution(np.linalg.pinv(kin.J) @ v_ref * (np.nan if self.calls == 2 else 1))

    tr = simulate(paper_experiment(robot, Bad(), 1.0))
    assert tr.diverged and "non-finite command" in tr.reason
    assert tr.count == 2  # step 0 ran, step 1's command was recorded, no extra state row


class InterruptAt(Resolver):
    """Pseudoinverse tracking that raises KeyboardInterrupt at a given call."""

    def __init__(self, at: int = 50):
        self.at = at
        self.calls = 0

    def solve(self, kin, v_ref, ref):
        if self.calls == self.at:
            raise KeyboardInterrupt
        self.calls += 1
        return Resolution(np.linalg.pinv(kin.J) @ v_ref)


def test_keyboard_interrupt_keeps_what_was_recorded(robot):
    tr = simulate(paper_experiment(robot, InterruptAt(50), 1.0))
    assert tr.interrupted and not tr.completed and not tr.diverged
    assert "interrupted" in tr.reason
    assert tr.count == 50 and tr.t.shape == (50,) and tr.q.shape == (50, 3)
    assert np.isfinite(tr.dq_cmd).all()
    np.testing.assert_allclose(tr.t[-1], 0.049, atol=1e-12)


@pytest.mark.parametrize("length", [1, 2, 4])
def test_bad_command_shape_raises(robot, length):
    class WrongLength(Resolver):
        def solve(self, kin, v_ref, ref):
            return Resolution(np.zeros(length))

    with pytest.raises(DimensionError, match=rf"shape \({length},\), expected \(3,\)"):
        simulate(paper_experiment(robot, WrongLength(), 0.01))


# ------------------------------------------------------------------ validation


def test_experiment_validation(robot):
    res = make_resolver("pinv")
    with pytest.raises(
        SimulationError, match=r"duration: expected a finite number > 0 \[s\], got 0.0"
    ):
        paper_experiment(robot, res, 0.0)
    far = Arc.through([0.2, 0.0], 0.08)
    with pytest.raises(SimulationError, match=r"unreachable start: the path starts at"):
        Experiment(robot, far, res, 10.0, 10.0, Q0, 1.0, Simulator(robot))
    with pytest.raises(SimulationError, match=r"outside joint limits: joint2"):
        Experiment(robot, far, res, 10.0, 10.0, [0.0, 3.1, 0.0], 1.0, Simulator(robot))
    with pytest.raises(DimensionError, match=r"gains K: expected a scalar, 2 diagonal"):
        Experiment(robot, far, res, [1.0, 2.0, 3.0], 10.0, Q0, 1.0, Simulator(robot))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"control_period": 0.0}, "control_period: expected a finite time > 0 s"),
        ({"control_period": -1e-3}, "control_period: expected a finite time > 0 s"),
        ({"control_period": math.nan}, "control_period: expected a finite time > 0 s"),
        ({"substeps": -2}, "substeps: expected a positive integer"),
        ({"substeps": True}, "substeps: expected a positive integer"),
        ({"substeps": "4"}, "substeps: expected a positive integer"),
        ({"control_period": math.inf}, "control_period: expected a finite time > 0 s"),
        ({"substeps": 0}, "substeps: expected a positive integer"),
        ({"substeps": 2.5}, "substeps: expected a positive integer"),
        (
            {"integrator": "euler"},
            r"integrator: expected one of \['verlet', 'implicit_servo', 'semi_implicit_euler', 'rk4'\]",
        ),
    ],
)
def test_simulator_validation(robot, kwargs, message):
    with pytest.raises(SimulationError, match=message):
        Simulator(robot, **kwargs)


def test_servo_validation():
    with pytest.raises(SimulationError, match="bandwidth"):
        Servo(bandwidth=0.0)
    with pytest.raises(SimulationError, match="damping_ratio"):
        Servo(damping_ratio=-1.0)


def test_reset_sets_the_state(robot):
    sim = Simulator(robot)
    sim.reset([0.004], Q0, xi_rate=[0.1], dq=[0.1, 0.2, 0.3])
    np.testing.assert_array_equal(sim.xi, [0.004])
    np.testing.assert_array_equal(sim.q, Q0)
    np.testing.assert_array_equal(sim.xi_rate, [0.1])
    np.testing.assert_array_equal(sim.dq, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(sim.q_c, Q0)
    assert sim.t == 0.0 and sim.work_servo == 0.0
    with pytest.raises(DimensionError, match="expected 3 values"):
        sim.reset([0.0], Q0[:2])


def test_implicit_servo_holds_saturated_joints_at_their_limit(robot):
    """A command far beyond the limits: torques clipped at 2 N m, the motion as RK4's.

    The implicit step solves again with the saturated joints held at their
    limit torque; against RK4 with 40 sub-steps the base motion stays
    within 1 % of its size (measured 0.3 %) and the joints reach the same
    speeds once the transient is over.
    """

    def run(**kwargs):
        sim = Simulator(robot, **kwargs)
        sim.reset([0.0], Q0)
        return run_steps(
            sim, 200, cmd=[3.0, -10.0, 5.0], record=lambda s: np.r_[s.dq, s.xi, s.tau_arm]
        )

    a, b = run(), run(integrator=RK4, substeps=40)
    assert np.abs(a[:, 4:]).max() == pytest.approx(2.0, abs=1e-12)  # the effort limit
    assert np.isclose(np.abs(a[:, 4:]), 2.0).any()  # and it was reached
    assert np.abs(a[:, 3] - b[:, 3]).max() < 0.01 * np.abs(b[:, 3]).max()
    np.testing.assert_allclose(a[-1, :3], b[-1, :3], rtol=0.01, atol=1e-3)


def test_explicit_servo_step_past_its_limit_warns(robot):
    """h max eig(M^-1 K_d) is the explicit servo step's stability number; past 2, a warning."""
    sim = Simulator(robot, substeps=4, integrator=EULER)
    sim.reset([0.0], Q0)
    number = sim.servo_stiffness()
    # closed form of the largest eigenvalue, independently: eig(M^-1 K_d) by a dense solve
    M = _mass_matrix(sim)
    kd = np.zeros(4)
    kd[1:] = 2.0 * 1.0 * 150.0 * M.diagonal()[1:]
    assert number == pytest.approx(
        sim.h * np.linalg.eigvals(np.linalg.solve(M, np.diag(kd))).real.max(), rel=1e-12
    )
    assert number < 2.0  # TREP-R, 4 sub-steps: stable (0.67)
    with pytest.warns(UserWarning, match=r"unstable at the start .* substeps >= 2"):
        Simulator(robot, substeps=1, integrator=EULER).reset([0.0], Q0)  # 4 x the step
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Simulator(robot, substeps=1).reset([0.0], Q0)  # implicit: no limit


def test_implicit_step_follows_gravity_set_after_the_simulator(robot):
    """The implicit step runs ABA on a copy of the model: reset() brings its gravity along."""
    a, b = Simulator(robot), Simulator(robot, integrator=RK4, substeps=8)
    robot.model.gravity.linear[:] = [0.5, 0.0, 0.0]  # along the base joint: loads it
    try:
        for sim in (a, b):
            sim.reset([0.0], Q0)
            run_steps(sim, 100, cmd=np.zeros(3))
    finally:
        robot.model.gravity.linear[:] = [0.0, 0.0, -9.81]
    assert np.abs(a.xi).max() > 1e-4  # the arm's weight now loads the base
    np.testing.assert_allclose(a.xi, b.xi, rtol=0.01)


def test_verlet_hot_path_agrees_with_the_general_sub_step(robot, monkeypatch):
    """``_verlet_free`` (no contact, no saturation) is ``_implicit_substep`` in fewer NumPy
    calls: with it switched off the same runs give the same numbers (to rounding): the
    paper's circle, and commands that saturate the torque and run joint 1 into its stop
    (where the hot path hands over to the general one, mid-period)."""

    def circle():
        res = make_resolver("pinv_sc", {"mode": "damped", "lam": 3e-5})
        tr = simulate(paper_experiment(robot, res, 1.0))
        return np.hstack((tr.xi, tr.q, tr.dq, tr.tau))

    def bang():
        sim = Simulator(robot)
        q = Q0.copy()
        q[0] = robot.q_max[0] - 0.15
        sim.reset([0.0], q)
        out, sat, contact, peaks = [], False, False, 0
        for i in range(400):
            sim.step(np.array([6.0, 10.0 * (-1) ** (i // 50), 0.0]))
            sat |= sim.saturated.any()
            contact |= sim.in_contact.any()
            peak = np.zeros(robot.n) if sim.dq_peak is None else sim.dq_peak
            peaks += sim.dq_peak is not None
            out.append(np.r_[sim.x, sim.v, sim.tau_arm, peak])
        assert sat and contact and peaks  # both general-path cases occurred, with sub-steps
        return np.array(out)

    fast = circle(), bang()
    monkeypatch.setattr(
        Simulator, "_verlet_free", lambda self, count, h, speed=None: (0, None, None)
    )
    slow = circle(), bang()
    for a, b in zip(fast, slow):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-11 * np.abs(b).max())


def test_implicit_servo_is_the_same_step_with_and_without_energy_tracking(robot):
    """Energy tracking only adds bookkeeping: the first-order implicit step gives the same
    states either way (it has no hot path of its own; verlet's is for verlet alone), and
    they differ from verlet's."""

    def run(integrator, track):
        sim = Simulator(robot, integrator=integrator, track_energy=track)
        sim.reset([0.0], Q0)
        out = []
        for _ in range(200):
            sim.step(np.array([1.0, -0.5, 0.8]))
            out.append(np.r_[sim.x, sim.v])
        return np.array(out)

    untracked, tracked = run("implicit_servo", False), run("implicit_servo", True)
    np.testing.assert_array_equal(untracked, tracked)
    assert np.abs(untracked - run("verlet", False)).max() > 1e-9


def test_energy_counters_start_at_zero_and_count_only_when_tracking(robot):
    """A simulator stepped from its zero state without a reset: its counters start at 0
    and balance the energy (tracking on); by default they stay 0 (tracking off)."""
    sim = Simulator(robot, track_energy=True)
    assert (sim.work_servo, sim.work_stops, sim.dissipated) == (0.0, 0.0, 0.0)
    assert (sim.t, sim.steps) == (0.0, 0)
    E0 = sim.energy()
    run_steps(sim, 300, cmd=[0.5, -0.4, 0.6])
    assert sim.steps == 300 and sim.t == pytest.approx(0.3, abs=1e-15)
    assert sim.work_servo > 0.0 and sim.dissipated > 0.0 and sim.work_stops == 0.0
    dE = sim.energy() - E0
    assert dE == pytest.approx(sim.work_servo + sim.work_stops - sim.dissipated, rel=0.005)
    plain = Simulator(robot)
    assert not plain.track_energy
    run_steps(plain, 300, cmd=[0.5, -0.4, 0.6])
    assert (plain.work_servo, plain.work_stops, plain.dissipated) == (0.0, 0.0, 0.0)
    np.testing.assert_allclose(plain.x, sim.x, rtol=0, atol=1e-12)  # the same motion


def test_whole_number_substeps_given_as_floats(robot):
    """substeps = 4.0 (a YAML or computed float) is 4 sub-steps; 4.5 is refused."""
    assert Simulator(robot, substeps=4.0).substeps == 4
    with pytest.raises(
        SimulationError, match=r"substeps: expected a positive integer or 'auto', got 4\.5"
    ):
        Simulator(robot, substeps=4.5)


JOINT3_LIMIT = '<limit lower="-2.618" upper="2.618" effort="2.0" velocity="6.0"/>'


def trep_r_joint3(tmp_path, name: str, old: str, new: str) -> Robot:
    """TREP-R with ``old`` replaced by ``new`` in joint 3's ``<limit>`` tag."""
    text = TREP_R_URDF.read_text()
    i = text.rindex(JOINT3_LIMIT)  # joint 3's: the last of the three arm joints
    path = tmp_path / f"{name}.urdf"
    path.write_text(text[:i] + JOINT3_LIMIT.replace(old, new) + text[i + len(JOINT3_LIMIT) :])
    return Robot.from_urdf(path, ["base_x"], Task("tip", ("x", "y")))


def test_a_joint_without_a_velocity_limit_is_not_clamped(tmp_path):
    """URDF velocity = 0 (and effort = 0) means no limit: the servo follows a 20 rad/s
    command on joint 3, which its 6 rad/s limit would clamp."""
    unlimited = trep_r_joint3(tmp_path, "unlimited", 'effort="2.0" velocity="6.0"',
                              'effort="0" velocity="0"')  # fmt: skip
    for r, reached in ((Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x", "y"))), False),
                       (unlimited, True)):  # fmt: skip
        assert (r.dq_max[2] == 0.0) == reached
        sim = Simulator(r)
        sim.reset([0.0], Q0)
        run_steps(sim, 30, cmd=[0.0, 0.0, 20.0])
        moved = sim.q[2] - Q0[2]
        assert (moved > 0.45) == reached and (moved < 0.19) == (not reached), moved


def test_the_unstable_step_warning_suggests_a_stable_count(robot):
    """Semi-implicit Euler at a 2 ms period in one sub-step: h max eig(M^-1 K_d) = 2 x
    4 x 0.67 = 5.4, past its limit of 2; the warning asks for ceil(5.4 / (0.8 x 2)) = 4
    sub-steps, with which the step is stable and nothing is said."""
    one = Simulator(robot, control_period=2e-3, substeps=1, integrator=EULER)
    with pytest.warns(UserWarning, match=r"= 5\.\d+ >= 2\.0\).* substeps >= 4$"):
        one.reset([0.0], Q0)
    four = Simulator(robot, control_period=2e-3, substeps=4, integrator=EULER)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        four.reset([0.0], Q0)
    assert four.servo_stiffness() == pytest.approx(one.servo_stiffness() / 4, rel=1e-12)
    assert 0.8 * 2.0 * 3 < one.servo_stiffness() <= 0.8 * 2.0 * 4
    # 2.5 ms: 6.7 / 1.6 = 4.2, so five (a count from the ratio, not from a difference)
    longer = Simulator(robot, control_period=2.5e-3, substeps=1, integrator=EULER)
    with pytest.warns(UserWarning, match=r"substeps >= 5$"):
        longer.reset([0.0], Q0)
    assert 0.8 * 2.0 * 4 < longer.servo_stiffness() <= 0.8 * 2.0 * 5


def test_auto_substeps_are_at_least_one(robot):
    """However short the control period, "auto" takes one sub-step at least."""
    sim = Simulator(robot, control_period=1e-12)
    sim.reset([0.0], Q0)
    assert sim.substeps == 1 and sim.h == 1e-12
    sim.step(np.zeros(3))
    assert sim.t == 1e-12


def test_repr_names_the_substeps_or_auto(robot):
    assert "substeps='auto'," in repr(Simulator(robot))
    assert "substeps=4," in repr(Simulator(robot, substeps=4))


def test_implicit_servo_step_is_backward_euler_on_the_pd_terms(robot):
    """One implicit_servo sub-step, written out from its definition: the servo's PD terms
    at the end of the step, (M + h D_s + h² K_s) a = τ_base + K_s(r - x - h v) + D_s(v_r -
    v) - nle(x, v), r = x_r + h v_r, the base spring and damper at (x, v); then
    v⁺ = v + h a, x⁺ = x + h v⁺."""
    sim = Simulator(robot, substeps=1, integrator=IMPLICIT)
    sim.reset([0.002], Q0, xi_rate=[0.05], dq=[0.2, -0.3, 0.4])
    x, v, x_r = sim.x.copy(), sim.v.copy(), sim.x_ref.copy()
    sim.step(np.array([0.5, -0.4, 0.6]))
    h, ks, ds, v_r = sim.control_period, sim._ks, sim._ds, sim.v_ref
    model, data = robot.model, robot.model.createData()
    M = pin.crba(model, data, x)
    nle = pin.rnea(model, data, x, v, np.zeros(model.nv))
    tau_base = -robot.K_b[0, 0] * x[0] - robot.D_b[0, 0] * v[0]
    rhs = ks * (x_r + h * v_r - x - h * v) + ds * (v_r - v) - nle
    rhs[0] += tau_base
    a = np.linalg.solve(M + np.diag(h * ds + h * h * ks), rhs)
    v_new = v + h * a
    np.testing.assert_allclose(sim.v, v_new, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sim.x, x + h * v_new, rtol=0, atol=1e-15)
    assert np.abs(ks[1:]).min() > 0 and ks[0] == 0.0  # the servo acts on the arm only


def test_rk4_warns_past_its_stability_limit_only(robot):
    """RK4's limit is 2√2 ≈ 2.785: TREP-R in one sub-step of 1 ms (h max eig = 2.7) is
    quiet, of 1.2 ms (3.2) warns."""
    quiet = Simulator(robot, substeps=1, integrator=RK4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quiet.reset([0.0], Q0)
    assert 2.5 < quiet.servo_stiffness() < 2.785
    loud = Simulator(robot, control_period=1.2e-3, substeps=1, integrator=RK4)
    with pytest.warns(UserWarning, match=r"rk4 with 1 sub-steps: .*>= 2\.785") as record:
        loud.reset([0.0], Q0)
    assert 2.785 < loud.servo_stiffness() < 3.6
    assert record[0].filename == __file__  # the warning points at the caller's line


def test_auto_substeps_stop_at_their_maximum(robot):
    """A servo a thousand times stiffer than the default asks for about 300 sub-steps of
    the implicit step: "auto" takes 64 (AUTO_MAX_SUBSTEPS), not more, and says so; with no
    servo, one."""
    stiff = Simulator(robot, servo=Servo(bandwidth=150e3))
    with pytest.warns(UserWarning, match=r"the servo's stiffness asks 333 sub-steps.*takes 64"):
        stiff.reset([0.0], Q0)
    assert stiff.substeps == 64 and stiff.h == pytest.approx(1e-3 / 64, rel=1e-15)
    free = Simulator(robot, servo=None)
    free.reset([0.0], Q0)
    assert free.substeps == 1


def test_words_from_a_recipe_compare_by_value(robot):
    """ "auto" and "rk4" read from YAML are new string objects, not the code's literals:
    the same simulator either way."""
    auto, rk4 = "".join(list("auto")), "".join(list("rk4"))
    assert auto is not "auto" and rk4 is not "rk4"  # noqa: F632 - the point of the test
    a, b = Simulator(robot, substeps=auto, integrator=rk4), Simulator(robot, integrator="rk4")
    for sim in (a, b):
        sim.reset([0.002], Q0)
        run_steps(sim, 50, cmd=[0.5, -0.4, 0.6])
    assert a.auto_substeps and a.substeps == b.substeps
    np.testing.assert_array_equal(a.x, b.x)


def test_servo_reference_stays_within_the_limits_when_every_joint_pushes(tmp_path):
    """All three joints driven into their upper limits at once (joint 3's range made
    asymmetric, [-2.618, 1.2]), then a creeping +1e-4 rad/s: the servo's reference q_c
    never passes a limit (beyond rounding), however many joints are at theirs."""
    r = trep_r_joint3(tmp_path, "asymmetric", 'upper="2.618"', 'upper="1.2"')
    assert r.q_max[2] == 1.2
    sim = Simulator(r)
    sim.reset([0.0], Q0)
    top = []
    for cmd, steps in ((6.0, 900), (1e-4, 20)):
        for _ in range(steps):
            sim.step(np.full(3, cmd))
            top.append(sim.q_c - r.q_max)
    top = np.array(top)
    assert np.all(top[:900].max(axis=0) > -1e-9)  # every joint reached its limit
    assert np.all(top <= 1e-12), top.max(axis=0)
    # joint 3 alone, the others inside their ranges
    sim.reset([0.0], Q0)
    alone = []
    for _ in range(500):
        sim.step(np.array([0.0, 0.0, 6.0]))
        alone.append(sim.q_c[2] - r.q_max[2])
    assert max(alone) > -1e-9 and max(alone) <= 1e-12
    assert np.all(np.abs(sim.q_c[:2] - Q0[:2]) < 1e-9)


def test_an_effort_limit_below_one_newton_metre_saturates(tmp_path):
    """Joint 3 with effort 0.05 N m: a fast command holds its servo torque at 0.05 (an
    effort limit is a limit whatever its size; 0 means none)."""
    r = trep_r_joint3(tmp_path, "weak", 'effort="2.0"', 'effort="0.05"')
    assert r.tau_max[2] == 0.05
    sim = Simulator(r)
    sim.reset([0.0], Q0)
    peak, held = 0.0, False
    for _ in range(50):
        sim.step(np.array([0.0, 0.0, 6.0]))
        peak = max(peak, abs(sim.tau_arm[2]))
        held |= bool(sim.saturated[2])
    assert held and peak == pytest.approx(0.05, rel=1e-12)


def test_a_velocity_limit_below_one_clamps(tmp_path):
    """Joint 3 limited to 0.5 rad/s: a 2 rad/s command moves it at 0.5 (a velocity limit
    is a limit whatever its size; 0 means none)."""
    r = trep_r_joint3(tmp_path, "slow", 'velocity="6.0"', 'velocity="0.5"')
    assert r.dq_max[2] == 0.5
    sim = Simulator(r)
    sim.reset([0.0], Q0)
    run_steps(sim, 200, cmd=[0.0, 0.0, 2.0])
    assert sim.q_c[2] - Q0[2] == pytest.approx(0.5 * 0.2, rel=1e-9)  # the reference's rate
    assert 0.08 < sim.q[2] - Q0[2] < 0.101
