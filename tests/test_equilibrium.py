"""Gravity: the base's static equilibrium, starting from it, the servo's feed-forward.

The vertical 3R arm (``robots/vertical_3r.urdf``) is TREP-R turned upright;
its variants here put the base along z (a static sag independent of q) or
about y (an equilibrium that moves with the arm).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from conftest import Q0, ROOT, make_trep_r

from trep_pin.equilibrium import EquilibriumTracker, gravity_load, static_equilibrium
from trep_pin.exceptions import ModelError
from trep_pin.experiment import Experiment
from trep_pin.modal import damped_oscillation, free_response
from trep_pin.paths import Hold, Line
from trep_pin.recipe import build_experiment, load_recipe
from trep_pin.resolvers import make_resolver
from trep_pin.robot import Robot
from trep_pin.run import simulate
from trep_pin.simulation import Simulator
from trep_pin.task import Task

VERTICAL_URDF = ROOT / "robots" / "vertical_3r.urdf"
VERTICAL_RECIPE = ROOT / "recipes" / "vertical_3r_pinv_sc.yaml"
G = 9.81

POINT_MASS = """<?xml version="1.0"?>
<robot name="point_mass">
  <link name="world"/>
  <joint name="base_z" type="prismatic">
    <parent link="world"/><child link="carriage"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.1" upper="0.1" effort="0" velocity="10"/>
    <compliance stiffness="{k}" damping="0.1"/>
  </joint>
  <link name="carriage">
    <inertial><mass value="{m}"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  </link>
  <joint name="spin" type="revolute">
    <parent link="carriage"/><child link="rotor"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="6"/>
  </joint>
  <link name="rotor"/>
  <joint name="arm" type="fixed"><parent link="rotor"/><child link="tip"/><origin xyz="0.1 0 0"/></joint>
  <link name="tip"/>
