"""Tests of the sub-step rule (trep_pin.step_rule): the base's modes against closed forms
and a free vibration, and ``substeps="auto"`` on a stiff base against finer steps."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from conftest import Q0, make_trep_r

from trep_pin.convergence import reference_simulator
from trep_pin.experiment import Experiment
from trep_pin.kinematics import mass_matrix
from trep_pin.metrics import summarize
from trep_pin.paths import Arc
from trep_pin.resolvers import make_resolver
from trep_pin.run import simulate
from trep_pin.simulation import Simulator
from trep_pin.step_rule import AUTO_BASE, base_modes, substeps_for

STIFF = 1e7  # [N/m]: TREP-R's base mode with the arm free at about 3.8e3 rad/s


def _schur(robot, x):
    """The base's inertia with the arm free, M_bb - M_ba M_aa^-1 M_ab, computed apart."""
    M = mass_matrix(robot.model, robot.model.createData(), x)
    b, a = robot.base_v, robot.arm_v
    Mbb, Mba, Maa = M[np.ix_(b, b)], M[np.ix_(b, a)], M[np.ix_(a, a)]
    return Mbb - Mba @ np.linalg.solve(Maa, Mba.T), M


def test_base_modes_are_the_spring_and_damper_over_the_free_arm_inertia():
    r = make_trep_r()
    x = r.full_q([0.0], Q0)
    m_free, M = _schur(r, x)
    omega, rate = base_modes(M, r.base_v, r.K_b, r.D_b)
    k, d = float(r.K_b[0, 0]), float(r.D_b[0, 0])
    assert omega == pytest.approx(math.sqrt(k / m_free[0, 0]), rel=1e-12)
    assert rate == pytest.approx(d / m_free[0, 0], rel=1e-12)
    held = math.sqrt(k / M[0, 0])  # the arm held: the whole mass on the spring
    assert omega > 1.2 * held  # free, the arm's links follow the base only in part


def test_the_free_arm_vibrates_at_the_base_mode():
    """No servo: a deflected base swings with the unactuated arm at omega_b, as measured
    from the zero crossings of 3 s of free motion (the linear limit: 1 um)."""
    r = make_trep_r(damping=[0.0])
    sim = Simulator(r, servo=None)
    sim.reset([1e-6], Q0)
    omega = sim.base_modes()[0]
    xi = [float(sim.xi[0])]
    for _ in range(3000):
        sim.step(np.zeros(r.n))
        xi.append(float(sim.xi[0]))
    xi = np.array(xi)
    s = np.flatnonzero(np.sign(xi[:-1]) != np.sign(xi[1:]))
    crossings = s + xi[s] / (xi[s] - xi[s + 1])  # linear interpolation, in steps
    period = 2.0 * np.mean(np.diff(crossings)) * 1e-3
    assert len(crossings) >= 15  # eight periods
    assert 2.0 * math.pi / period == pytest.approx(omega, rel=1e-4)


def test_substeps_for_takes_the_stricter_mode_and_says_which():
    assert substeps_for(1e-3, 100.0, 10.0, 8.0, 0.25) == (1, "")
    assert substeps_for(1e-3, 24e3, 10.0, 8.0, 0.25) == (3, "the servo's stiffness asks")
    assert substeps_for(1e-3, 100.0, 3e3, 8.0, 0.25) == (12, "the base spring's mode asks")
    assert substeps_for(1e-3, 0.0, 2e3, 8.0, 0.25)[0] == 8  # an exact multiple: not 9


def test_auto_resolves_a_stiff_base_where_one_step_is_off():
    """A base of 1e7 N/m under TREP-R on the paper's circle (0.3 s): "auto" takes
    ceil(T omega_b / 0.25) sub-steps and its largest deflection is within 0.5 % of 48
    sub-steps'; one sub-step, what the servo alone asks, is more than 1 % off (1.9 %; 3 %
    before the periods with a torque held at its limit took the finer step of
    step_rule.HELD_STIFFNESS, which the start's transient has)."""
    r = make_trep_r(stiffness=[STIFF])
    m_free, _ = _schur(r, r.full_q([0.0], Q0))
    expect = math.ceil(1e-3 * math.sqrt(STIFF / m_free[0, 0]) / AUTO_BASE)
    peaks = {}
    for n in ("auto", 1, 48):
        sim = Simulator(r, substeps=n)
        path = Arc.through(r.tip_position([0.0], Q0), 0.04, duration=1.0)
        exp = Experiment(r, path, make_resolver("pinv_sc", {"lam": 3e-5}), K=10.0, G_b=10.0,
                         q0=Q0, duration=0.3, simulator=sim)  # fmt: skip
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # one sub-step warns (below)
            peaks[n] = summarize(simulate(exp)).max_abs_xi
        if n == "auto":
            assert sim.substeps == expect and 10 < expect < 64
    assert peaks["auto"] == pytest.approx(peaks[48], rel=5e-3)
    assert abs(peaks[1] / peaks[48] - 1.0) > 0.01


