r"""Model checks of every shipped arm recipe: kinematics, inertia, null space, base modes.

Each arm recipe (planar 4R, vertical 3R, Franka Panda, UR5, xArm7, Unitree Z1,
Kinova Jaco2, TALOS) is loaded the way a run loads it (``load_recipe`` +
``build_experiment``) and checked at its start ``(xi0, q0)`` and at random
configurations inside the joint limits (a continuous joint within one turn),
against quantities computed here without :meth:`Robot.kinematics`:

1. ``J`` and ``J_base`` against central differences of the task frame's pose
   (position rows from the tip position, orientation rows from the world
   angular velocity :math:`\log_3(R(x + h e_j) R(x - h e_j)^T) / 2h`); the
   task coordinates ``p`` and ``R`` against forward kinematics.
2. ``H_b``, ``H_bm``, ``H_m`` against the mass matrix from ``rnea`` with
   zero gravity (column ``j``: the torques of the acceleration ``e_j``),
   against the base's generalised momentum (centroidal momentum carried to
   the base axis), and in closed form: a prismatic base along the world axis
   ``a`` has ``H_b = m`` and ``H_bm = m a^T J_CoM`` (``m`` the mass beyond
   the joint), a revolute base the moment of inertia about its axis, two
   revolute ones their product of inertia.
3. Null space: the cofactor null vector ``n_b`` and the adjugate columns
   ``N_b`` (``J N_b = 0``, ``H_bm N_b = det J_vs I``), eq. (8)'s
   determinant identity :math:`\det J_{vs}^2 = \det(JJ^T)\det(H_{bm}PH_{bm}^T)`,
   the measure ``as_measure`` (``|det J_vs|`` when square, the volume
   :math:`\sqrt{\det J_{vs}J_{vs}^T}` when ``k < n - m``), and the ``pinv_sc``
   command: :math:`J\dot q = v_{ref}` and :math:`H_{bm}\dot q_n = \Gamma G_b\Delta\xi`.
4. Base modes with the arm locked: :math:`\omega_i^2` the eigenvalues of
   :math:`H_b^{-1}K_b`, against a free-vibration simulation of a Pinocchio
   model with the arm joints locked (``buildReducedModel``, RK4 on ``aba``),
   undamped without gravity and damped under gravity about the static
   equilibrium (then the gravity stiffness counts); closed forms
   :math:`\sqrt{k/m}` and :math:`\sqrt{k/I}` (about two axes, the eigenvalues with
   the moments and product of inertia); and the library's own
   free response (:func:`trep_pin.modal.free_response`, servo-held arm).
"""

from __future__ import annotations

import itertools
import math
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
import yaml
from conftest import ROOT, random_arm_q, robot_data_file

from trep_pin import build_experiment, load_recipe, make_resolver
from trep_pin.equilibrium import static_equilibrium
from trep_pin.modal import damped_oscillation, free_response
from trep_pin.paths import Reference
from trep_pin.resolvers import PartialSuppressionWarning
from trep_pin.simulation import Servo, Simulator

RECIPES = {  # name: (n, m, k)
    "planar_4r_pinv_sc": (4, 2, 2),
    "vertical_3r_pinv_sc": (3, 2, 1),
    "panda_pinv_sc": (7, 6, 1),
    "ur5_pinv_sc": (6, 3, 2),
    "xarm7_pinv_sc": (7, 6, 1),
    "z1_pinv_sc": (6, 3, 2),
    "kinova_pinv_sc": (6, 3, 2),
    "talos_pinv_sc": (7, 3, 2),
}
#: Rows of a world-aligned 6-D frame Jacobian ``[linear; angular]``, by task axis.
ROW = {a: i for i, a in enumerate(("x", "y", "z", "rx", "ry", "rz"))}
#: Central-difference step [m or rad].  Truncation error h^2/6 |f'''| ~ 1e-13 and
#: rounding eps |p| / h ~ 2e-10 for poses of order 1 m: 1e-8 bounds both.
H_FD = 1e-6
ATOL_FD = 1e-8
#: Random configurations per arm, besides the recipe's start.
N_RANDOM = 3