</robot>
"""


def vertical_variant(tmp_path, axis: str, kind: str, stiffness: float) -> Robot:
    """The vertical 3R arm with its base joint turned into ``kind`` along/about ``axis``."""
    text = VERTICAL_URDF.read_text()
    old = '<joint name="base_x" type="prismatic">'
    assert old in text
    text = text.replace(old, f'<joint name="base_x" type="{kind}">', 1)
    i = text.index('<joint name="base_x"')
    j = text.index("</joint>", i)
    block = text[i:j].replace('<axis xyz="1 0 0"/>', f'<axis xyz="{axis}"/>')
    path = tmp_path / f"vertical_{kind}.urdf"
    path.write_text(text[:i] + block + text[j:])
    return Robot.from_urdf(path, ["base_x"], Task("tip", ("x", "z")), stiffness=stiffness)


@pytest.fixture
def sagging(tmp_path) -> Robot:
    """Vertical 3R on a base deflecting along z, 2000 N/m: it sags by M g / k."""
    return vertical_variant(tmp_path, "0 0 1", "prismatic", 2000.0)


@pytest.fixture
def tilting(tmp_path) -> Robot:
    """Vertical 3R on a base turning about y, 60 N m/rad: its equilibrium moves with q."""
    return vertical_variant(tmp_path, "0 1 0", "revolute", 60.0)


def test_point_mass_on_vertical_spring_closed_form(tmp_path):
    m, k = 0.7, 350.0
    path = tmp_path / "point_mass.urdf"
    path.write_text(POINT_MASS.format(k=k, m=m))
    robot = Robot.from_urdf(path, ["base_z"], Task("tip", ("x",)))
    eq = static_equilibrium(robot, [0.3])
    assert eq.xi[0] == pytest.approx(-m * G / k, rel=1e-12)
    assert eq.residual < 1e-10


def test_equilibrium_solves_spring_against_gravity(tilting):
    model, data = tilting.model, tilting.model.createData()
    for q in (Q0, np.radians([120.0, 0.0, 0.0]), np.radians([30.0, 40.0, -20.0])):
        eq = static_equilibrium(tilting, q)
        g = pin.computeGeneralizedGravity(model, data, tilting.full_q(eq.xi, q))
        residual = tilting.K_b @ eq.xi + g[tilting.base_v]
        assert np.abs(residual).max() < 1e-10
        assert 1 <= eq.iterations <= 6
        assert abs(eq.xi[0]) > 1e-3  # a real load: a few mrad
    # the upright arm's weight tilts the base towards the side its centre of mass is on
    xi_left = static_equilibrium(tilting, np.radians([150.0, 0.0, 0.0])).xi[0]
    xi_right = static_equilibrium(tilting, np.radians([30.0, 0.0, 0.0])).xi[0]
    assert xi_left == pytest.approx(-xi_right, rel=1e-9)
    assert xi_left != pytest.approx(0.0)


def test_trep_r_gravity_does_no_work():
    robot = make_trep_r()
    assert gravity_load(robot) == (False, False)
    assert np.array_equal(static_equilibrium(robot, Q0).xi, [0.0])
    tracker = EquilibriumTracker(robot)
    assert not tracker.tracking
    assert not Simulator(robot)._feed_forward


def test_vertical_arm_needs_feed_forward_not_base():
    robot = Robot.from_urdf(VERTICAL_URDF, ["base_x"], Task("tip", ("x", "z")))
    assert gravity_load(robot) == (False, True)  # base along x: its equilibrium is 0


def test_start_from_equilibrium_holds_still(sagging):
    robot = sagging
    xi_eq = static_equilibrium(robot, Q0).xi
    assert xi_eq[0] == pytest.approx(-robot.total_mass * G / 2000.0, rel=1e-12)
    # the run starts there: a hold path, the pinv resolver, no suppression gain
    p0 = robot.tip_position(xi_eq, Q0)
    exp = Experiment(robot, Hold(p0, 1.0), make_resolver("pinv"), K=10.0, G_b=0.0, q0=Q0,
                     duration=1.0, simulator=Simulator(robot))  # fmt: skip
    assert np.array_equal(exp.xi0, xi_eq)
    tr = simulate(exp)
    assert tr.completed
    assert np.abs(tr.dxi).max() < 1e-6  # [m] from the equilibrium
    assert np.abs(tr.q - Q0).max() < 1e-4  # [rad]: the servos hold the arm up
    assert np.abs(tr.xi - xi_eq).max() < 1e-6
    # with a zero command, straight on the simulator
    sim = Simulator(robot)
    sim.reset(xi_eq, Q0)
    for _ in range(1000):
        sim.step(np.zeros(3))
    assert abs(sim.xi[0] - xi_eq[0]) < 1e-6
    assert np.abs(sim.q - Q0).max() < 1e-4
    # a PD servo without the feed-forward sags by tau_g / (w^2 M_ii)
    sim._feed_forward = False
    sim.tau_ff[:] = 0.0
    sim.reset(xi_eq, Q0)
    for _ in range(300):
        sim.step(np.zeros(3))
    assert np.abs(sim.q - Q0).max() > 1e-3


def test_perturbed_start_oscillates_about_equilibrium(sagging):
    robot = sagging
    xi_eq = static_equilibrium(robot, Q0).xi
    sim = Simulator(robot)
    sim.reset(xi_eq + 2e-3, Q0)
    x = np.empty(3001)
    x[0] = 2e-3
    for i in range(3000):
        sim.step(np.zeros(3))
        x[i + 1] = sim.xi[0] - xi_eq[0]
    t = sim.control_period * np.arange(x.size)
    omega_d, zeta = damped_oscillation(t, x)
    # the base mode with the arm locked: prismatic base, H_b = total mass; the
    # servos hold the arm with a finite stiffness, which lowers it slightly
    H_b = robot.kinematics(xi_eq, Q0).H_b[0, 0]
    omega_n = math.sqrt(2000.0 / H_b)
    assert omega_d == pytest.approx(omega_n, rel=1e-2)
    assert 0.0 < zeta < 0.05  # lightly damped (base damper, plus the servos' damping)
    assert abs(0.5 * (x.max() + x.min())) < 2e-4  # centred on the equilibrium, not on 0
    # the same from an experiment's xi_offset
    p0 = robot.tip_position(xi_eq + 2e-3, Q0)
    exp = Experiment(robot, Hold(p0, 0.5), make_resolver("pinv"), K=0.0, G_b=0.0, q0=Q0,
                     duration=0.5, simulator=Simulator(robot), xi_offset=[2e-3])  # fmt: skip
    assert exp.xi0[0] == pytest.approx(xi_eq[0] + 2e-3, rel=1e-12)
    tr = simulate(exp)
    assert tr.dxi[0, 0] == pytest.approx(2e-3, rel=1e-9)
    assert np.allclose(tr.xi_eq, xi_eq)


@pytest.mark.parametrize("mode", ["track", "start"])
def test_equilibrium_tracks_the_arm(tilting, mode):
    robot = tilting
    xi_eq = static_equilibrium(robot, Q0).xi
    p0 = robot.tip_position(xi_eq, Q0)
    path = Line(p0, p0 + np.array([-0.06, -0.04]), 1.0)
    exp = Experiment(robot, path, make_resolver("pinv_sc", {"mode": "damped", "lam": 3e-5}),
                     K=10.0, G_b=1.0, q0=Q0, duration=1.0, simulator=Simulator(robot),
                     equilibrium=mode)  # fmt: skip
    tr = simulate(exp)
    assert tr.completed
    exact = np.array([static_equilibrium(robot, q).xi[0] for q in tr.q[::50]])
    assert np.ptp(exact) > 2e-3  # [rad]: the equilibrium moves with the arm
    if mode == "track":  # one warm-started Newton step per control step
        assert np.abs(tr.xi_eq[::50, 0] - exact).max() < 1e-9
    else:
        assert np.all(tr.xi_eq[:, 0] == xi_eq[0])


def test_vertical_recipe_suppression_beats_pinv():
    recipe = load_recipe(VERTICAL_RECIPE)
    exp = build_experiment(recipe)
    assert exp.simulator.gravity.arm and not exp.simulator.gravity.base
    tr_sc = simulate(exp)
    exp_pinv = build_experiment(recipe.with_overrides({"resolver.name": "pinv",
                                                       "resolver.params": None}))  # fmt: skip
    tr_pinv = simulate(exp_pinv)
    assert tr_sc.completed
    late_sc = np.sqrt(np.mean(tr_sc.dxi[tr_sc.t >= 6.0] ** 2))
    late_pinv = np.sqrt(np.mean(tr_pinv.dxi[tr_pinv.t >= tr_pinv.t[-1] - 2.0] ** 2))
    assert late_sc < 1e-3 and late_sc < 0.1 * late_pinv
    assert tr_sc.e_track.max() < 2e-3  # [m]: the servos carry the arm around the circle


def test_recipe_xi_offset(tmp_path):
    text = VERTICAL_RECIPE.read_text().replace(
        "  q_deg: [139, -53, -60]", "  q_deg: [139, -53, -60]\n  xi_offset: [0.002]"
    )
    path = tmp_path / "offset.yaml"
    path.write_text(text.replace("../robots/", f"{VERTICAL_URDF.parent}/"))
    exp = build_experiment(load_recipe(path))
    assert exp.xi0 == pytest.approx([0.002])


def test_tracker_with_two_base_coordinates_takes_exact_newton_steps():
    """k = 2 (a base that drops along z and tilts about y under a high centre of mass):
    one update from the equilibrium at a nearby q is a Newton step with the full Jacobian
    K_b + ∂g_b/∂ξ, so the error falls quadratically (without ∂g_b/∂ξ, by the factor
    |K_b⁻¹ ∂g_b/∂ξ| ≈ 0.2 per step)."""
    from trep_pin.mount import Mount, mount

    base = Mount(("z", "ry"), stiffness=[2000.0, 15.0], damping=[0.0, 0.0], mass=2.0,
                 com=[0.05, 0.0, 0.2], inertia=[1e-3] * 3)  # fmt: skip
    robot = mount(ROOT / "robots" / "planar_4r.urdf", base, Task("tip", ("x", "y")))
    q1 = np.radians([117.0, -40.0, -35.0, -25.0])
    q2 = q1 + np.radians([3.0, -2.0, 2.0, 1.0])
    tracker = EquilibriumTracker(robot, "track")
    assert tracker.tracking and robot.k == 2
    x = robot.full_q(tracker.start(q1), q1)
    dg = pin.computeGeneralizedGravityDerivatives(robot.model, robot.model.createData(), x)
    dg = dg[np.ix_(robot.base_v, robot.base_v)]
    assert np.abs(np.linalg.solve(robot.K_b, dg)).max() > 0.1  # ∂g/∂ξ matters here
    exact = static_equilibrium(robot, q2).xi
    errors = [np.abs(tracker.xi - exact).max()]
    for _ in range(2):
        errors.append(np.abs(tracker.update(q2) - exact).max())
    assert errors[0] > 1e-4
    assert errors[1] < 1e-2 * errors[0]
    assert errors[2] < 1e-10 + 10 * errors[1] ** 2 / errors[0]


TILTED_BASE = """<?xml version="1.0"?>
<robot name="tilted_base">
  <link name="world"/>
  <joint name="base_x" type="prismatic">
    <parent link="world"/><child link="carriage"/>
    <axis xyz="1 0 {s}"/>
    <limit lower="-0.1" upper="0.1" effort="0" velocity="10"/>
    <compliance stiffness="300" damping="0.1"/>
  </joint>
  <link name="carriage">
    <inertial><mass value="5.0"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>
  </link>
  <joint name="pendulum" type="revolute">
    <parent link="carriage"/><child link="bob"/>
    <axis xyz="0 1 0"/>
    <limit lower="{lo}" upper="{hi}" effort="10" velocity="6"/>
  </joint>
  <link name="bob">
    <inertial><origin xyz="0 0 0.3"/><mass value="{m_bob}"/><inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{i}"/></inertial>
  </link>
  <joint name="tip_joint" type="fixed"><parent link="bob"/><child link="tip"/><origin xyz="0 0 0.3"/></joint>
  <link name="tip"/>
