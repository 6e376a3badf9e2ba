r"""trep-pin's model and dynamics against MuJoCo, an independent engine.

MuJoCo loads the URDF file trep-pin loads (``robot.source``): TREP-R's
``robots/trep_r.urdf``, the composed mount URDFs of ``recipes/planar_4r_pinv_sc.yaml``
(a two-axis translating base), ``recipes/panda_pinv_sc.yaml`` (fingers locked) and
``recipes/xarm7_pinv_sc.yaml`` (a tilting base, one rotation); see
``tests/mujoco_model.py`` for how it is made the same system (no geoms, static
bodies kept, locked joints held, base springs from ``K_b``, ``D_b``).  Joints
are matched by name.

At random configurations (base deflection and arm joints) the two engines
give the same joint-space mass matrix (``crba`` against ``mj_fullM``), the
same task Jacobian ``J`` and base columns (``getFrameJacobian``
``LOCAL_WORLD_ALIGNED`` against ``mj_jacBody``), gravity and velocity terms,
passive base forces and forward dynamics, all to a relative 1e-12 (measured:
2.3e-15 at most for the matrices and forces, 2.6e-14 for the accelerations).  What is left is rounding: MuJoCo stores each body's inertia
in its principal axes (an eigendecomposition of the URDF tensor) and sums in
another order.

Trajectories: both engines integrate 2 s under the same torques; see
:func:`test_trajectories_converge_at_the_integrators_order`.
"""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest
from conftest import PANDA_URI, Q0, ROOT, make_trep_r, robot_data_file

from trep_pin.recipe import build_robot, load_recipe
from trep_pin.simulation import Simulator

mujoco = pytest.importorskip("mujoco")

from mujoco_model import mujoco_twin  # noqa: E402 - needs mujoco

XARM7_URI = "package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf"
#: robot -> the example-robot-data file it needs (None: local files only)
ROBOTS = {"trep_r": None, "planar_4r": None, "panda": PANDA_URI, "xarm7": XARM7_URI}
#: Relative agreement of the configuration-dependent quantities.
RTOL = 1e-12
#: Random configurations per robot, besides the start.
N_RANDOM = 5

# ------------------------------------------------------------- trajectory set-up
#: Torque sampling period [s]: torques are held over it (a zero-order hold).
HOLD = 8e-3
DURATION = 2.0  # [s]
#: Arm joint springs: omega_s^2 M_ii [N m/rad] and 2 zeta omega_s M_ii, about the start.
OMEGA_S, ZETA_S = 10.0, 0.1  # [rad/s], [-]
#: Torque amplitude: the static deflection it would give on the joint spring [rad].
AMPLITUDE = 0.1
RK4_STEPS = (8e-3, 4e-3, 2e-3)  # [s]
EULER_STEPS = (2e-3, 1e-3, 5e-4)  # [s]
#: The reference run's step [s]: trep-pin's RK4, and MuJoCo's at the same step.
FINEST = 1e-3
#: Bounds on the same-step RK4 differences over 2 s, positions [m, rad] and velocities
#: [m/s, rad/s] (measured: 1.3e-14 and 2.8e-13 at most).
SAME_STEP_X, SAME_STEP_V = 1e-12, 1e-11