# ------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def experiments(tmp_path_factory):
    """Experiments built from the recipes, one per name, loaded when first asked for."""
    cache: dict = {}
    with pytest.MonkeyPatch.context() as mp:  # composed URDFs go to tmp, not the user's cache
        mp.setenv("TREP_PIN_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield cache


@pytest.fixture(scope="module", params=list(RECIPES))
def arm(request, experiments):
    """The Experiment of one arm recipe (skipped where example-robot-data is missing)."""
    name = request.param
    if name not in experiments:
        recipe = load_recipe(ROOT / "recipes" / f"{name}.yaml")
        urdf = recipe.data["robot"]["urdf"]
        if urdf.startswith("package://"):
            robot_data_file(urdf)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # the mount renames 'world', 'base'
            experiments[name] = build_experiment(recipe)
    return experiments[name]


# ------------------------------------------------------------------- helpers
def section_of(exp) -> dict:
    """The recipe's ``robot`` section, as written."""
    return yaml.safe_load((ROOT / "recipes" / f"{exp.name}.yaml").read_text())["robot"]


def joint_ids(model: pin.Model, names) -> list[int]:
    return [model.getJointId(n) for n in names]


def v_index(model: pin.Model, names) -> np.ndarray:
    return np.array([model.joints[j].idx_v for j in joint_ids(model, names)])


def configuration(robot, xi, q) -> np.ndarray:
    """Pinocchio configuration, assembled from the model's joint indices (not Robot.full_q);
    a continuous joint's angle as its (cos, sin) pair."""
    model = robot.model
    x = pin.neutral(model)
    for names, values in ((robot.base_joints, xi), (robot.arm_joints, q)):
        for j, value in zip(joint_ids(model, names), values):
            i = model.joints[j].idx_q
            if model.joints[j].nq == 2:
                x[i : i + 2] = math.cos(value), math.sin(value)
            else:
                x[i] = value
    return x


def configurations(exp, count: int = N_RANDOM, seed: int = 3):
    """The recipe's start, then random (xi, q) inside the limits [m or rad]."""
    robot = exp.robot
    rng = np.random.default_rng(seed)
    out = [(np.asarray(exp.xi0, float), np.asarray(exp.q0, float))]
    for _ in range(count):
        xi = rng.uniform(0.2 * robot.xi_min, 0.2 * robot.xi_max)
        out.append((xi, random_arm_q(robot, rng, margin=0.1)))
    return out


def frame_pose(robot, data, x) -> pin.SE3:
    pin.framesForwardKinematics(robot.model, data, x)
    return data.oMf[robot.frame_id].copy()


def task_jacobian_fd(robot, xi, q, wrt: str) -> np.ndarray:
    r"""Central differences of the task frame's pose over ``xi`` or ``q``.

    Column ``j``: :math:`[(p_+ - p_-) / 2h;\ \log_3(R_+ R_-^T) / 2h]`, the
    world linear and angular velocity of the frame for a unit rate of
    coordinate ``j``, rows kept in the order of the task axes.
    """
    data = robot.model.createData()
    rows = [ROW[a] for a in robot.task.axes]
    coords = np.asarray(xi if wrt == "xi" else q, dtype=float)
    cols = []
    for j in range(coords.size):
        e = np.zeros(coords.size)
        e[j] = H_FD
        poses = []
        for s in (1.0, -1.0):
            c = coords + s * e
            poses.append(
                frame_pose(robot, data, configuration(robot, *((c, q) if wrt == "xi" else (xi, c))))
            )
        plus, minus = poses
        v = (plus.translation - minus.translation) / (2 * H_FD)
        w = pin.log3(plus.rotation @ minus.rotation.T) / (2 * H_FD)
        cols.append(np.concatenate((v, w))[rows])
    return np.column_stack(cols)


def mass_matrix_rnea(robot, x) -> np.ndarray:
    """Joint-space inertia, column j from rnea(x, v=0, a=e_j) with gravity zero (not crba)."""
    model = pin.Model(robot.model)
    model.gravity.linear[:] = 0.0
    data = model.createData()
    zero = np.zeros(model.nv)
    return np.column_stack([pin.rnea(model, data, x, zero, e) for e in np.eye(model.nv)])


def subtree_mass(model: pin.Model, jid: int) -> float:
    """Mass of every body beyond joint ``jid`` [kg]."""
    return float(sum(model.inertias[j].mass for j in model.subtrees[jid]))


def base_axes(robot, x) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Each base joint's kind (``"P"`` or ``"R"``), world axis and a point on it, at ``x``."""
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, x)
    out = []
    for jid in joint_ids(model, robot.base_joints):
        short = model.joints[jid].shortname()  # JointModelPX, JointModelRY, ...
        kind, local = short[10], short[11:]
        assert kind in "PR" and local in ("X", "Y", "Z"), short
        axis = data.oMi[jid].rotation @ np.eye(3)["XYZ".index(local)]
        out.append((kind, axis, data.oMi[jid].translation.copy()))
    return out


def axis_inertia(model: pin.Model, data: pin.Data, jid: int, a, o) -> float:
    r"""Moment of inertia of the bodies beyond joint ``jid`` about the axis ``a`` through ``o``.

    Parallel axes: :math:`\sum_b a^T R_b I_b R_b^T a + m_b |a \times (c_b - o)|^2`
    [kg m^2], from the placements in ``data`` (after forward kinematics).
    """
    return axes_inertia(model, data, model.subtrees[jid], (a, o), (a, o))


def axes_inertia(model: pin.Model, data: pin.Data, bodies, axis_i, axis_j) -> float:
    r"""Product of inertia of ``bodies`` about two axes ``(a, o)`` (direction, a point on it).

    :math:`\sum_b a_i^T R_b I_b R_b^T a_j + m_b (a_i \times (c_b - o_i)) \cdot
    (a_j \times (c_b - o_j))` [kg m^2]: the kinetic energy's coupling of unit rates
    about the two axes, ``H_b[i, j]`` of two revolute base joints for the bodies beyond both.
    """
    (a_i, o_i), (a_j, o_j) = axis_i, axis_j
    total = 0.0
    for b in bodies:
        inertia, T = model.inertias[b], data.oMi[b]
        R, c = T.rotation, T.act(inertia.lever)
        v_i, v_j = np.cross(a_i, c - o_i), np.cross(a_j, c - o_j)
        total += a_i @ R @ inertia.inertia @ R.T @ a_j + inertia.mass * v_i @ v_j
    return float(total)


def adjugate(A: np.ndarray) -> np.ndarray:
    """adj(A) from cofactors: adj[i, j] = (-1)^(i+j) det(A without row j, column i)."""
    n = A.shape[0]
    adj = np.empty_like(A)
    for i, j in itertools.product(range(n), repeat=2):
        minor = np.delete(np.delete(A, j, axis=0), i, axis=1)
        adj[i, j] = (-1) ** (i + j) * np.linalg.det(minor)
    return adj