</robot>
"""


def tilted_base(tmp_path, s=0.0, lo=-3.0, hi=3.0, m_bob=0.0) -> Robot:
    """A 5 kg carriage on a spring along (1, 0, s) (horizontal for s = 0) carrying a
    pendulum about y whose bob (``m_bob``, 0.3 m above the joint at q = 0) is loaded by
    gravity as m g l sin q: zero at q = 0 and q = π."""
    path = tmp_path / f"tilted_{s}_{lo}_{hi}_{m_bob}.urdf"
    path.write_text(TILTED_BASE.format(s=s, lo=lo, hi=hi, m_bob=m_bob, i=5e-4 * m_bob))
    return Robot.from_urdf(path, ["base_x"], Task("tip", ("x",)))


def test_gravity_load_counts_a_billionth_of_the_weight(tmp_path):
    """The threshold, both sides: a base axis tilted by 2e-9 rad carries 2e-9 of the
    weight (loaded), one tilted by 0.5e-9 rad 0.5e-9 of it (not loaded)."""
    for s, loaded in ((2e-9, True), (0.5e-9, False), (0.0, False), (1e-3, True)):
        robot = tilted_base(tmp_path, s=s)
        assert robot.total_mass == 5.0
        g_b = pin.computeGeneralizedGravity(robot.model, robot.model.createData(),
                                            robot.full_q([0.0], [0.3]))[robot.base_v]  # fmt: skip
        assert abs(g_b[0]) == pytest.approx(5.0 * G * s, rel=1e-6, abs=1e-300)
        assert gravity_load(robot) == (loaded, False), s


def test_gravity_load_under_any_gravity(tmp_path):
    """|g| = 1 m/s² is a load like any other; |g| = 0 is none."""
    robot = tilted_base(tmp_path, s=1.0, m_bob=0.2)
    assert gravity_load(robot) == (True, True)
    for g, expected in ((1.0, (True, True)), (0.0, (False, False)), (1e-3, (True, True))):
        robot.model.gravity.linear = np.array([0.0, 0.0, -g])
        assert gravity_load(robot) == expected, g


def test_gravity_load_samples_joints_whose_limits_are_missing_or_empty(tmp_path):
    """The pendulum's load vanishes at q = 0 and q = π only: sampled within its limits it
    is found; with limits lower = upper (0 or π) or infinite it is sampled over ±π."""
    assert gravity_load(tilted_base(tmp_path, m_bob=0.2)) == (False, True)
    for lo, hi in ((0.0, 0.0), (math.pi, math.pi)):
        assert gravity_load(tilted_base(tmp_path, lo=lo, hi=hi, m_bob=0.2)) == (False, True)
    robot = tilted_base(tmp_path, m_bob=0.2)  # limits a URDF may not have, on the model
    for lo, hi in ((0.5, -0.5), (-np.inf, np.inf), (-np.inf, 0.0), (0.0, np.inf), (np.nan, np.nan)):
        robot.model.lowerPositionLimit[robot.arm_q] = lo
        robot.model.upperPositionLimit[robot.arm_q] = hi
        assert gravity_load(robot) == (False, True), (lo, hi)
    # the pendulum sampled only where its load vanishes is not loaded: what the
    # replacement of missing limits is for
    robot.model.lowerPositionLimit[robot.arm_q] = math.pi
    robot.model.upperPositionLimit[robot.arm_q] = np.nextafter(math.pi, 4.0)
    assert gravity_load(robot) == (False, False)


def newton_iterates(robot, q, steps):
    """K_b ξ + g_b(ξ, q) = 0 by Newton's method from ξ = 0, written out: (ξ_i, |r_i|)."""
    model, data = robot.model, robot.model.createData()
    bv, xi, out = robot.base_v, np.zeros(robot.k), []
    for _ in range(steps + 1):
        x = robot.full_q(xi, q)
        r = robot.K_b @ xi + pin.computeGeneralizedGravity(model, data, x)[bv]
        out.append((xi.copy(), float(np.linalg.norm(r))))
        dg = pin.computeGeneralizedGravityDerivatives(model, data, x)[np.ix_(bv, bv)]
        xi = xi - np.linalg.solve(robot.K_b + dg, r)
    return out