@pytest.fixture(scope="module")
def robots(tmp_path_factory):
    """Robots built from their recipes, one per name, loaded when first asked for."""
    cache: dict = {}
    with pytest.MonkeyPatch.context() as mp:  # composed URDFs go to tmp, not the user's cache
        mp.setenv("TREP_PIN_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield cache


def load(name: str, robots: dict):
    """(robot, start q) of ``name``: TREP-R from its URDF, the arms from their recipes."""
    if ROBOTS[name] is not None:
        robot_data_file(ROBOTS[name])
    if name not in robots:
        if name == "trep_r":
            robots[name] = make_trep_r(), Q0.copy()
        else:
            recipe = load_recipe(ROOT / "recipes" / f"{name}_pinv_sc.yaml")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # the mount renames 'world'
                robot = build_robot(recipe)
            initial = recipe.data["initial"]
            q0 = (
                np.asarray(initial["q"], float)
                if initial.get("q") is not None
                else np.deg2rad(initial["q_deg"])
            )
            robots[name] = robot, q0
    return robots[name]


@pytest.fixture(scope="module", params=list(ROBOTS))
def case(request, robots):
    """(name, robot, start q) of each robot."""
    return (request.param, *load(request.param, robots))


def configurations(robot, q0, seed: int = 1):
    """The start (base at rest) and random (xi, q) inside the limits (angles within ±pi)."""
    rng = np.random.default_rng(seed)
    out = [(np.zeros(robot.k), q0)]
    lo, hi = np.maximum(robot.q_min, -np.pi), np.minimum(robot.q_max, np.pi)
    for _ in range(N_RANDOM):
        xi = rng.uniform(0.5 * robot.xi_min, 0.5 * robot.xi_max)
        out.append((xi, rng.uniform(lo, hi)))
    return out


def rel(a: np.ndarray, b: np.ndarray) -> float:
    """Relative difference ``|a - b| / |b|`` (Frobenius norms)."""
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


# ------------------------------------------------------ configuration-dependent
def test_mass_matrix(case):
    """``H_b``, ``H_bm``, ``H_m`` of ``Robot.kinematics`` are the blocks of ``mj_fullM``."""
    name, robot, q0 = case
    twin = mujoco_twin(robot)
    bv, av = robot.base_v, robot.arm_v
    for xi, q in configurations(robot, q0):
        kin = robot.kinematics(xi, q)
        twin.forward(robot.full_q(xi, q), np.zeros(robot.model.nv))
        M = twin.mass_matrix()
        for block, ours, rows, cols in (
            ("H_b", kin.H_b, bv, bv),
            ("H_bm", kin.H_bm, bv, av),
            ("H_m", kin.H_m, av, av),
        ):
            err = rel(ours, M[np.ix_(rows, cols)])
            assert err < RTOL, f"{name}: {block} differs from MuJoCo's by {err:.2e} (relative)"


def test_task_jacobian_and_pose(case):
    r"""``J`` and ``J_base`` are the task rows of ``mj_jacBody`` of the task frame.

    Position rows: velocity of the frame's origin; orientation rows: its
    angular velocity, both in world axes.  The frame's pose agrees too.
    """
    name, robot, q0 = case
    twin = mujoco_twin(robot)
    data = robot.model.createData()
    rows = robot.task.rows
    for xi, q in configurations(robot, q0, seed=2):
        kin = robot.kinematics(xi, q)
        twin.forward(robot.full_q(xi, q), np.zeros(robot.model.nv))
        J6 = twin.frame_jacobian()[rows]
        err = rel(kin.J, J6[:, robot.arm_v])
        assert err < RTOL, f"{name}: J differs from MuJoCo's by {err:.2e}"
        err = rel(kin.J_base, J6[:, robot.base_v])
        assert err < RTOL, f"{name}: J_base differs from MuJoCo's by {err:.2e}"
        pin.framesForwardKinematics(robot.model, data, robot.full_q(xi, q))
        position = data.oMf[robot.frame_id].translation
        assert np.allclose(twin.data.xpos[twin.body], position, rtol=0.0, atol=1e-14)
        xmat = twin.data.xmat[twin.body].reshape(3, 3)
        assert np.allclose(xmat, kin.R, rtol=0.0, atol=1e-14)


def test_forces_and_forward_dynamics(case):
    r"""Gravity, velocity terms, base spring and damper, and ABA against ``mj_forward``.

    * gravity ``computeGeneralizedGravity`` = ``qfrc_bias`` at rest;
    * ``nonLinearEffects(x, v)`` = ``qfrc_bias`` (Coriolis, centrifugal, gravity);
    * ``qfrc_passive`` = :math:`-K_b\xi - D_b\dot\xi` on the base, zero on the arm;
    * ``pin.aba`` with that base torque and random arm torques = ``qacc``.
    """
    name, robot, q0 = case
    twin = mujoco_twin(robot)
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(3)
    bv, av = robot.base_v, robot.arm_v
    for xi, q in configurations(robot, q0, seed=3):
        x = robot.full_q(xi, q)
        v = robot.full_v(rng.normal(0.0, 0.1, robot.k), rng.normal(0.0, 1.0, robot.n))
        twin.data.qfrc_applied[:] = 0.0
        twin.forward(x, np.zeros(model.nv))
        g = pin.computeGeneralizedGravity(model, data, x)
        g_mj = twin.data.qfrc_bias[twin.dof]
        assert np.allclose(g_mj, g, rtol=0.0, atol=RTOL * max(1.0, np.abs(g).max())), name
        tau = np.zeros(model.nv)
        tau[av] = rng.normal(0.0, 1.0, robot.n)
        twin.data.qfrc_applied[twin.dof] = tau
        twin.forward(x, v)
        nle = pin.nonLinearEffects(model, data, x, v)
        err = rel(twin.data.qfrc_bias[twin.dof], nle)
        assert err < RTOL, f"{name}: velocity and gravity terms differ by {err:.2e}"
        tau[bv] = -robot.K_b @ xi - robot.D_b @ v[bv]
        passive = np.zeros(model.nv)
        passive[bv] = tau[bv]
        err = np.abs(twin.data.qfrc_passive[twin.dof] - passive).max()
        assert err < RTOL * np.abs(passive).max(), f"{name}: passive forces differ by {err:.2e}"
        err = rel(twin.data.qacc[twin.dof], pin.aba(model, data, x, v, tau))
        assert err < RTOL, f"{name}: accelerations differ by {err:.2e}"


def test_locked_fingers_are_held_at_their_value(robots):
    """The Panda's fingers sit where trep-pin locks them; held elsewhere, ``M`` differs."""
    robot, q0 = load("panda", robots)
    assert set(robot.locked_joints) == {"panda_finger_joint1", "panda_finger_joint2"}
    twin = mujoco_twin(robot)
    x = robot.full_q(np.zeros(robot.k), q0)
    twin.forward(x, np.zeros(robot.model.nv))
    pin.framesForwardKinematics(robot.model, robot.data, x)
    for link in ("panda_leftfinger", "panda_rightfinger"):
        T = robot.data.oMf[robot.model.getFrameId(link)]
        body = twin.model.body(link).id
        assert np.allclose(twin.data.xpos[body], T.translation, rtol=0.0, atol=1e-14)
    M = twin.mass_matrix()
    closed = mujoco_twin(robot, locked_joints={j: 0.0 for j in robot.locked_joints})
    closed.forward(x, np.zeros(robot.model.nv))
    assert rel(closed.mass_matrix(), M) > 1e3 * RTOL  # the check sees the finger position


def test_locked_revolute_joint():
    """A revolute joint locked mid-chain (TREP-R's joint2 at 0.7 rad): ``M`` and ``J`` agree."""
    robot = make_trep_r(locked_joints={"joint2": 0.7})
    assert robot.arm_joints == ("joint1", "joint3")
    twin = mujoco_twin(robot)
    for xi, q in configurations(robot, np.array([0.3, -0.5]), seed=4):
        kin = robot.kinematics(xi, q)
        twin.forward(robot.full_q(xi, q), np.zeros(robot.model.nv))
        M = twin.mass_matrix()
        assert rel(kin.H_m, M[np.ix_(robot.arm_v, robot.arm_v)]) < RTOL
        assert rel(kin.H_bm, M[np.ix_(robot.base_v, robot.arm_v)]) < RTOL
        assert rel(kin.J, twin.frame_jacobian()[robot.task.rows][:, robot.arm_v]) < RTOL


# ------------------------------------------------------------------ trajectories
def _spring_held(robot, q0):
    """Arm joint springs and dampers about ``q0`` and the held torques, (steps, n)."""
    M = pin.crba(robot.model, robot.model.createData(), robot.full_q(np.zeros(robot.k), q0))
    M_ii = M.diagonal()[robot.arm_v]
    kp, kd = OMEGA_S**2 * M_ii, 2.0 * ZETA_S * OMEGA_S * M_ii
    rng = np.random.default_rng(7)
    f, phase = rng.uniform(0.5, 1.5, robot.n), rng.uniform(0.0, 2.0 * np.pi, robot.n)  # [Hz]
    t = np.arange(round(DURATION / HOLD)) * HOLD
    return kp, kd, AMPLITUDE * kp * np.sin(2.0 * np.pi * f * t[:, None] + phase)


def _pinocchio_rk4(robot, q0, kp, kd, torques, h):
    r"""trep-pin's physics, classical RK4 of step ``h``: states at the hold instants.

    :math:`\ddot x = \mathrm{ABA}(x, \dot x, \tau)` with :math:`\tau_b = -K_b\xi - D_b\dot\xi`
    and :math:`\tau_a = -k_p (q - q_0) - k_d \dot q + \tau_k`.
    """
    model, data = robot.model, robot.model.createData()
    bv, av = robot.base_v, robot.arm_v
    x, v = robot.full_q(np.zeros(robot.k), q0), np.zeros(model.nv)
    substeps = round(HOLD / h)

    def f(x, v, tau_k):
        tau = np.empty(model.nv)
        tau[bv] = -robot.K_b @ x[bv] - robot.D_b @ v[bv]
        tau[av] = -kp * (x[av] - q0) - kd * v[av] + tau_k
        return v, pin.aba(model, data, x, v, tau)

    xs, vs = [x], [v]
    for tau_k in torques:
        for _ in range(substeps):
            k1x, k1v = f(x, v, tau_k)
            k2x, k2v = f(x + 0.5 * h * k1x, v + 0.5 * h * k1v, tau_k)
            k3x, k3v = f(x + 0.5 * h * k2x, v + 0.5 * h * k2v, tau_k)
            k4x, k4v = f(x + h * k3x, v + h * k3v, tau_k)
            x = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
            v = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        xs.append(x)
        vs.append(v)
    return np.array(xs), np.array(vs)


def _mujoco_run(twin, robot, x0, v0, torques, h, integrator):
    """MuJoCo's ``mj_step`` of step ``h``, torques in ``qfrc_applied``: states at the holds."""
    m, d = twin.model, twin.data
    m.opt.timestep, m.opt.integrator = h, integrator
    mujoco.mj_resetData(m, d)
    twin.set_state(x0, v0)
    arm = twin.dof[robot.arm_v]
    substeps = round(HOLD / h)
    xs, vs = [x0], [v0]
    for tau_k in torques:
        d.qfrc_applied[arm] = tau_k
        mujoco.mj_step(m, d, substeps)
        x, v = twin.state()
        xs.append(x)
        vs.append(v)
    return np.array(xs), np.array(vs)


def test_trajectories_converge_at_the_integrators_order(case):
    r"""2 s under the same torques: MuJoCo converges to trep-pin's physics at its order.

    The arm joints are held by springs and dampers about the start
    (:math:`k_p = \omega_s^2 M_{ii}`, :math:`k_d = 2\zeta_s\omega_s M_{ii}` with
    :math:`\omega_s` = 10 rad/s, :math:`\zeta_s` = 0.1: MuJoCo's joint springs
    on one side, the same torques into ``pin.aba`` on the other, a stand-in for
    a servo), and sinusoidal torques (0.5 to 1.5 Hz, 0.1 rad of static
    deflection) are added, sampled every 8 ms and held: both engines see the
    same piecewise-constant input, so within each hold the motion is smooth
    and an integrator keeps its order.  The base is free under its spring and
    damper, gravity on.  The base moves by 1.2 to 2.3 cm (the xArm7's tilts by
    0.02 rad), the arm joints by 0.15 to 3.8 rad.  The reference is trep-pin's physics (Pinocchio
    ABA, classical RK4) at 1 ms.  Differences are the largest over the run
    and over the coordinates, in positions [m, rad]:

    * MuJoCo RK4 at 8, 4, 2 ms (2e-5 to 2e-4 at 8 ms): halving the step cuts
      the difference by 16, fourth order (measured 15.4 to 19.2: the 8 ms
      step is not quite asymptotic on the stiffest modes, 30 to 110 rad/s,
      and the reference's own error, 1/16 of the one at 2 ms, adds 6 %).
    * MuJoCo Euler (semi-implicit, joint damping implicit; ``implicitfast``
      gives the same figures here) at 2, 1, 0.5 ms (3e-3 to 3e-2 at 2 ms):
      by 2, first order (measured 1.99 to 2.02).
    * MuJoCo RK4 at 1 ms, the reference's step: MuJoCo's RK4 is the same
      classical scheme on positions and velocities, so the truncation errors
      cancel and what is left is rounding of the two engines' accelerations
      (1e-14 relative at most, see :func:`test_forces_and_forward_dynamics`)
      accumulated over 2000 steps: under 1e-12 in position and 1e-11 in
      velocity (measured 1.3e-14 and 2.8e-13 at most).

    So at a coarser step the whole difference is the integrators' truncation
    error, of the size and order their scheme says; the engines' equations of
    motion agree to rounding.
    """
    name, robot, q0 = case
    kp, kd, torques = _spring_held(robot, q0)
    twin = mujoco_twin(robot, kp, kd, q0)
    ref_x, ref_v = _pinocchio_rk4(robot, q0, kp, kd, torques, FINEST)
    x0, v0 = ref_x[0], ref_v[0]
    base = ref_x[:, robot.base_v]
    assert np.ptp(base, axis=0).min() > 1e-3, f"{name}: the base hardly moves"
    assert np.ptp(ref_x[:, robot.arm_v], axis=0).min() > 0.05, f"{name}: an arm joint hardly moves"

    def difference(h, integrator):
        x, _ = _mujoco_run(twin, robot, x0, v0, torques, h, integrator)
        return float(np.abs(x - ref_x).max())

    RK4, EULER = mujoco.mjtIntegrator.mjINT_RK4, mujoco.mjtIntegrator.mjINT_EULER
    rk4 = [difference(h, RK4) for h in RK4_STEPS]
    euler = [difference(h, EULER) for h in EULER_STEPS]
    for errors, low, high, what in ((rk4, 12.0, 24.0, "RK4"), (euler, 1.8, 2.2, "Euler")):
        ratios = [a / b for a, b in zip(errors[:-1], errors[1:])]
        assert all(low < r < high for r in ratios), (
            f"{name}: MuJoCo {what}: differences {errors} shrink by {ratios} per halved step"
        )
    x, v = _mujoco_run(twin, robot, x0, v0, torques, FINEST, RK4)
    assert np.abs(x - ref_x).max() < SAME_STEP_X, f"{name}: {np.abs(x - ref_x).max():.2e}"
    assert np.abs(v - ref_v).max() < SAME_STEP_V, f"{name}: {np.abs(v - ref_v).max():.2e}"


@pytest.mark.parametrize("name", ["trep_r", "planar_4r"])
def test_free_motion_matches_the_simulator(name, robots):
    r"""``trep_pin.Simulator`` (RK4, no servo) and MuJoCo's RK4 agree on a free motion.

    Arm unactuated, base released from 5 % of its deflection limit, joints
    given start velocities up to 0.2 rad/s, 2 s at 1 ms steps (8 ms control
    periods of 8 sub-steps): the same classical scheme on both sides, so
    the difference is rounding, under 1e-12 in position and 1e-11 in
    velocity (measured 1.6e-15 and 2.3e-15).  MuJoCo at 2 ms would differ by
    4e-9 to 2e-8 (its truncation error).  The motion stays inside the joint limits
    (trep-pin's simulator may stop joints there; MuJoCo's limits are off).
    """
    robot, q0 = load(name, robots)
    rng = np.random.default_rng(11)
    xi0 = 0.05 * robot.xi_max
    dq0 = rng.uniform(-0.2, 0.2, robot.n)  # [rad/s]
    sim = Simulator(robot, control_period=HOLD, substeps=8, integrator="rk4", servo=None)
    sim.reset(xi0, q0, np.zeros(robot.k), dq0)
    xs, vs = [sim.x.copy()], [sim.v.copy()]
    for _ in range(round(DURATION / HOLD)):
        sim.step(np.zeros(robot.n))
        xs.append(sim.x.copy())
        vs.append(sim.v.copy())
    xs, vs = np.array(xs), np.array(vs)
    q = xs[:, robot.arm_q]
    assert np.all((robot.q_min < q) & (q < robot.q_max)), f"{name}: a joint left its limits"
    twin = mujoco_twin(robot)
    zero = np.zeros((len(xs) - 1, robot.n))
    x, v = _mujoco_run(twin, robot, xs[0], vs[0], zero, HOLD / 8, mujoco.mjtIntegrator.mjINT_RK4)
    assert np.ptp(xs[:, robot.base_v], axis=0).min() > 1e-3
    assert np.abs(x - xs).max() < SAME_STEP_X, f"{name}: {np.abs(x - xs).max():.2e}"
    assert np.abs(v - vs).max() < SAME_STEP_V, f"{name}: {np.abs(v - vs).max():.2e}"