# ------------------------------------------------- 0. dimensions, masses, springs
def test_dimensions_masses_and_springs(arm):
    """(n, m, k), total mass = base + arm URDF, K_b and D_b as the recipe (or URDF) says."""
    robot = arm.robot
    assert (robot.n, robot.m, robot.k) == RECIPES[arm.name]
    assert robot.model.nv == robot.n + robot.k
    section = yaml.safe_load((ROOT / "recipes" / f"{arm.name}.yaml").read_text())["robot"]
    urdf = section["urdf"]
    path = robot_data_file(urdf) if urdf.startswith("package://") else ROOT / "recipes" / urdf
    path = Path(path).resolve()
    arm_mass = sum(i.mass for i in pin.buildModelFromUrdf(str(path)).inertias)
    mount, given = section.get("mount"), section.get("base") or {}
    # mounting (and locking the Panda's fingers, TALOS's 23 joints) neither adds nor loses mass
    base_mass = mount["mass"] if mount else 0.0
    assert robot.total_mass == pytest.approx(base_mass + arm_mass, rel=1e-12)
    if mount:
        K, D = mount["stiffness"], mount["damping"]
    elif "stiffness" in given:  # the URDF's own joints, their springs in the recipe (TALOS)
        K, D = given["stiffness"], given["damping"]
    else:  # the URDF's <compliance> elements, read here with ElementTree
        joints = {j.get("name"): j for j in ET.parse(path).getroot().iter("joint")}
        elements = [joints[b].find("compliance") for b in robot.base_joints]
        K = [float(c.get("stiffness")) for c in elements]
        D = [float(c.get("damping")) for c in elements]
    np.testing.assert_array_equal(robot.K_b, np.diag(np.broadcast_to(K, robot.k)))
    np.testing.assert_array_equal(robot.D_b, np.diag(np.broadcast_to(D, robot.k)))


# ----------------------------------------------------- 1. task Jacobians, FD
def test_task_jacobians_match_central_differences(arm):
    robot = arm.robot
    data = robot.model.createData()
    for xi, q in configurations(arm):
        kin = robot.kinematics(xi, q)
        assert kin.J.shape == (robot.m, robot.n) and kin.J_base.shape == (robot.m, robot.k)
        np.testing.assert_allclose(kin.J, task_jacobian_fd(robot, xi, q, "q"), atol=ATOL_FD)
        np.testing.assert_allclose(kin.J_base, task_jacobian_fd(robot, xi, q, "xi"), atol=ATOL_FD)
        T = frame_pose(robot, data, configuration(robot, xi, q))
        x6 = np.concatenate((T.translation, pin.log3(T.rotation)))
        np.testing.assert_allclose(kin.p, x6[[ROW[a] for a in robot.task.axes]], atol=1e-12)
        np.testing.assert_allclose(kin.R, T.rotation, atol=1e-12)


# --------------------------------------------------------- 2. inertia blocks
def test_inertia_blocks_match_rnea_mass_matrix(arm):
    robot = arm.robot
    bv, av = v_index(robot.model, robot.base_joints), v_index(robot.model, robot.arm_joints)
    for xi, q in configurations(arm):
        kin = robot.kinematics(xi, q)
        M = mass_matrix_rnea(robot, configuration(robot, xi, q))
        tol = 1e-12 * np.abs(M).max()
        np.testing.assert_allclose(kin.H_b, M[np.ix_(bv, bv)], atol=tol)
        np.testing.assert_allclose(kin.H_bm, M[np.ix_(bv, av)], atol=tol)
        np.testing.assert_allclose(kin.H_m, M[np.ix_(av, av)], atol=tol)
        np.testing.assert_allclose(M, M.T, atol=tol)
        assert np.linalg.eigvalsh(M).min() > 0.0


def test_base_rows_are_the_generalised_momentum_of_the_base(arm):
    r"""Row i of ``[H_b H_bm]``: the momentum conjugate to base coordinate i, per unit velocity.

    It is the spatial momentum of the bodies beyond base joint i
    (``computeCentroidalMomentum`` of the model with the other bodies weightless,
    carried from their CoM to the world origin) projected on the joint's world
    motion axis: the linear momentum along ``a`` (prismatic), the angular
    momentum about the axis (revolute).  A mount carries every body on each of
    its joints; where the compliant joints are the URDF's own (TALOS's torso),
    the bodies below them (legs, pelvis) are fixed to the world, and the first
    torso link moves with the yaw only.
    """
    robot = arm.robot
    model = robot.model
    bv, av = v_index(model, robot.base_joints), v_index(model, robot.arm_joints)
    jids = joint_ids(model, robot.base_joints)
    fixed = model.inertias[0].mass  # the bodies on the world (universe) joint [kg]
    assert subtree_mass(model, jids[0]) + fixed == pytest.approx(robot.total_mass, rel=1e-12)
    if section_of(arm).get("mount"):
        assert fixed == 0.0
        for jid in jids:
            assert subtree_mass(model, jid) == pytest.approx(robot.total_mass, rel=1e-12)
    beyond = [weightless_outside(model, jid) for jid in jids]
    for xi, q in configurations(arm):
        kin = robot.kinematics(xi, q)
        x = configuration(robot, xi, q)
        data = model.createData()
        pin.computeJointJacobians(model, data, x)
        S = [pin.getJointJacobian(model, data, j, pin.WORLD)[:, v] for j, v in zip(jids, bv)]
        rows = np.empty((robot.k, model.nv))
        for i, (s, sub) in enumerate(zip(S, beyond)):
            data_i = sub.createData()
            for col, v in enumerate(np.eye(model.nv)):
                hg = pin.computeCentroidalMomentum(sub, data_i, x, v)
                c = data_i.com[0]
                rows[i, col] = s @ np.concatenate((hg.linear, hg.angular + np.cross(c, hg.linear)))
        tol = 1e-12 * max(1.0, np.abs(rows).max())
        np.testing.assert_allclose(kin.H_b, rows[:, bv], atol=tol)
        np.testing.assert_allclose(kin.H_bm, rows[:, av], atol=tol)