def test_static_equilibrium_takes_at_most_max_iter_newton_steps(tilting):
    """A tolerance between the residuals after two and three Newton steps: the solver
    takes exactly three, returns the third iterate, and refuses with max_iter below 3."""
    q = np.radians([30.0, 40.0, -20.0])
    iterates = newton_iterates(tilting, q, 4)
    residuals = [r for _, r in iterates]
    assert residuals[1] > 1e3 * residuals[3] and residuals[3] > 0  # quadratic, not yet 0
    tol = math.sqrt(residuals[2] * residuals[3])
    for max_iter in range(6):
        if max_iter >= 3:
            eq = static_equilibrium(tilting, q, tol=tol, max_iter=max_iter)
            assert eq.iterations == 3
            assert np.array_equal(eq.xi, iterates[3][0])
            assert eq.residual == residuals[3]
        else:
            with pytest.raises(ModelError, match=f"after {max_iter} Newton iterations"):
                static_equilibrium(tilting, q, tol=tol, max_iter=max_iter)


def test_no_equilibrium_without_a_spring(tmp_path):
    """A vertical base with no stiffness falls: K_b + ∂g_b/∂ξ = 0 exactly, a model error
    naming the URDF, not LAPACK's."""
    path = tmp_path / "point_mass.urdf"
    path.write_text(POINT_MASS.format(k=0.0, m=0.7))
    robot = Robot.from_urdf(path, ["base_z"], Task("tip", ("x",)))
    with pytest.raises(ModelError, match=r"point_mass\.urdf: no static equilibrium") as info:
        static_equilibrium(robot, [0.123456])
    # refused at the first singular step, the configuration to four decimals
    assert "at q = [0.1235] (residual 6.87 after 0 Newton iterations)" in str(info.value)


