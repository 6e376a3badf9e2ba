"""Tests of the servo's guards and the end stops (trep_pin.servo, in trep_pin.simulation)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin
import pytest
from conftest import Q0, make_trep_r

from trep_pin.exceptions import SimulationError
from trep_pin.servo import EndStops, Servo
from trep_pin.simulation import Simulator

VERLET, IMPLICIT, RK4 = "verlet", "implicit_servo", "rk4"


@pytest.fixture(scope="module")
def robot():
    return make_trep_r()


@pytest.fixture(scope="module")
def robot_undamped():
    return make_trep_r(damping=0.0)


def record(sim, steps, cmd, *fields):
    out = []
    for _ in range(steps):
        sim.step(np.asarray(cmd, float))
        out.append(np.concatenate([np.atleast_1d(getattr(sim, f)).astype(float) for f in fields]))
    return np.array(out)


# ------------------------------------------------------------- the pieces


def test_reference_rate_keeps_the_integral_within_the_limits():
    lo, hi, T = np.array([-1.0, -1.0, -np.inf]), np.array([1.0, 1.0, np.inf]), 1e-3
    q_c = np.array([0.9995, -0.2, 5.0])
    rate = Servo.reference_rate(np.array([6.0, -6.0, 6.0]), q_c, lo, hi, T)
    # joint 0 lands exactly on its limit, joint 1 is far from it, joint 2 has none
    np.testing.assert_allclose(rate, [0.5, -6.0, 6.0], rtol=1e-12)
    assert q_c[0] + rate[0] * T == pytest.approx(1.0, abs=1e-15)
    # at the limit: no motion outward, any motion inward
    at = np.array([1.0, -1.0, 0.0])
    np.testing.assert_array_equal(
        Servo.reference_rate(np.array([3.0, -3.0, 1.0]), at, lo, hi, T), [0.0, 0.0, 1.0]
    )
    np.testing.assert_array_equal(
        Servo.reference_rate(np.array([-3.0, 3.0, 1.0]), at, lo, hi, T), [-3.0, 3.0, 1.0]
    )


def test_unwind_holds_the_integral_within_reach_where_saturated():
    q_c, q = np.array([0.5, 0.5, 0.5]), np.zeros(3)
    kp, tau_max = np.array([100.0, 100.0, 0.0]), np.array([2.0, 2.0, 2.0])
    out = Servo.unwind(q_c, q, np.array([True, False, True]), kp, tau_max)
    # saturated: q_c within q +- tau_max / kp = 0.02; not saturated: untouched; kp = 0: free
    np.testing.assert_allclose(out, [0.02, 0.5, 0.5])


def test_parameter_checks():
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(SimulationError, match="bandwidth"):
            Servo(bandwidth=bad)
        with pytest.raises(SimulationError, match="end stops bandwidth"):
            EndStops(bandwidth=bad)
    with pytest.raises(SimulationError, match="end stops damping_ratio"):
        EndStops(damping_ratio=-0.1)


# ------------------------------------------------------------- end stops


@pytest.mark.parametrize("side", [1.0, -1.0], ids=["upper", "lower"])
@pytest.mark.parametrize("integrator,substeps", [(VERLET, 2), (IMPLICIT, 2), (RK4, 40)])
def test_free_joint_thrown_into_its_stop(robot_undamped, integrator, substeps, side):
    """No servo: joint 1 hits its upper (lower) stop at 3 rad/s and is stopped within
    v0 / (omega_c e) (a critically damped contact's largest penetration, for the
    joint's own inertia: measured 3.3e-4 rad against 1.1e-3); the energy lost is the
    stops' work (to 0.2 % of the moving energy: near a stop the control period is
    split finer, h omega_c <= 0.1, so the contact is resolved)."""
    r = robot_undamped
    stop = r.q_max[0] if side > 0 else r.q_min[0]
    sim = Simulator(r, servo=None, substeps=substeps, integrator=integrator, track_energy=True)
    q = Q0.copy()
    q[0] = stop - side * 0.05
    sim.reset([0.0], q, dq=[3.0 * side, 0.0, 0.0])
    E0 = sim.energy()
    e0 = pin.computeKineticEnergy(sim.model, sim.data, sim.x, sim.v)  # the base is at rest
    rec = record(sim, 400, np.zeros(3), "q", "in_contact")
    assert rec[:, 3].any()  # it hit the stop
    past = side * (rec[:, 0] - stop)
    assert past.max() < 3.0 / (EndStops().bandwidth * math.e)
    assert past.max() > 0.0  # a real contact, not a software limit
    assert sim.work_stops < -0.01 * e0  # the stop took energy
    assert sim.energy() - E0 == pytest.approx(sim.work_stops, abs=2e-3 * e0)


def test_near_a_stop_means_within_two_periods_at_the_joints_speed():
    """Joint 1 limited to (-1, 2.5) rad, off centre: at rest anywhere inside it is not near
    a stop; 0.01 rad below the upper one it is near at 7 rad/s (two periods cover 0.014
    rad), not at 4 rad/s (0.008 rad)."""
    robot = make_trep_r(joint_limits={"joint1": (-1.0, 2.5)})
    sim = Simulator(robot)
    for q1 in (-0.9, 0.0, 0.75, 1.2, 2.4):
        sim.reset([0.0], [q1, *Q0[1:]])
        assert not sim._near_stop(), q1
    for speed, near in ((4.0, False), (7.0, True), (-7.0, True)):
        sim.reset([0.0], [2.49, *Q0[1:]], dq=[speed, 0.0, 0.0])
        assert bool(sim._near_stop()) is near, speed
    sim.reset([0.0], [2.51, *Q0[1:]])  # past it, at rest
    assert sim._near_stop()


@pytest.mark.parametrize("side", ["lower", "upper"])
def test_a_joint_limited_on_one_side_is_tested_for_its_stop_at_every_period(side):
    """A limit set on the model on one side only (the other infinite, on every joint):
    no cheap range test can tell such a joint far from its stop, so it is always near
    one, and a position past its stop is in contact with it."""
    robot = make_trep_r()
    keep = robot.q_min.copy() if side == "lower" else robot.q_max.copy()
    robot.q_min, robot.q_max = np.full(3, -np.inf), np.full(3, np.inf)
    if side == "lower":
        robot.q_min = keep
    else:
        robot.q_max = keep
    sim = Simulator(robot)
    sim.reset([0.0], [0.5, 0.3, -0.3])
    assert sim._near_stop()  # at rest, mid-way
    first, *others = np.arange(sim.model.nv)[sim._av]  # the arm's coordinates
    x = sim.x.copy()
    x[first] = keep[0] - 0.01 if side == "lower" else keep[0] + 0.01
    contact, limit = sim._contact(x)
    assert contact[first] and limit[first] == keep[0]
    assert not contact[others].any()


@pytest.mark.parametrize("integrator", [VERLET, RK4])
@pytest.mark.parametrize("side", ["lower", "upper"])
def test_a_joint_at_rest_exactly_on_its_limit_is_not_in_contact(robot, side, integrator):
    """Nothing moves TREP-R held still (no gravity in its plane): a joint started on its
    limit to the bit stays there, touching its stop without pressing it (a contact is a
    position past the limit)."""
    q = Q0.copy()
    q[0] = robot.q_min[0] if side == "lower" else robot.q_max[0]
    sim = Simulator(robot, integrator=integrator)
    sim.reset([0.0], q)
    rec = record(sim, 5, np.zeros(3), "q", "in_contact", "tau_stop")
    assert np.all(rec[:, 0] == q[0])
    assert not rec[:, 3:].any()


def test_servo_cannot_push_a_joint_through_its_limit(robot):
    """A command into the limit: the servo's reference stops on the limit (software
    limit) and the joint, braked by the stop, stays within it by the stop's give
    under the full effort (tau_max / k_c) plus the impact (v0 / (omega_c e))."""
    hi = robot.q_max[0]
    sim = Simulator(robot)
    q = Q0.copy()
    q[0] = hi - 0.2
    sim.reset([0.0], q)
    rec = record(sim, 600, [6.0, 0.0, 0.0], "q", "q_c", "tau_arm", "in_contact")
    assert rec[:, 3].max() == pytest.approx(hi, abs=1e-12)  # q_c reaches the limit ...
    assert np.all(rec[:, 3] <= hi + 1e-12)  # ... and never passes it
    M11 = sim.robot.kinematics(sim.xi, sim.q).H_m[0, 0]
    give = EndStops().penetration(M11, robot.tau_max[0]) + 6.0 / (EndStops().bandwidth * math.e)
    assert rec[:, 0].max() - hi < give
    arrived = np.flatnonzero(rec[:, 0] > hi - 1e-4)[0]
    # then it stays on the limit: the impact rings the base (1 cm), which rocks the joint
    # on its stop; the servo holds it there and, once the impact is over, does not push
    # it into the stop (in contact, its torque points away from the stop or is small)
    assert np.abs(rec[arrived:, 0] - hi).max() < 1e-3
    later = np.arange(rec.shape[0]) > arrived + 50
    pressing = rec[later & (rec[:, 9] > 0), 6]
    assert pressing.size > 0 and pressing.max() < 0.01 * robot.tau_max[0]


def test_stops_off_lets_a_free_joint_through(robot_undamped):
    """The control case of the test above: without stops the joint passes its limit."""
    r = robot_undamped
    sim = Simulator(r, servo=None, end_stops=None)
    q = Q0.copy()
    q[0] = r.q_max[0] - 0.05
    sim.reset([0.0], q, dq=[3.0, 0.0, 0.0])
    rec = record(sim, 100, np.zeros(3), "q")
    assert rec[:, 0].max() > r.q_max[0] + 0.1


# ------------------------------------------------------------ anti-windup


def test_anti_windup_bounds_the_integral_while_the_torque_saturates(robot, monkeypatch):
    """A 6 rad/s step needs more than the 2 N m the motor has: while the torque is at
    its limit q_c stays within tau_max / k_p of q, and the joint reaches the command
    without overshoot beyond a few %.  Without anti-windup (control case) q_c runs
    0.1 rad ahead and the joint overshoots to 9.5 rad/s, past its velocity limit."""

    def run():
        sim = Simulator(robot)
        sim.reset([0.0], Q0)
        return sim, record(sim, 300, [6.0, 0.0, 0.0], "q", "q_c", "dq", "saturated")

    sim, rec = run()
    lag, dq1, sat = rec[:, 3] - rec[:, 0], rec[:, 6], rec[:, 9].astype(bool)
    assert sat.sum() > 10  # the torque did saturate
    kp = Servo().gain_factors()[0] * robot.kinematics(sim.xi, Q0).H_m[0, 0]
    assert np.abs(lag).max() < 1.5 * robot.tau_max[0] / kp
    assert dq1.max() < 1.05 * 6.0
    np.testing.assert_allclose(dq1[-50:], 6.0, rtol=5e-3)  # the base rocks it a little

    monkeypatch.setattr(Servo, "unwind", staticmethod(lambda q_c, q, s, kp, t: q_c))
    _, rec = run()
    assert np.abs(rec[:, 3] - rec[:, 0]).max() > 10 * robot.tau_max[0] / kp
    assert rec[:, 6].max() > 1.3 * 6.0


@pytest.mark.parametrize(
    ("key", "value", "expect"),
    [
        ("simulation.end_stops.bandwidth", 0.0, r"expected a finite number > 0 \[rad/s\]"),
        ("simulation.end_stops.bandwidth", -5.0, r"expected a finite number > 0 \[rad/s\]"),
        ("simulation.end_stops.bandwidth", math.inf, "expected a finite number"),
        ("simulation.end_stops.damping_ratio", -0.5, "expected a finite number >= 0"),
        ("simulation.end_stops.damping_ratio", "critical", "expected a number"),
        ("simulation.servo.bandwidth", 0.0, "expected a finite number > 0"),
        ("simulation.substeps", "many", "expected an integer >= 1 or 'auto'"),
        ("simulation.substeps", 0, "expected an integer >= 1 or 'auto'"),
        ("simulation.integrator", "euler", r"expected one of \['verlet'"),
    ],
)
def test_bad_servo_and_stop_keys_name_file_and_key(key, value, expect):
    from conftest import ROOT

    from trep_pin.exceptions import RecipeError
    from trep_pin.recipe import load_recipe

    path = ROOT / "recipes" / "trep_r_pinv_sc.yaml"
    with pytest.raises(RecipeError, match=expect) as err:
        load_recipe(path).with_overrides({key: value})
    assert err.value.key == key and err.value.source == str(path)


def test_end_stop_settings_reach_the_simulator():
    from conftest import ROOT

    from trep_pin.recipe import build_experiment, load_recipe

    recipe = load_recipe(ROOT / "recipes" / "trep_r_pinv_sc.yaml").with_overrides(
        {"simulation.end_stops": {"bandwidth": 400.0, "damping_ratio": 0.7}}
    )
    sim = build_experiment(recipe).simulator
    assert sim.end_stops == EndStops(400.0, 0.7)
    assert sim.substeps == 1 and sim.auto_substeps  # 'auto' until the run starts


# ------------------------------------------------- closed-loop response, feed-forward
ROTOR_URDF = """<robot name="rotor">
  <link name="world"/>
  <joint name="base_x" type="prismatic">
    <parent link="world"/><child link="base"/><axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.1" effort="0" velocity="10"/>
    <compliance stiffness="1000.0" damping="0.0"/>
  </joint>
  <link name="base"><inertial><mass value="1.0"/>
    <inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="rotor" type="revolute">
    <parent link="base"/><child link="disc"/><axis xyz="0 0 1"/>
    <limit lower="-100" upper="100" effort="100" velocity="10"/>
  </joint>
  <link name="disc"><inertial><mass value="0.5"/>
    <inertia ixx="1e-3" iyy="1e-3" izz="2e-3" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="tip_joint" type="fixed">
    <parent link="disc"/><child link="tip"/><origin xyz="0.1 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