def weightless_outside(model: pin.Model, jid: int) -> pin.Model:
    """A copy of ``model`` whose bodies outside joint ``jid``'s subtree weigh nothing."""
    out = pin.Model(model)
    inside = set(model.subtrees[jid])
    for b in range(model.njoints):
        if b not in inside:
            out.inertias[b] = pin.Inertia.Zero()
    return out


def test_base_inertia_closed_forms(arm):
    r"""Prismatic along ``a``: ``H_b = m``, ``H_bm = m a^T J_CoM``; revolute: ``H_b = I_axis``,
    and between two revolute joints the product of inertia (:func:`axes_inertia`).

    ``m`` is the mass beyond the joint, ``J_CoM`` the Jacobian of that
    subtree's centre of mass (``jacobianSubtreeCenterOfMass``);
    :math:`I_{axis} = \sum_b a^T R_b I_b R_b^T a + m_b |a \times (c_b - o)|^2`
    over the bodies beyond the joint (parallel axes), ``o`` on the axis.
    The mount puts its base frame on the world frame at ``xi = 0``: the axes
    are world axes, named after the joints.
    """
    robot = arm.robot
    model = robot.model
    data = model.createData()
    av = v_index(model, robot.arm_joints)
    for xi, q in configurations(arm):
        kin = robot.kinematics(xi, q)
        x = configuration(robot, xi, q)
        pin.forwardKinematics(model, data, x)
        axes = base_axes(robot, x)
        jids = joint_ids(model, robot.base_joints)
        for i, (jid, name) in enumerate(zip(jids, robot.base_joints)):
            kind, a, o = axes[i]
            mass = subtree_mass(model, jid)
            if kind == "P":
                expected = np.eye(3)["xyz".index(name[-1])]
                np.testing.assert_allclose(a, expected, atol=1e-12)  # base_x moves along world x
                J_com = pin.jacobianSubtreeCenterOfMass(model, data, x, jid)
                assert kin.H_b[i, i] == pytest.approx(mass, rel=1e-12)
                np.testing.assert_allclose(kin.H_bm[i], mass * a @ J_com[:, av], atol=1e-12 * mass)
            else:
                I_axis = axis_inertia(model, data, jid, a, o)
                assert kin.H_b[i, i] == pytest.approx(I_axis, rel=1e-12)
        for i, j in itertools.permutations(range(robot.k), 2):
            (ki, ai, _), (kj, aj, _) = axes[i], axes[j]
            both = set(model.subtrees[jids[i]]) & set(model.subtrees[jids[j]])
            if ki == kj == "P":  # two translations: the mass beyond both, times a_i . a_j
                m_both = sum(model.inertias[b].mass for b in both)
                assert kin.H_b[i, j] == pytest.approx(m_both * ai @ aj, abs=1e-12)
            elif ki == kj == "R":  # two rotations (Z1, TALOS): the product of inertia
                I_ij = axes_inertia(model, data, both, axes[i][1:], axes[j][1:])
                assert kin.H_b[i, j] == pytest.approx(I_ij, abs=1e-12 * kin.H_b.max())


# ------------------------------------------------------------- 3. null space
def test_null_space_identities(arm):
    robot = arm.robot
    n, m, k = robot.n, robot.m, robot.k
    for xi, q in configurations(arm):
        kin = robot.kinematics(xi, q)
        J, H = kin.J, kin.H_bm
        J_vs = np.vstack((J, H))
        P = np.eye(n) - np.linalg.pinv(J) @ J
        np.testing.assert_allclose(J @ P, 0.0, atol=1e-12 * np.linalg.norm(J))
        det_JJt = np.linalg.det(J @ J.T)
        det_A = np.linalg.det(H @ P @ H.T)
        assert kin.det_JJt == pytest.approx(det_JJt, rel=1e-9)
        if k == n - m:  # square J_vs: adjugate columns, eq. (14)
            det = np.linalg.det(J_vs)
            np.testing.assert_array_equal(kin.J_vs, J_vs)
            assert kin.det_Jvs == pytest.approx(det, rel=1e-9)
            N_b = adjugate(J_vs)[:, m:]
            scale = np.linalg.norm(N_b)
            np.testing.assert_allclose(J @ N_b, 0.0, atol=1e-12 * np.linalg.norm(J) * scale)
            np.testing.assert_allclose(
                H @ N_b, det * np.eye(k), atol=1e-12 * np.linalg.norm(H) * scale
            )
            assert det**2 == pytest.approx(det_JJt * det_A, rel=1e-8)
            assert kin.as_measure == pytest.approx(abs(det), rel=1e-9)
            if n - m == 1:  # the cofactor null vector is the adjugate's last column
                np.testing.assert_allclose(kin.n_b, N_b[:, 0], atol=1e-12 * scale)
                np.testing.assert_allclose(J @ kin.n_b, 0.0, atol=1e-12 * np.linalg.norm(J) * scale)
                assert float(H[0] @ kin.n_b) == pytest.approx(det, rel=1e-9)
        else:  # k < n - m (UR5): the volume of the wide J_vs, Cauchy-Binet
            assert k < n - m
            assert kin.J_vs is None and math.isnan(kin.det_Jvs) and kin.n_b is None
            minors = [
                np.linalg.det(J_vs[:, list(c)]) for c in itertools.combinations(range(n), m + k)
            ]
            volume2 = np.linalg.det(J_vs @ J_vs.T)
            assert kin.as_measure**2 == pytest.approx(volume2, rel=1e-9)
            assert volume2 == pytest.approx(sum(d * d for d in minors), rel=1e-9)
            assert volume2 == pytest.approx(det_JJt * det_A, rel=1e-8)