def test_a_non_finite_residual_is_refused_at_once(tilting):
    with pytest.raises(ModelError, match="residual nan after 0 Newton iterations"):
        static_equilibrium(tilting, Q0, xi_start=[math.nan])


def test_the_newton_iterations_are_thirty_at_most_by_default(tilting):
    """A tolerance no residual meets: the solver stops after its default 30 iterations."""
    with pytest.raises(ModelError, match=r"after 30 Newton iterations"):
        static_equilibrium(tilting, Q0, tol=-1.0)


def test_an_unloaded_base_is_at_rest_at_zero_even_with_a_zero_tolerance():
    """TREP-R's base carries no weight: the residual at ξ = 0 is exactly 0, which meets
    tol = 0 at once."""
    eq = static_equilibrium(make_trep_r(), Q0, tol=0.0)
    assert eq.iterations == 0 and eq.residual == 0.0 and np.array_equal(eq.xi, [0.0])


def test_a_one_kilogram_robot_is_loaded_too(tmp_path):
    """gravity_load's shortcut is for no gravity or no mass, not for a mass of 1."""
    path = tmp_path / "point_mass.urdf"
    path.write_text(POINT_MASS.format(k=350.0, m=1.0))
    robot = Robot.from_urdf(path, ["base_z"], Task("tip", ("x",)))
    assert robot.total_mass == 1.0
    assert gravity_load(robot) == (True, False)