"""


def servo_step_response(t, omega, zeta):
    r"""Joint velocity over the commanded velocity after a command step, in closed form.

    A joint of constant inertia :math:`M` under :math:`\tau = M(\omega^2 (q_c - q) +
    2\zeta\omega(\dot q_c - \dot q))`, :math:`\dot q_c = v` from rest: :math:`z = q - q_c`
    obeys :math:`\ddot z + 2\zeta\omega\dot z + \omega^2 z = 0`, :math:`z(0) = 0`,
    :math:`\dot z(0) = -v`, and :math:`\dot q/v = 1 + \dot z/v`.
    """
    if zeta < 1.0:
        wd = omega * math.sqrt(1.0 - zeta**2)
        return 1.0 - np.exp(-zeta * omega * t) * (
            np.cos(wd * t) - zeta * omega / wd * np.sin(wd * t)
        )
    if zeta == 1.0:
        return 1.0 - np.exp(-omega * t) * (1.0 - omega * t)
    r1, r2 = -omega * (zeta - math.sqrt(zeta**2 - 1)), -omega * (zeta + math.sqrt(zeta**2 - 1))
    # z = a e^{r1 t} + b e^{r2 t}, a + b = 0, a r1 + b r2 = -1
    a = -1.0 / (r1 - r2)
    return 1.0 + a * (r1 * np.exp(r1 * t) - r2 * np.exp(r2 * t))


def rise_and_overshoot(t, y):
    """10-90 % rise time (linear interpolation) and overshoot of a unit step response."""

    def crossing(level):
        i = int(np.argmax(y >= level))
        return t[i - 1] + (level - y[i - 1]) / (y[i] - y[i - 1]) * (t[i] - t[i - 1])

    return crossing(0.9) - crossing(0.1), float(y.max() - 1.0)


@pytest.fixture(scope="module")
def rotor(tmp_path_factory):
    """A disc turning about its own axis on a translating base: constant inertia
    2e-3 kg m², no coupling with the base (its centre of mass stays on the axis)."""
    from trep_pin.robot import Robot
    from trep_pin.task import Task

    path = tmp_path_factory.mktemp("rotor") / "rotor.urdf"
    path.write_text(ROTOR_URDF)
    return Robot.from_urdf(path, ["base_x"], Task("tip", ("x", "y")))


@pytest.mark.parametrize("omega, zeta", [(150.0, 1.0), (150.0, 0.5), (80.0, 0.7), (150.0, 2.0)])
def test_servo_step_response_follows_its_bandwidth_and_damping_ratio(rotor, omega, zeta):
    """Rise time and overshoot of the simulated joint velocity against ω_s and ζ_s.

    Control period 0.1 ms (h ω_s ≤ 0.015): the verlet step's second-order error,
    ~(h ω_s)², is 2e-4 of the step; the tolerances are 10 times that.
    """
    assert rotor.kinematics(np.zeros(1), np.zeros(1)).H_m[0, 0] == pytest.approx(2e-3)  # M_ii
    sim = Simulator(rotor, control_period=1e-4, substeps=1,
                    servo=Servo(bandwidth=omega, damping_ratio=zeta))  # fmt: skip
    sim.reset(np.zeros(1), np.zeros(1))
    v, steps = 1.0, 800
    y = record(sim, steps, [v], "dq")[:, 0] / v
    t = 1e-4 * np.arange(1, steps + 1)
    exact = servo_step_response(t, omega, zeta)
    assert np.abs(y - exact).max() < 2e-3
    rise, overshoot = rise_and_overshoot(t, y)
    rise0, overshoot0 = rise_and_overshoot(t, exact)
    assert rise == pytest.approx(rise0, rel=2e-2)
    assert overshoot == pytest.approx(overshoot0, abs=2e-3)
    if zeta == 1.0:  # critical damping with the servo's zero: peak 1 + e^-2 at t = 2 / ω_s
        assert overshoot0 == pytest.approx(math.exp(-2.0), rel=1e-3)
        assert t[np.argmax(y)] == pytest.approx(2.0 / omega, abs=2e-4)


def test_gravity_feed_forward_follows_the_arm_every_period(root):
    """The feed-forward is g(q) at the start of each control period, and a held vertical
    arm sits on its servo reference (no static error)."""
    from trep_pin.robot import Robot
    from trep_pin.task import Task

    # a stiff, well-damped base, so that the arm comes to rest
    robot = Robot.from_urdf(root / "robots" / "vertical_3r.urdf", ["base_x"],
                            Task("tip", ("x", "z")), 1e5, 700.0)  # fmt: skip
    sim = Simulator(robot)
    sim.reset(np.zeros(1), Q0)
    data = robot.model.createData()
    av = robot.arm_v
    cmd = np.array([1.0, -0.5, 0.8])
    for i in range(400):
        g = pin.computeGeneralizedGravity(robot.model, data, sim.x.copy())
        sim.step(cmd if i < 300 else np.zeros(3))
        np.testing.assert_allclose(sim.tau_ff[av], g[av], rtol=1e-12, atol=1e-12)
    assert np.abs(g[av]).max() > 0.1  # [N m]: gravity loads the joints
    for _ in range(400):
        sim.step(np.zeros(3))
    # held still: q = q_c to rounding (a feed-forward frozen at the start would leave
    # Δg / (M_ii ω_s²), 1.1e-3 rad here)
    assert np.abs(sim.dq).max() < 1e-9
    assert np.abs(sim.q - sim.q_c).max() < 1e-9


@pytest.mark.parametrize(
    "integrator, z", [("verlet", 8.0), ("implicit_servo", 8.0), ("semi_implicit_euler", 1.0),
                      ("rk4", 1.4)],
)  # fmt: skip
@pytest.mark.parametrize("period", [1e-3, 4e-3, 2e-2])
def test_auto_substeps_resolve_the_servo_s_stiffest_mode(robot, integrator, z, period):
    """``substeps: auto``: ⌈T λ_max(M⁻¹K_d) / z⌉ sub-steps, z = 8 for the implicit steps and
    half the stability limit (1, 1.4) for the explicit ones; λ_max computed here from the
    mass matrix and K_d = 2 ζ_s ω_s M_ii."""
    sim = Simulator(robot, control_period=period, integrator=integrator)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an explicit step past its limit warns
        sim.reset(np.zeros(1), Q0)
    M = pin.crba(robot.model, robot.model.createData(), sim.x)
    kd = np.zeros(robot.model.nv)
    kd[robot.arm_v] = 2.0 * 1.0 * 150.0 * M.diagonal()[robot.arm_v]
    lam = np.linalg.eigvals(np.linalg.solve(M, np.diag(kd))).real.max()
    assert sim.substeps == min(max(1, math.ceil(period * lam / z - 1e-9)), 64)
    assert sim.h == pytest.approx(period / sim.substeps)
    assert sim.substeps > 1 or period == 1e-3


@pytest.mark.parametrize(("number", "substeps"), [(16.0, 2), (16.0 * (1 + 1e-6), 3), (8.0, 1)])
def test_a_stiffness_exactly_at_a_sub_step_s_limit_takes_that_many(robot, number, substeps):
    """T λ_max = 16 with z = 8 (verlet) is exactly two sub-steps' worth: 2, not 3 (the
    rounding guard of ⌈·⌉); just above it, 3."""
    sim = Simulator(robot, control_period=1e-3)
    sim.servo_stiffness = lambda: number  # h λ_max with h = T while the count is made
    sim.reset(np.zeros(1), Q0)
    assert sim.substeps == substeps and sim.h == pytest.approx(1e-3 / substeps)


def test_near_a_stop_the_period_is_split_so_that_h_omega_c_is_0_1(robot):
    sim = Simulator(robot, substeps=2)
    sim.reset(np.zeros(1), Q0)
    assert sim._contact_substeps() == 10  # T ω_c / 0.1 = 1e-3 * 1000 / 0.1
    assert Simulator(robot, substeps=20)._contact_substeps() == 20  # never fewer
    assert Simulator(robot, end_stops=EndStops(bandwidth=2000.0))._contact_substeps() == 20


def test_servo_and_stop_defaults_are_the_readme_s():
    import yaml
    from conftest import ROOT

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    lines = [line.split("#")[0] for line in text.splitlines()]
    servo = yaml.safe_load(next(x for x in lines if x.strip().startswith("servo: {bandwidth")))
    stops = yaml.safe_load(next(x for x in lines if x.strip().startswith("end_stops: {bandwidth")))
    assert Servo() == Servo(**servo["servo"])
    assert EndStops() == EndStops(**stops["end_stops"])


def test_servo_and_stops_are_frozen():
    import dataclasses

    for obj in (Servo(), EndStops()):
        with pytest.raises(dataclasses.FrozenInstanceError):
            obj.bandwidth = 1.0


def test_end_stop_gains_and_penetration():
    stops = EndStops(bandwidth=200.0, damping_ratio=0.7)
    assert stops.gain_factors() == (40000.0, 280.0)
    # pressed by 3 N m on a joint of inertia 0.5 kg m^2: 3 / (0.5 * 200^2)
    np.testing.assert_allclose(
        stops.penetration([0.5, 2.0], [3.0, 4.0]), [1.5e-4, 5e-5], rtol=1e-15
    )
    assert EndStops(damping_ratio=0.0).gain_factors() == (1e6, 0.0)  # an undamped stop is allowed


def test_end_stop_bandwidth_below_one_rad_per_second_is_allowed():
    assert EndStops(bandwidth=0.5).gain_factors() == (0.25, 1.0)


def test_the_servo_s_pieces_work_on_an_instance_too():
    s = Servo()
    lo, hi = np.array([-1.0]), np.array([1.0])
    np.testing.assert_array_equal(
        s.reference_rate(np.array([2.0]), np.zeros(1), lo, hi, 1e-3), [2.0]
    )
    out = s.unwind(
        np.array([0.5]), np.zeros(1), np.array([True]), np.array([100.0]), np.array([2.0])
    )
    np.testing.assert_allclose(out, [0.02])


def test_reference_rate_outside_the_range_stops_outward_motion_only():
    """q_c 10 mrad below / above its range (after a limit moved, say): no command pushes it
    further out, none pulls it back on its own, an inward one passes."""
    lo, hi, T = np.array([-1.0, -1.0]), np.array([1.0, 1.0]), 1e-3
    q_c = np.array([-1.01, 1.01])
    rate = Servo.reference_rate
    np.testing.assert_array_equal(rate(np.zeros(2), q_c, lo, hi, T), [0.0, 0.0])
    np.testing.assert_array_equal(rate(np.array([-3.0, 3.0]), q_c, lo, hi, T), [0.0, 0.0])
    np.testing.assert_array_equal(rate(np.array([0.5, -0.5]), q_c, lo, hi, T), [0.5, -0.5])


def test_unwind_below_the_band_small_gains_and_joints_without_gain():
    """q_c below q - band is raised to it; a gain below 1 still bounds it; a joint without gain
    (kp = 0), saturated or not, is left, without a division by zero."""
    q_c = np.array([-0.5, 0.5, 5.0, 5.0])  # the last two beyond any tau_max / 1 too
    q = np.array([0.1, 0.0, 0.0, 0.0])
    kp = np.array([100.0, 0.5, 0.0, 0.0])
    tau_max = np.full(4, 2.0)
    saturated = np.array([True, True, True, False])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = Servo.unwind(q_c, q, saturated, kp, tau_max)
    np.testing.assert_allclose(out, [0.1 - 0.02, 0.5, 5.0, 5.0])
    out = Servo.unwind(
        np.array([5.0]), np.zeros(1), np.array([True]), np.array([0.5]), np.array([2.0])
    )
    np.testing.assert_allclose(out, [4.0])  # within q + tau_max / kp = 4