def injected_damping(exp, kin, mode: str) -> np.ndarray:
    r""":math:`\Gamma` of a pinv_sc mode (:math:`H_{bm}\dot q_n = \Gamma G_b\Delta\xi`) at ``kin``.

    ``exact``: :math:`I`.  ``damped``: :math:`\det^2/(\det^2 + \lambda^2)\,I` for a
    square :math:`J_{vs}`, else :math:`A(A + \lambda^2 I)^{-1}`, :math:`A = H_{bm}PH_{bm}^T`;
    :math:`\lambda` the resolver's absolute one, or its default computed here: 0.2 of the
    coupling at the start.
    """
    k = kin.k
    if mode == "exact":
        return np.eye(k)
    lam = exp.resolver.lam
    if lam is None:  # the default: 0.2 of the coupling at the start (resolvers/scales.py)
        start = exp.robot.kinematics(exp.xi_eq, exp.q0, exp.xi_eq)
        if start.J_vs is not None:
            lam = 0.2 * abs(np.linalg.det(start.J_vs))
        else:
            N = np.linalg.svd(start.J)[2][start.m :].T
            lam = 0.2 * np.linalg.svd(start.H_bm @ N, compute_uv=False)[0]
    if kin.J_vs is not None:
        det = np.linalg.det(kin.J_vs)
        return det * det / (det * det + lam * lam) * np.eye(k)
    P = np.eye(kin.n) - np.linalg.pinv(kin.J) @ kin.J
    A = kin.H_bm @ P @ kin.H_bm.T
    return A @ np.linalg.inv(A + lam * lam * np.eye(k))


@pytest.mark.parametrize("mode", ["exact", "recipe"])
def test_pinv_sc_command_tracks_and_suppresses(arm, mode):
    r"""``J dq = v_ref``; the self-motion ``dq_n = dq - J^+ v_ref``: ``J dq_n = 0``, eq. (7) scaled.

    :math:`H_{bm}\dot q_n = \Gamma G_b\Delta\xi` with :math:`\Gamma = I` for ``exact``
    and the damped :math:`\Gamma` of the recipe's resolver (:func:`injected_damping`).
    """
    robot = arm.robot
    if mode == "exact":
        res = make_resolver("pinv_sc", {"mode": "exact"})
        with warnings.catch_warnings():
            warnings.simplefilter("error", PartialSuppressionWarning)  # k <= n - m: full
            res.setup(robot, arm.simulator.control_period, arm.gains)
    else:  # the recipe's own resolver, set up by build_experiment, begun at the start
        res = arm.resolver
        assert res.name == "pinv_sc" and res.mode == "damped"
        res.reset()
        start = robot.kinematics(arm.xi_eq, arm.q0, arm.xi_eq)
        res.solve(start, np.zeros(robot.m), Reference(0.0, start.p, np.zeros(robot.m)))
    rng = np.random.default_rng(11)
    for xi, q in configurations(arm):
        kin = robot.kinematics(xi, q)
        v_ref = rng.normal(0.0, 0.1, robot.m)
        dxi = rng.normal(0.0, 1e-3, robot.k)
        dq = res.solve(kin._replace(dxi=dxi), v_ref, Reference(0.0, kin.p, v_ref)).dq
        assert dq.shape == (robot.n,) and np.all(np.isfinite(dq))
        np.testing.assert_allclose(kin.J @ dq, v_ref, atol=1e-10)
        dq_n = dq - np.linalg.pinv(kin.J) @ v_ref
        np.testing.assert_allclose(kin.J @ dq_n, 0.0, atol=1e-10 * max(1.0, np.abs(dq_n).max()))
        target = (
            injected_damping(arm, kin, "exact" if mode == "exact" else "damped") @ arm.G_b @ dxi
        )
        np.testing.assert_allclose(
            kin.H_bm @ dq_n, target, rtol=1e-7, atol=1e-9 * np.abs(target).max()
        )


# ------------------------------------------------------------ 4. base modes
def locked_arm_model(robot, xi, q) -> pin.Model:
    """Pinocchio model of the base alone: the arm joints locked at ``q`` (rigid)."""
    locked = pin.buildReducedModel(
        robot.model, joint_ids(robot.model, robot.arm_joints), configuration(robot, xi, q)
    )
    assert tuple(locked.names[1:]) == robot.base_joints and locked.nv == robot.k
    return locked