def test_the_tracker_starts_at_the_equilibrium_and_tracks_by_the_modes_value(sagging):
    """start() solves the equilibrium in full; the mode is compared by value (a string
    read from a recipe is not the literal)."""
    tracker = EquilibriumTracker(sagging, "".join(["tr", "ack"]))
    assert tracker.tracking
    xi = static_equilibrium(sagging, Q0).xi
    assert xi[0] < -1e-3 and np.array_equal(tracker.start(Q0), xi)


def _potential(robot: Robot, xi, q, d: float) -> float:
    """Gravity's and the spring's energy with the base at ``xi + d`` [J]."""
    model, data = robot.model, robot.model.createData()
    x = robot.full_q(xi + d, q)
    return pin.computePotentialEnergy(model, data, x) + 0.5 * robot.K_b[0, 0] * (xi[0] + d) ** 2


def test_the_stiffness_about_an_equilibrium_is_the_potentials_curvature(tilting):
    """K_b + dg_b/dxi against a central difference of the potential energy (another of
    Pinocchio's functions): spring plus gravity's negative stiffness of the upright arm."""
    from trep_pin.equilibrium import equilibrium_stiffness

    for q in (np.radians([90.0, 0.0, 0.0]), np.radians([30.0, 40.0, -20.0])):
        xi = static_equilibrium(tilting, q).xi
        h = 1e-4
        U = [_potential(tilting, xi, q, d) for d in (-h, 0.0, h)]
        curvature = (U[0] - 2.0 * U[1] + U[2]) / h**2
        K = equilibrium_stiffness(tilting, xi, q)
        assert K[0, 0] == pytest.approx(curvature, rel=1e-6)
    assert K[0, 0] < tilting.K_b[0, 0]  # gravity pulls the leaning arm further over