def test_too_few_substeps_for_the_base_warn_and_the_default_base_does_not():
    stiff = Simulator(make_trep_r(stiffness=[STIFF]), substeps=2)
    with pytest.warns(UserWarning, match=r"substeps 2: the base spring's mode .* 16 sub-steps"):
        stiff.reset([0.0], Q0)
    for sim in (Simulator(make_trep_r(), substeps=1), Simulator(make_trep_r())):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            sim.reset([0.0], Q0)
        assert sim.substeps == 1


def test_auto_past_its_maximum_warns():
    sim = Simulator(make_trep_r(stiffness=[1e9]))
    with pytest.warns(UserWarning, match=r"the base spring's mode asks 154 sub-steps.*takes 64"):
        sim.reset([0.0], Q0)
    assert sim.substeps == 64


def test_the_convergence_reference_resolves_the_base_too():
    """A run of one sub-step on the stiff base: its RK4 reference takes enough sub-steps
    for h omega_b <= 0.25 (16), not the 11 the servo alone asks."""
    r = make_trep_r(stiffness=[STIFF])
    sim = Simulator(r, substeps=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim.reset([0.0], Q0)
    ref = reference_simulator(sim)
    omega = sim.base_modes()[0]
    assert ref.substeps == math.ceil(1e-3 * omega / 0.25 - 1e-9) == 16
    soft = Simulator(make_trep_r(), substeps=1)
    soft.reset([0.0], Q0)
    assert reference_simulator(soft).substeps == 11  # the servo's, as before


def test_a_soft_base_mode_below_one_radian_per_second():
    """0.1 N/m: omega_b = sqrt(k / m_free) < 1 rad/s, not rounded up to anything."""
    r = make_trep_r(stiffness=[0.1], damping=[0.01])
    m_free, M = _schur(r, r.full_q([0.0], Q0))
    omega, rate = base_modes(M, r.base_v, r.K_b, r.D_b)
    assert omega == pytest.approx(math.sqrt(0.1 / m_free[0, 0]), rel=1e-12) and omega < 1.0
    assert rate == pytest.approx(0.01 / m_free[0, 0], rel=1e-12)


def test_a_tie_names_the_base():
    assert substeps_for(1e-3, 64e3, 2e3, 8.0, 0.25) == (8, "the base spring's mode asks")


@pytest.mark.parametrize("integrator", ["semi_implicit_euler", "rk4", "implicit_servo"])
def test_auto_takes_the_fewest_substeps_within_each_integrators_bound(integrator):
    """A servo of 3500 rad/s on TREP-R (T lambda_max = 62): "auto" takes the fewest
    sub-steps whose h lambda_max(M^-1 K_d) is within half the explicit step's stability
    limit (2 for semi-implicit Euler, 2.785 for RK4), or within 8 for the implicit
    steps, as for verlet (8 sub-steps, where 7 would ask 9 and 9 ask 7)."""
    from trep_pin.servo import Servo

    sim = Simulator(make_trep_r(), integrator=integrator, servo=Servo(bandwidth=3500.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim.reset([0.0], Q0)
    number = sim.servo_stiffness() * sim.substeps  # T lambda_max
    bound = {"semi_implicit_euler": 1.0, "rk4": 2.785 / 2, "implicit_servo": 8.0}[integrator]
    assert number / sim.substeps <= bound * (1 + 0.01)
    assert number / (sim.substeps - 1) > bound * (1 - 0.01)
    if integrator == "implicit_servo":
        verlet = Simulator(make_trep_r(), servo=Servo(bandwidth=3500.0))
        verlet.reset([0.0], Q0)
        assert 56 < number < 63 and verlet.substeps == sim.substeps == 8