def base_modes(H_b: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""Generalised eigenproblem :math:`K v = \omega^2 H_b v` (eigenvalues of :math:`H_b^{-1}K`).

    Returns :math:`\omega` [rad/s], ascending, and the mode shapes ``V``,
    :math:`V^T H_b V = I`.
    """
    w2, V = scipy.linalg.eigh(K, H_b)
    return np.sqrt(w2), V


def damped_modes(H_b, K, D) -> np.ndarray:
    r"""Eigenvalues :math:`-\zeta\omega + i\omega_d` of the linear base dynamics.

    :math:`H_b\ddot\delta + D\dot\delta + K\delta = 0`; the upper half plane,
    one per mode (light damping).
    """
    k = H_b.shape[0]
    A = np.block(
        [[np.zeros((k, k)), np.eye(k)], [-np.linalg.solve(H_b, K), -np.linalg.solve(H_b, D)]]
    )
    lam = np.linalg.eigvals(A)
    return np.sort_complex(lam[lam.imag > 0])


def free_vibration(model, K, D, xi_rest, xi_start, dt, duration) -> tuple[np.ndarray, np.ndarray]:
    r"""Free vibration from rest at ``xi_start``: RK4 on ``aba`` of the locked model.

    :math:`M(\xi)\ddot\xi + C\dot\xi + g(\xi) = -K(\xi - \xi_{rest}) - D\dot\xi`, time
    step ``dt`` [s]; returns time [s] and :math:`\xi` (one row per step).
    """
    data = model.createData()

    def f(x, v):
        return v, pin.aba(model, data, x, v, -K @ (x - xi_rest) - D @ v).copy()

    steps = int(round(duration / dt))
    x, v = np.array(xi_start, float), np.zeros(model.nv)
    out = np.empty((steps + 1, model.nq))
    out[0] = x
    for i in range(steps):
        k1x, k1v = f(x, v)
        k2x, k2v = f(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v)
        k3x, k3v = f(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v)
        k4x, k4v = f(x + dt * k3x, v + dt * k3v)
        x = x + dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        out[i + 1] = x
    return dt * np.arange(steps + 1), out


def gravity_stiffness(robot, xi, q) -> np.ndarray:
    r"""Gravity stiffness :math:`\partial g_b / \partial\xi` of the locked system, closed form.

    Base joint ``j`` moves the CoM :math:`c_b` of a body beyond it by
    :math:`s_j = a_j \times (c_b - o_j)` per unit rate (revolute, axis ``a_j`` through
    ``o_j``) or :math:`s_j = a_j` (prismatic); a joint ``i`` at or before ``j`` turns
    that motion with its angular rate :math:`\omega_i = a_i` (revolute) or 0
    (prismatic).  :math:`V'' _{ij} = -\sum_b m_b\, g \cdot (\omega_i \times s_j)`, over the
    bodies beyond ``j``: zero for translations, :math:`-\sum_b m_b\, g \cdot (a (a\cdot r_b) - r_b)`
    for one rotation (:math:`r_b = c_b - o`).
    """
    model = robot.model
    x = configuration(robot, xi, q)
    axes = base_axes(robot, x)
    if all(kind == "P" for kind, _, _ in axes):
        return np.zeros((robot.k, robot.k))
    data = model.createData()
    pin.forwardKinematics(model, data, x)
    g = model.gravity.linear
    jids = joint_ids(model, robot.base_joints)
    K = np.zeros((robot.k, robot.k))
    for i, j in itertools.product(range(robot.k), repeat=2):
        if axes[i][0] == "P" or jids[j] not in model.subtrees[jids[i]]:
            continue  # symmetric: the pair is counted from the joint nearer the world
        (_, a_i, _), (kind_j, a_j, o_j) = axes[i], axes[j]
        for b in model.subtrees[jids[j]]:
            inertia = model.inertias[b]
            c = data.oMi[b].act(inertia.lever)
            s = np.cross(a_j, c - o_j) if kind_j == "R" else a_j
            K[i, j] -= inertia.mass * g @ np.cross(a_i, s)
        K[j, i] = K[i, j]
    return K


def mode_runs(exp):
    """Start and one random configuration, with the base at its static equilibrium there."""
    robot = exp.robot
    q_random = configurations(exp, 1, seed=5)[1][1]
    return [
        (np.asarray(exp.xi0, float), np.asarray(exp.q0, float)),
        (static_equilibrium(robot, q_random).xi, q_random),
    ]


#: Amplitude of the mode shapes excited in :func:`identify_modes` [m or rad].
AMPLITUDE = 1e-3


def identify_modes(exp, locked, K, D, xi_c, xi_rest, omega, V, amplitude=AMPLITUDE):
    """Excite each mode shape from ``xi_c``: identified (omega_d, zeta) per mode, worst leakage.

    Leakage: the largest modal coordinate of the other modes, relative to the
    excited one (zero when ``V`` are the mode shapes and nothing couples them).
    """
    H_b = pin.crba(locked, locked.createData(), xi_c)
    found, leak = [], 0.0
    dt = 2 * math.pi / omega.max() / 200  # 200 steps per shortest period: RK4 phase error ~1e-8
    duration = 8 * 2 * math.pi / omega.min()  # 8 periods of the longest
    for i in range(len(omega)):
        shape = V[:, i] / np.abs(V[:, i]).max()
        t, xi = free_vibration(locked, K, D, xi_rest, xi_c + amplitude * shape, dt, duration)
        eta = (xi - xi_c) @ H_b @ V  # modal coordinates, V^T H_b V = I
        found.append(damped_oscillation(t, eta[:, i]))
        others = np.delete(eta, i, axis=1)
        if others.size:
            leak = max(leak, np.abs(others).max() / np.abs(eta[:, i]).max())
    return np.array(found), leak


def test_base_modes_undamped_without_gravity(arm):
    """omega_i = sqrt(eig(H_b^-1 K_b)): the base's free vibration, arm locked, D_b = 0, g = 0."""
    robot = arm.robot
    for xi, q in mode_runs(arm):
        kin = robot.kinematics(xi, q)
        locked = locked_arm_model(robot, xi, q)
        locked.gravity.linear[:] = 0.0
        np.testing.assert_allclose(pin.crba(locked, locked.createData(), xi), kin.H_b, rtol=1e-12)
        omega, V = base_modes(kin.H_b, kin.K_b)
        zero = np.zeros((robot.k, robot.k))
        found, leak = identify_modes(arm, locked, kin.K_b, zero, xi, xi, omega, V, AMPLITUDE)
        np.testing.assert_allclose(found[:, 0], omega, rtol=1e-4)
        np.testing.assert_allclose(found[:, 1], 0.0, atol=1e-4)
        # the eigenvectors are the mode shapes: the other mode stays at rest; about two axes
        # (Z1, TALOS) H_b turns with the tilt, a coupling of the order of the amplitude
        # (measured 0.83 and 0.065 times it)
        rotations = sum(kind == "R" for kind, _, _ in base_axes(robot, configuration(robot, xi, q)))
        assert leak < (AMPLITUDE if rotations > 1 else 1e-6)


def test_base_modes_damped_under_gravity(arm):
    r"""The real model (gravity, D_b) about its static equilibrium: damped frequency, damping.

    Linearised: :math:`H_b\ddot\delta + D_b\dot\delta + (K_b + \partial g_b/\partial\xi)\delta = 0`;
    the gravity stiffness is zero for a translating base and, for the xArm7's
    pedestal tilting about y, :math:`-m g (c_z - o_z)` (closed form, also
    checked against central differences of the gravity load).
    """
    robot = arm.robot
    for xi, q in mode_runs(arm):
        kin = robot.kinematics(xi, q)
        locked = locked_arm_model(robot, xi, q)
        data = locked.createData()
        zero = np.zeros(robot.k)

        def load(x, data=data, locked=locked, zero=zero):
            return pin.rnea(locked, data, x, zero, zero).copy()

        # xi is the static equilibrium: the spring (rest at 0) carries the gravity load
        np.testing.assert_allclose(
            robot.K_b @ xi + load(xi), 0.0, atol=1e-9 * max(1.0, np.abs(load(xi)).max())
        )
        K_g = gravity_stiffness(robot, xi, q)
        K_g_fd = np.column_stack(
            [(load(xi + 1e-6 * e) - load(xi - 1e-6 * e)) / 2e-6 for e in np.eye(robot.k)]
        )
        np.testing.assert_allclose(K_g, K_g_fd, atol=1e-6 * robot.K_b.max())
        K = kin.K_b + K_g
        omega, V = base_modes(kin.H_b, K)
        lam = damped_modes(kin.H_b, K, kin.D_b)
        found, _ = identify_modes(arm, locked, kin.K_b, kin.D_b, xi, zero, omega, V)
        # mode i of the undamped problem is the damped mode nearest to it (light damping)
        order = [int(np.argmin(np.abs(np.abs(lam) - w))) for w in omega]
        np.testing.assert_allclose(found[:, 0], lam.imag[order], rtol=1e-4)
        np.testing.assert_allclose(found[:, 1], -lam.real[order] / np.abs(lam[order]), rtol=1e-2)


def test_base_frequency_closed_forms(arm):
    r"""Arm locked: :math:`\omega = \sqrt{k/m}` (translating base), :math:`\sqrt{k/I}` (tilting);
    for two rotations (Z1, TALOS) :math:`\omega^2` the eigenvalues of :math:`H^{-1}K_b`, ``H``
    the moments and the product of inertia about the two axes (:func:`axes_inertia`)."""
    robot = arm.robot
    model = robot.model
    for xi, q in mode_runs(arm):
        kin = robot.kinematics(xi, q)
        omega, _ = base_modes(kin.H_b, kin.K_b)
        axes = base_axes(robot, configuration(robot, xi, q))
        jids = joint_ids(model, robot.base_joints)
        if all(kind == "P" for kind, _, _ in axes):
            # orthogonal axes, diagonal K_b: each coordinate is a mode, with the mass beyond it
            np.testing.assert_allclose(kin.H_b, np.diag(np.diag(kin.H_b)), atol=1e-12)
            closed = [
                math.sqrt(robot.K_b[i, i] / subtree_mass(model, j)) for i, j in enumerate(jids)
            ]
        elif robot.k == 1:  # one tilting coordinate: the moment of inertia about its axis
            data = model.createData()
            pin.forwardKinematics(model, data, configuration(robot, xi, q))
            _, a, o = axes[0]
            closed = [math.sqrt(robot.K_b[0, 0] / axis_inertia(model, data, jids[0], a, o))]
        else:  # rotations about several axes, the bodies beyond both joints for each pair
            assert all(kind == "R" for kind, _, _ in axes)
            data = model.createData()
            pin.forwardKinematics(model, data, configuration(robot, xi, q))
            H = np.empty((robot.k, robot.k))
            for i, j in itertools.product(range(robot.k), repeat=2):
                both = set(model.subtrees[jids[i]]) & set(model.subtrees[jids[j]])
                H[i, j] = axes_inertia(model, data, both, axes[i][1:], axes[j][1:])
            closed = np.sqrt(scipy.linalg.eigh(robot.K_b, H, eigvals_only=True))
        np.testing.assert_allclose(np.sort(omega), np.sort(closed), rtol=1e-12)
    if arm.name == "panda_pinv_sc":  # the recipe's comment: 29.8 rad/s with the 22.5 kg it carries
        assert omega[0] == pytest.approx(29.8, abs=0.05)


def base_mode_along_first_coordinate(robot, xi, q) -> tuple[float, complex]:
    """The locked arm's mode that a deflection of base coordinate 0 excites: omega_n, lambda."""
    kin = robot.kinematics(xi, q)
    K = kin.K_b + gravity_stiffness(robot, xi, q)
    omega, V = base_modes(kin.H_b, K)
    lam = damped_modes(kin.H_b, K, kin.D_b)
    i = int(np.argmax(np.abs(V[0])))  # each recipe's modes are its base coordinates
    return float(omega[i]), lam[int(np.argmin(np.abs(np.abs(lam) - omega[i])))]


def test_library_free_response_with_a_stiff_servo_is_the_locked_arm(arm):
    r"""trep_pin.modal.free_response tends to the locked arm as the servo stiffens.

    Servo bandwidth 600 rad/s (16 times the fastest base mode), 24 substeps
    (semi-implicit Euler stable: :math:`h\,2\omega_s\max_j M_{jj}(M^{-1})_{jj} < 1`):
    damped frequency within 0.5 %, damping ratio within 5 % (measured: 0.24 %
    and 3 % on the xArm7, below 0.05 % and 0.4 % on the others).
    """
    robot = arm.robot
    xi, q = np.asarray(arm.xi0, float), np.asarray(arm.q0, float)
    omega, lam = base_mode_along_first_coordinate(robot, xi, q)
    servo = Servo(600.0, 1.0, saturate_torque=False)
    t, x = free_response(robot, q, duration=8 * math.pi / omega, substeps=24, servo=servo)
    omega_d, zeta = damped_oscillation(t, x)
    assert omega_d == pytest.approx(lam.imag, rel=5e-3)
    assert zeta == pytest.approx(-lam.real / abs(lam), rel=5e-2)


def _held_free_response(arm, integrator=None, substeps=None):
    """Release the base 5 mm or 5 mrad, servos holding q0: (t, x, max |tau|/tau_max, drift)."""
    robot, spec = arm.robot, arm.simulator
    xi, q = np.asarray(arm.xi0, float), np.asarray(arm.q0, float)
    omega, _ = base_mode_along_first_coordinate(robot, xi, q)
    sim = Simulator(
        robot,
        spec.control_period,
        spec.substeps if substeps is None else substeps,
        spec.integrator if integrator is None else integrator,
        spec.servo,
    )
    start = xi.copy()
    start[0] += 5e-3
    sim.reset(start, q)
    steps = int(round(8 * math.pi / omega / spec.control_period))  # 4 periods
    t, x = spec.control_period * np.arange(steps + 1), np.empty(steps + 1)
    x[0], tau, drift = start[0] - xi[0], 0.0, 0.0
    for i in range(steps):
        sim.step(np.zeros(robot.n))
        x[i + 1] = sim.xi[0] - xi[0]
        tau = max(tau, float(np.nanmax(np.abs(sim.tau_arm) / robot.tau_max)))
        drift = max(drift, float(np.abs(sim.q - q).max()))
    return t, x, tau, drift


def test_explicit_servo_step_is_unstable_on_the_xarm7(experiments):
    """Why the default integrator treats the servo implicitly.

    With semi-implicit Euler (explicit servo, 4 sub-steps of 0.25 ms) the
    xArm7's 150 rad/s servos are past their stability limit at q0
    (h max eig(M^-1 K_d) = 2.4 > 2): the held arm chatters at its effort
    limits.  ``implicit_servo`` holds it (the test below).
    """
    recipe = load_recipe(ROOT / "recipes" / "xarm7_pinv_sc.yaml")
    robot_data_file(recipe.data["robot"]["urdf"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        xarm = experiments.setdefault("xarm7_pinv_sc", build_experiment(recipe))
    with pytest.warns(UserWarning, match=r"h \* max eig\(M\^-1 K_d\) = 2\.4"):
        _, _, tau, _ = _held_free_response(xarm, "semi_implicit_euler", 4)
    assert tau >= 1.0


def test_recipe_simulator_holds_the_arm_during_a_free_response(arm, request):
    """The recipe's simulator (servo, integrator, substeps) holds the arm: no saturation, 5 %.

    Released 5 mm or 5 mrad from equilibrium, the base rings and the servo
    holds the arm at ``q0``: no joint at its effort limit, the arm within
    0.01 rad, and the base's damped frequency within 5 % of the locked arm's
    (the 150 rad/s servo is not rigid: measured -0.2 % (4R) to -0.7 %
    (Panda), and -3.1 % on the xArm7, whose base mode is only 4 times
    slower than the servo).
    """
    xi, q = np.asarray(arm.xi0, float), np.asarray(arm.q0, float)
    omega, lam = base_mode_along_first_coordinate(arm.robot, xi, q)
    t, x, tau, drift = _held_free_response(arm)
    assert tau < 1.0, f"an arm joint reached its effort limit (|tau| / tau_max = {tau:.2f})"
    assert drift < 0.01, f"the arm left q0 by {drift:.3g} rad"
    omega_d, _ = damped_oscillation(t, x)
    assert omega_d == pytest.approx(lam.imag, rel=5e-2)