def _held(robot: Robot, q) -> Experiment:
    xi = static_equilibrium(robot, q).xi
    return Experiment(robot, Hold(robot.tip_position(xi, q), 0.1), make_resolver("pinv"),
                      K=10.0, G_b=0.0, q0=q, duration=0.1, simulator=Simulator(robot))  # fmt: skip


def test_a_start_that_gravity_tips_over_its_spring_is_refused(tmp_path):
    """The upright arm on a base about y whose spring is weaker than its weight's
    leverage (k < M g z_com): balanced at xi = 0, but unstable; refused, not run."""
    from trep_pin.equilibrium import equilibrium_stiffness
    from trep_pin.exceptions import SimulationError

    q = np.radians([90.0, 0.0, 0.0])
    soft = vertical_variant(tmp_path, "0 1 0", "revolute", 1.0)
    assert equilibrium_stiffness(soft, static_equilibrium(soft, q).xi, q)[0, 0] < 0.0
    with pytest.raises(SimulationError, match=r"unstable start: .* eigenvalues \[-") as info:
        _held(soft, q)
    assert info.value.field == "initial.q_deg"
    assert simulate(_held(vertical_variant(tmp_path, "0 1 0", "revolute", 60.0), q)).completed


@pytest.mark.parametrize(("q_deg", "stiffer"), [(90.0, False), (-90.0, True)])
def test_the_base_frequency_behind_the_step_rules_counts_gravity(tmp_path, q_deg, stiffer):
    """A soft tilting base (2.4 N m/rad): gravity halves its stiffness under the upright
    arm and adds half under the hanging one.  The frequency ``base_unresolved`` reports
    (arm held) is the simulated free response's (trep_pin.modal, measured from zero
    crossings: 6.94 and 12.07 rad/s, where the spring alone gives 9.76); the simulator's
    arm-free mode (``substeps: auto``, the convergence reference) takes the potential
    energy's curvature by central differences as its stiffness."""
    from trep_pin.servo import Servo
    from trep_pin.step_rule import base_modes
    from trep_pin.validity import base_unresolved

    vertical_variant(tmp_path, "0 1 0", "revolute", 60.0)  # writes the URDF
    soft = Robot.from_urdf(
        tmp_path / "vertical_revolute.urdf", ["base_x"], Task("tip", ("x", "z")),
        stiffness=2.4, damping=0.001,
    )  # fmt: skip
    q = np.radians([q_deg, 0.0, 0.0])
    xi = static_equilibrium(soft, q).xi
    omega = 2.0 * math.pi * base_unresolved(soft, xi, q, 10.0).figures["frequency_hz"]
    spring_only = math.sqrt(soft.K_b[0, 0] / soft.kinematics(xi, q).H_b[0, 0])
    assert (omega > 1.2 * spring_only) if stiffer else (omega < 0.8 * spring_only)
    servo = Servo(600.0, 1.0, saturate_torque=False)
    t, x = free_response(soft, q, 1e-3, 12.0 * math.pi / omega, substeps=8, servo=servo)
    omega_d, zeta = damped_oscillation(t, x)
    assert omega_d / math.sqrt(1.0 - zeta**2) == pytest.approx(omega, rel=2e-3)
    assert base_unresolved(soft, xi, q, 0.99 * math.pi / omega) is None  # Nyquist's edge

    sim = Simulator(soft)
    sim.reset(xi, q)
    h = 1e-4
    U = [_potential(soft, xi, q, d) for d in (-h, 0.0, h)]
    curvature = np.array([[(U[0] - 2.0 * U[1] + U[2]) / h**2]])
    M = pin.crba(soft.model, soft.model.createData(), soft.full_q(xi, q))
    free = base_modes(0.5 * (M + M.T), soft.base_v, curvature, soft.D_b)[0]
    assert sim.base_modes()[0] == pytest.approx(free, rel=1e-5)
