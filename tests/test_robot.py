"""Tests of trep_pin.robot.

The kinematic and inertial quantities are checked against independent
computations: central finite differences, Pinocchio's centre-of-mass
routines, and closed forms of the planar 3R arm on a sliding base.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import LINK, TREP_R_URDF, make_trep_r, random_arm_q, random_xi

from trep_pin.exceptions import DimensionError, ModelError, TrepPinError
from trep_pin.redundancy import cofactor_null_vector
from trep_pin.robot import Robot
from trep_pin.task import Task
from trep_pin.urdf import read_compliance

N_CONFIGS = 8
M_BASE_TIP = 0.45  # [kg], Table 1: base tip mass m0
M_ARM = 0.74  # [kg]
M_TOTAL = 1.19  # [kg]


def random_configs(robot, rng, count=N_CONFIGS):
    return [(random_xi(robot, rng), random_arm_q(robot, rng)) for _ in range(count)]


def planar_tip(xi, q, length=LINK):
    """Tip position of TREP-R in closed form: base slides along x by xi."""
    a1, a12, a123 = q[0], q[0] + q[1], q[0] + q[1] + q[2]
    x = xi[0] + length * (np.cos(a1) + np.cos(a12) + np.cos(a123))
    y = length * (np.sin(a1) + np.sin(a12) + np.sin(a123))
    return np.array([x, y])


def central_difference(f, x, eps=1e-6):
    x = np.asarray(x, dtype=float)
    cols = []
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = eps
        cols.append((f(x + e) - f(x - e)) / (2.0 * eps))
    return np.column_stack(cols)


# ---------------------------------------------------------------- dimensions


def test_dimensions_and_joint_split(trep_r):
    assert (trep_r.n, trep_r.m, trep_r.k) == (3, 2, 1)
    assert trep_r.base_joints == ("base_x",)
    assert trep_r.arm_joints == ("joint1", "joint2", "joint3")
    assert "trep_r.urdf" in repr(trep_r) and "base_x" in repr(trep_r)


def test_compliance_read_from_urdf(trep_r):
    assert read_compliance(TREP_R_URDF) == {"base_x": (191.0, 0.33)}
    np.testing.assert_array_equal(trep_r.K_b, [[191.0]])
    np.testing.assert_array_equal(trep_r.D_b, [[0.33]])


def test_explicit_stiffness_wins_over_urdf():
    robot = make_trep_r(stiffness=100.0)
    np.testing.assert_array_equal(robot.K_b, [[100.0]])
    np.testing.assert_array_equal(robot.D_b, [[0.33]])  # still from <compliance>


def test_the_stiffness_given_is_copied_not_frozen_in_the_caller_s_hands():
    """A stiffness study edits one array between robots: Robot.from_urdf(stiffness=S) made
    the caller's S read-only ('assignment destination is read-only' at the next edit)."""
    S = np.array([[100.0]])
    robots = []
    for k in (100.0, 200.0):
        S[0, 0] = k
        robots.append(make_trep_r(stiffness=S))
    assert S.flags.writeable and [r.K_b[0, 0] for r in robots] == [100.0, 200.0]


def test_joint_limits_from_urdf(trep_r):
    np.testing.assert_allclose(trep_r.q_min, [-4.363, -2.618, -2.618])  # -250, -150, -150 deg
    np.testing.assert_allclose(trep_r.q_max, [4.363, 2.618, 2.618])
    np.testing.assert_allclose(trep_r.dq_max, [6.0] * 3)
    np.testing.assert_allclose(trep_r.tau_max, [2.0] * 3)
    np.testing.assert_allclose(trep_r.xi_min, [-0.05])
    np.testing.assert_allclose(trep_r.xi_max, [0.05])


# -------------------------------------------------------------------- masses


def test_the_robots_limits_and_base_are_read_only(trep_r):
    """A resolver's setup() that wrote ``lo = self.robot.q_min; lo -= 1.0`` (a copy meant)
    widened every joint limit at once — the guard's, the servo's, the end stops', the
    judging's — and a run 17 deg past its URDF limit was a clean result."""
    from trep_pin.robot import READ_ONLY

    for name in READ_ONLY:
        with pytest.raises(ValueError, match="read-only"):
            getattr(trep_r, name)[...] += 1
    lo = trep_r.q_min.copy()  # a copy is the resolver's to change
    lo -= 1.0
    assert np.all(trep_r.q_min == lo + 1.0)


def test_a_resolver_that_widens_the_limits_in_place_fails_its_run():
    from conftest import Q0

    from trep_pin.experiment import Experiment
    from trep_pin.paths import Hold
    from trep_pin.resolvers import Pinv
    from trep_pin.run import simulate
    from trep_pin.simulation import Simulator

    class Widen(Pinv):
        def setup(self, robot, control_period, gains):
            lo = robot.q_min
            lo -= 1.0

    robot = make_trep_r()
    exp = Experiment(robot, Hold(robot.tip_position([0.0], Q0), 0.1), Widen(), K=10.0,
                     G_b=0.0, q0=Q0, duration=0.1, simulator=Simulator(robot))  # fmt: skip

    with pytest.raises(ValueError, match="read-only"):
        simulate(exp)
    assert np.all(robot.q_min == make_trep_r().q_min)


def test_total_mass(trep_r):
    assert trep_r.total_mass == pytest.approx(M_TOTAL, abs=1e-12)
    assert pin.computeTotalMass(trep_r.model) == pytest.approx(M_TOTAL, abs=1e-12)


def test_arm_mass_and_base_inertia(trep_r, rng):
    data = trep_r.model.createData()
    pin.computeSubtreeMasses(trep_r.model, data)
    j1 = trep_r.model.getJointId("joint1")
    assert data.mass[j1] == pytest.approx(M_ARM, abs=1e-12)
    assert M_TOTAL - M_BASE_TIP == pytest.approx(M_ARM)
    # everything rides on the sliding base: H_b is the total mass at every q
    for xi, q in random_configs(trep_r, rng, 4):
        kin = trep_r.kinematics(xi, q)
        np.testing.assert_allclose(kin.H_b, [[M_TOTAL]], atol=1e-12)


def test_mass_matrix_blocks_symmetric_positive(trep_r, rng):
    for xi, q in random_configs(trep_r, rng, 4):
        kin = trep_r.kinematics(xi, q)
        M = pin.crba(trep_r.model, trep_r.model.createData(), trep_r.full_q(xi, q))
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(kin.H_m, kin.H_m.T, atol=1e-14)
        assert np.linalg.eigvalsh(kin.H_m).min() > 0.0
        np.testing.assert_allclose(kin.H_bm, M[:1, 1:], atol=1e-14)
        np.testing.assert_allclose(kin.H_m, M[1:, 1:], atol=1e-14)


# ---------------------------------------------------------------- kinematics


def test_tip_position_closed_form(trep_r, rng):
    for xi, q in random_configs(trep_r, rng):
        np.testing.assert_allclose(trep_r.tip_position(xi, q), planar_tip(xi, q), atol=1e-14)
        np.testing.assert_allclose(trep_r.kinematics(xi, q).p, planar_tip(xi, q), atol=1e-14)


def test_start_tip_position(trep_r, q0):
    p = trep_r.tip_position(np.zeros(1), q0)
    np.testing.assert_allclose(p, [0.021, 0.209], atol=1e-3)


def test_J_matches_finite_differences(trep_r, rng):
    for xi, q in random_configs(trep_r, rng):
        kin = trep_r.kinematics(xi, q)
        J_fd = central_difference(lambda qq, xi=xi: trep_r.tip_position(xi, qq), q)
        assert kin.J.shape == (2, 3)
        np.testing.assert_allclose(kin.J, J_fd, atol=1e-9)


def test_J_base_matches_finite_differences(trep_r, rng):
    for xi, q in random_configs(trep_r, rng, 4):
        kin = trep_r.kinematics(xi, q)
        J_fd = central_difference(lambda x, q=q: trep_r.tip_position(x, q), xi)
        np.testing.assert_allclose(kin.J_base, J_fd, atol=1e-9)
        np.testing.assert_allclose(kin.J_base, [[1.0], [0.0]], atol=1e-12)


def test_H_bm_equals_total_mass_times_com_jacobian(trep_r, rng):
    """For a translating base, H_bm = m_total * J_CoM[x, arm] (base direction x)."""
    model = trep_r.model
    data = model.createData()
    for xi, q in random_configs(trep_r, rng):
        kin = trep_r.kinematics(xi, q)
        Jcom = pin.jacobianCenterOfMass(model, data, trep_r.full_q(xi, q))
        expected = pin.computeTotalMass(model) * Jcom[0, trep_r.arm_v]
        np.testing.assert_allclose(kin.H_bm[0], expected, atol=1e-12)


def test_H_bm_equals_base_momentum_of_unit_arm_velocities(trep_r, rng):
    """Column j of H_bm is the x momentum of all bodies for the arm velocity e_j.

    Computed from the finite-difference velocity of the centre of mass
    (forward kinematics only) and, separately, from Pinocchio's centroidal
    momentum.
    """
    model = trep_r.model
    data = model.createData()
    mass = pin.computeTotalMass(model)
    for xi, q in random_configs(trep_r, rng, 4):
        kin = trep_r.kinematics(xi, q)

        def com(qq, xi=xi):
            return pin.centerOfMass(model, data, trep_r.full_q(xi, qq)).copy()

        momentum_fd = mass * central_difference(com, q)[0]
        np.testing.assert_allclose(kin.H_bm[0], momentum_fd, atol=1e-9)
        for j in range(trep_r.n):
            v = trep_r.full_v(np.zeros(1), np.eye(trep_r.n)[j])
            hg = pin.computeCentroidalMomentum(model, data, trep_r.full_q(xi, q), v)
            assert kin.H_bm[0, j] == pytest.approx(hg.linear[0], abs=1e-12)


def test_null_vector_and_determinants(trep_r, rng):
    for xi, q in random_configs(trep_r, rng):
        kin = trep_r.kinematics(xi, q)
        scale = np.linalg.norm(kin.J) ** 2
        np.testing.assert_allclose(kin.J @ kin.n_b, 0.0, atol=1e-14 * scale)
        J_vs = np.vstack([kin.J, kin.H_bm])
        np.testing.assert_allclose(kin.J_vs, J_vs, atol=0)
        det_np = np.linalg.det(J_vs)
        assert kin.det_Jvs == pytest.approx(det_np, rel=1e-9, abs=1e-16)
        assert kin.det_Jvs == pytest.approx(float(kin.H_bm[0] @ kin.n_b), rel=1e-9, abs=1e-16)
        assert kin.det_JJt == pytest.approx(np.linalg.det(kin.J @ kin.J.T), rel=1e-9, abs=1e-16)
        assert kin.det_JJt >= 0.0


def test_n_b_is_eq21(trep_r, rng):
    """Eq. (21): the signed 2x2 minors of J of a planar 3R arm."""
    l1 = l2 = l3 = LINK
    for xi, q in random_configs(trep_r, rng):
        _, q2, q3 = q
        expected = np.array(
            [
                l2 * l3 * np.sin(q3),
                -l3 * (l2 * np.sin(q3) + l1 * np.sin(q2 + q3)),
                l1 * (l2 * np.sin(q2) + l3 * np.sin(q2 + q3)),
            ]
        )
        np.testing.assert_allclose(trep_r.kinematics(xi, q).n_b, expected, atol=1e-15)


def test_kinematics_quantities_do_not_alias(trep_r, rng):
    xi1, q1 = random_xi(trep_r, rng), random_arm_q(trep_r, rng)
    k1 = trep_r.kinematics(xi1, q1)
    saved = {f: np.array(getattr(k1, f), copy=True) for f in k1._fields}
    xi2, q2 = random_xi(trep_r, rng), random_arm_q(trep_r, rng)
    k2 = trep_r.kinematics(xi2, q2)
    trep_r.tip_position(xi2 + 0.01, q2 + 0.1)
    assert not np.allclose(k2.J, saved["J"])  # the second call did change things
    for f, v in saved.items():
        np.testing.assert_array_equal(np.asarray(getattr(k1, f)), v, err_msg=f)


def test_kinematics_inputs_copied(trep_r, q0):
    xi = np.zeros(1)
    q = q0.copy()
    kin = trep_r.kinematics(xi, q)
    xi[0], q[0] = 0.01, 0.0
    np.testing.assert_array_equal(kin.xi, [0.0])
    np.testing.assert_array_equal(kin.q, q0)


def test_non_contiguous_split_uses_right_blocks(rng, tmp_path):
    """A base joint in the middle of the chain: index arrays instead of slices (base_x an
    arm joint: its <compliance> taken out, which would refuse it)."""
    urdf = tmp_path / "trep_r.urdf"
    urdf.write_text(re.sub(r"<compliance[^>]*/>", "", TREP_R_URDF.read_text()))
    robot = Robot.from_urdf(urdf, ["joint2"], Task("tip"), stiffness=1.0, damping=0.1)
    assert robot.arm_joints == ("base_x", "joint1", "joint3")
    model, data = robot.model, robot.model.createData()
    for _ in range(3):
        x = rng.uniform(-0.5, 0.5, model.nq)
        xi, q = x[[2]], x[[0, 1, 3]]
        kin = robot.kinematics(xi, q)
        M = pin.crba(model, data, x)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(kin.H_b, M[np.ix_([2], [2])], atol=1e-14)
        np.testing.assert_allclose(kin.H_bm, M[np.ix_([2], [0, 1, 3])], atol=1e-14)
        np.testing.assert_allclose(kin.H_m, M[np.ix_([0, 1, 3], [0, 1, 3])], atol=1e-14)
        J_fd = central_difference(lambda qq, xi=xi: robot.tip_position(xi, qq), q)
        np.testing.assert_allclose(kin.J, J_fd, atol=1e-9)


def test_non_square_task_has_no_J_vs():
    robot = Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x",)))
    kin = robot.kinematics(np.zeros(1), np.array([0.3, 1.2, -0.9]))
    assert kin.J.shape == (1, 3)
    assert kin.J_vs is None and kin.n_b is None
    assert np.isnan(kin.det_Jvs)


# -------------------------------------------------------- cofactor null vector


@pytest.mark.parametrize("m", [1, 2, 3, 4])
def test_cofactor_null_vector(m, rng):
    for _ in range(5):
        J = rng.normal(size=(m, m + 1))
        n = cofactor_null_vector(J)
        assert n.shape == (m + 1,)
        np.testing.assert_allclose(J @ n, 0.0, atol=1e-12)
        # the definition: signed maximal minors, by NumPy
        expected = [
            (-1.0) ** (m + i) * np.linalg.det(np.delete(J, i, axis=1)) for i in range(m + 1)
        ]
        np.testing.assert_allclose(n, expected, rtol=1e-10, atol=1e-12)
        for _ in range(3):
            h = rng.normal(size=m + 1)
            assert np.linalg.det(np.vstack([J, h])) == pytest.approx(h @ n, rel=1e-10, abs=1e-12)


def test_cofactor_null_vector_is_nonzero_at_full_rank(rng):
    J = rng.normal(size=(2, 3))
    assert np.linalg.norm(cofactor_null_vector(J)) > 0.0


def test_cofactor_null_vector_rejects_wrong_shape():
    with pytest.raises(DimensionError, match=r"m x \(m\+1\).*2 x 2"):
        cofactor_null_vector(np.eye(2))


# -------------------------------------------------------------------- errors


def test_missing_urdf(tmp_path):
    path = tmp_path / "nowhere" / "robot.urdf"
    with pytest.raises(ModelError, match=re.escape(str(path)) + ".*not found"):
        Robot.from_urdf(path, ["base_x"], Task("tip"))


def test_unknown_base_joint():
    with pytest.raises(ModelError, match=r"base joint 'base_y' does not exist.*joint1"):
        Robot.from_urdf(TREP_R_URDF, ["base_y"], Task("tip"))


def test_unknown_task_frame():
    with pytest.raises(ModelError, match=r"task frame 'hand' does not exist.*tip"):
        Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("hand"))


def test_malformed_urdf(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text('<robot name="broken"><link name="a"></robot')
    with pytest.raises(ModelError, match=re.escape(str(path)) + ".*cannot read URDF"):
        Robot.from_urdf(path, ["base_x"], Task("tip"))


def test_base_joint_without_compliance(tmp_path):
    text = TREP_R_URDF.read_text()
    text = re.sub(r"<compliance[^>]*/>", "", text)
    path = tmp_path / "stiff.urdf"
    path.write_text(text)
    with pytest.raises(ModelError, match=r"base joint 'base_x' has no <compliance"):
        Robot.from_urdf(path, ["base_x"], Task("tip"))
    with pytest.raises(ModelError, match=r"no <compliance"):  # damping still missing
        Robot.from_urdf(path, ["base_x"], Task("tip"), stiffness=191.0)
    robot = Robot.from_urdf(path, ["base_x"], Task("tip"), stiffness=191.0, damping=0.33)
    np.testing.assert_array_equal(robot.K_b, [[191.0]])


def test_compliance_without_stiffness_or_damping(tmp_path):
    """Each of stiffness and damping comes from <compliance> or is given: no default 0."""
    element = '<compliance stiffness="191.0" damping="0.33"/>'
    path = tmp_path / "soft.urdf"
    path.write_text(TREP_R_URDF.read_text().replace(element, '<compliance damping="0.33"/>'))
    with pytest.raises(ModelError) as info:
        Robot.from_urdf(path, ["base_x"], Task("tip"))
    assert str(info.value).startswith(
        f"{path}: base joint 'base_x' has a <compliance> element without stiffness"
    )
    assert "base.stiffness" in str(info.value) and info.value.field == "base.joints"
    robot = Robot.from_urdf(path, ["base_x"], Task("tip"), stiffness=150.0)  # given instead
    np.testing.assert_array_equal(robot.K_b, [[150.0]])
    np.testing.assert_array_equal(robot.D_b, [[0.33]])
    path.write_text(TREP_R_URDF.read_text().replace(element, '<compliance stiffness="191.0"/>'))
    with pytest.raises(ModelError, match=r"'base_x' has a <compliance> element without damping"):
        Robot.from_urdf(path, ["base_x"], Task("tip"))
    path.write_text(TREP_R_URDF.read_text().replace('stiffness="191.0"', 'stiffness="0"'))
    np.testing.assert_array_equal(Robot.from_urdf(path, ["base_x"], Task("tip")).K_b, [[0.0]])


def test_bad_compliance_values(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text(TREP_R_URDF.read_text().replace('stiffness="191.0"', 'stiffness="soft"'))
    with pytest.raises(ModelError, match=r"'base_x'.*must be numbers"):
        Robot.from_urdf(path, ["base_x"], Task("tip"))


@pytest.mark.parametrize(
    ("attribute", "value"),
    [("stiffness", "-191.0"), ("stiffness", "nan"), ("damping", "inf"), ("damping", "-0.33")],
)
def test_a_compliance_that_is_no_spring_or_damper_is_refused_naming_the_urdf(
    tmp_path, attribute, value
):
    """A negative or non-finite <compliance> value was refused as the recipe's
    robot.base.stiffness (a key the recipe did not set), naming neither file nor joint."""
    path = tmp_path / "bad.urdf"
    old = 'stiffness="191.0"' if attribute == "stiffness" else 'damping="0.33"'
    path.write_text(TREP_R_URDF.read_text().replace(old, f'{attribute}="{value}"'))
    with pytest.raises(ModelError) as info:
        Robot.from_urdf(path, ["base_x"], Task("tip"))
    assert str(info.value).startswith(f"{path}: joint 'base_x': <compliance> {attribute}=")
    assert "expected a finite number >= 0" in str(info.value)


def test_negative_stiffness():
    with pytest.raises(ModelError, match=r"base stiffness.*positive semi-definite"):
        make_trep_r(stiffness=-1.0)
    with pytest.raises(ModelError, match=r"base damping.*positive semi-definite"):
        make_trep_r(damping=-0.1)


def test_two_base_joints_matrix_stiffness():
    task = Task("tip")
    with pytest.raises(ModelError, match=r"base stiffness: expected a symmetric matrix"):
        Robot.from_urdf(
            TREP_R_URDF, ["base_x", "joint1"], task, stiffness=[[1.0, 2.0], [0.0, 1.0]], damping=0.0
        )
    K = np.array([[2.0, 0.5], [0.5, 1.0]])
    robot = Robot.from_urdf(
        TREP_R_URDF, ["base_x", "joint1"], task, stiffness=K, damping=[0.1, 0.2]
    )
    assert (robot.n, robot.k) == (2, 2)
    np.testing.assert_array_equal(robot.K_b, K)
    np.testing.assert_array_equal(robot.D_b, np.diag([0.1, 0.2]))
    xi, q = np.array([0.01, 0.4]), np.array([-0.3, 0.8])
    kin = robot.kinematics(xi, q)
    assert kin.J_base.shape == (2, 2) and kin.H_b.shape == (2, 2) and kin.H_bm.shape == (2, 2)
    J_fd = central_difference(lambda x: robot.tip_position(x, q), xi)
    np.testing.assert_allclose(kin.J_base, J_fd, atol=1e-9)
    assert kin.H_b[0, 0] == pytest.approx(M_TOTAL) and kin.H_b[1, 1] > 0.0
    with pytest.raises(DimensionError, match=r"expected 2 diagonal values, got 3"):
        Robot.from_urdf(TREP_R_URDF, ["base_x", "joint1"], task, stiffness=[1, 2, 3], damping=0)


@pytest.mark.parametrize(
    ("axes", "message"),
    [((), "at least one"), (("w",), "unknown axis 'w'"), (("x", "x"), "repeated axis")],
)
def test_invalid_task_axes(axes, message):
    with pytest.raises(ModelError, match=message):
        Task("tip", axes)


def test_task_rows():
    assert Task("tip", ("x", "z")).rows == [0, 2]
    assert Task("tip", ["y"]).axes == ("y",)


def test_no_base_joints():
    with pytest.raises(ModelError, match="at least one compliant base joint"):
        Robot.from_urdf(TREP_R_URDF, [], Task("tip"))


def test_check_arm_length(trep_r):
    with pytest.raises(DimensionError, match=r"expected 3 values.*got 2"):
        trep_r.check_arm([0.0, 0.0])


def test_errors_share_the_base_class():
    assert issubclass(ModelError, TrepPinError) and issubclass(DimensionError, TrepPinError)


# ------------------------------------------------- URDFs of real arms, made small
def trep_r_variant(tmp_path, edit, name="variant.urdf"):
    """robots/trep_r.urdf edited as an element tree (``edit(root)``), written to tmp_path."""
    import xml.etree.ElementTree as ET

    root = ET.parse(TREP_R_URDF).getroot()
    edit(root)
    path = tmp_path / name
    path.write_text(ET.tostring(root, encoding="unicode"))
    return path


def element(root, tag, name):
    return next(e for e in root.iter(tag) if e.get("name") == name)


def joint3_named_link2(root):
    """joint3 renamed 'link2', the name of its parent link (as the SO-100's 'gripper')."""
    element(root, "joint", "joint3").set("name", "link2")


def test_a_task_frame_that_is_a_link_and_a_joint_is_the_link(tmp_path, q0):
    path = trep_r_variant(tmp_path, joint3_named_link2)
    robot = Robot.from_urdf(path, ["base_x"], Task("link2", ("x",)))  # moved by joint 1 only
    frame = robot.model.frames[robot.frame_id]
    assert frame.type == pin.FrameType.BODY
    # the link's origin is at joint 2, one link from joint 1 (not at joint 3)
    expect = LINK * np.array([np.cos(q0[0])])
    np.testing.assert_allclose(robot.tip_position([0.0], q0), expect, atol=1e-12)


def test_a_task_frame_name_with_no_link_among_several_frames_is_refused(trep_r):
    model = trep_r.model.copy()
    jid = model.getJointId("joint3")
    for kind in (pin.FrameType.OP_FRAME, pin.FrameType.SENSOR):
        model.addFrame(pin.Frame("marker", jid, 0, pin.SE3.Identity(), kind))
    with pytest.raises(
        ModelError, match=r"task frame 'marker' names 2 frames \(op frame, sensor\)"
    ):
        Robot(model, ["base_x"], Task("marker", ("x", "y")), 191.0, 0.33)


def test_locking_a_joint_named_like_its_parent_link(tmp_path):
    path = trep_r_variant(tmp_path, joint3_named_link2)
    robot = Robot.from_urdf(path, ["base_x"], Task("tip", ("x", "y")), locked_joints={"link2": 0.3})
    assert robot.arm_joints == ("joint1", "joint2") and robot.locked_joints == {"link2": 0.3}
    q = np.array([0.4, -0.5])
    a = np.cumsum([0.4, -0.5, 0.3])
    expect = LINK * np.array([np.cos(a).sum(), np.sin(a).sum()])
    np.testing.assert_allclose(robot.tip_position([0.0], q), expect, atol=1e-12)
    # the locked joint's frame keeps its name; the link is the body frame
    names = [(f.name, f.type) for f in robot.model.frames if f.name == "link2"]
    assert sorted(t.name for _, t in names) == ["BODY", "FIXED_JOINT"]


def fixed_mimic_of_joint3(root):
    """motor3_mount (fixed) with a <mimic> of joint3, as the Talos gripper's fixed links."""
    import xml.etree.ElementTree as ET

    ET.SubElement(element(root, "joint", "motor3_mount"), "mimic", joint="joint3")


def test_a_mimic_on_a_fixed_joint_moves_nothing(tmp_path):
    path = trep_r_variant(tmp_path, fixed_mimic_of_joint3)
    locked = Robot.from_urdf(
        path, ["base_x"], Task("tip", ("x", "y")), locked_joints={"joint3": 0.2}
    )
    assert locked.arm_joints == ("joint1", "joint2") and locked.locked_joints == {"joint3": 0.2}
    free = Robot.from_urdf(path, ["base_x"], Task("tip", ("x", "y")))
    assert free.arm_joints == ("joint1", "joint2", "joint3")


def test_a_urdf_named_by_a_package_uri(tmp_path, monkeypatch):
    import shutil

    from trep_pin import packages

    (tmp_path / "mybot").mkdir()
    shutil.copy(TREP_R_URDF, tmp_path / "mybot" / "trep_r.urdf")
    monkeypatch.setenv("TREP_PIN_PACKAGE_PATH", str(tmp_path))
    uri = "package://mybot/trep_r.urdf"
    for given in (uri, Path(uri)):  # pathlib writes it package:/mybot/...
        robot = Robot.from_urdf(given, ["base_x"], Task("tip", ("x", "y")))
        assert robot.source == str(tmp_path / "mybot" / "trep_r.urdf")
    assert packages.is_package_uri(Path(uri)) and not packages.is_package_uri(Path("a/b"))


# ------------------------------------------------- links that are not bodies
def set_inertial(link, mass=None, **inertia):
    def edit(root):
        el = element(root, "link", link).find("inertial")
        if mass is not None:
            el.find("mass").set("value", str(mass))
        for k, v in inertia.items():
            el.find("inertia").set(k, str(v))

    return edit


BAD_LINKS = {
    "negative mass": ("link2", {"mass": -0.025}, "expected a finite mass >= 0"),
    "nan mass": ("link2", {"mass": "nan"}, "expected a finite mass >= 0"),
    "zero mass, inertia kept": ("link2", {"mass": 0}, "a zero mass with a nonzero inertia"),
    "negative inertia": ("link2", {"izz": -2e-5}, "not positive semi-definite"),
    "indefinite inertia": ("link1", {"ixy": 1e-4}, "not positive semi-definite"),  # ixy² > ixx iyy
    "not a number": ("link2", {"ixx": "heavy"}, "expected numbers"),
}


@pytest.mark.parametrize("link,values,expect", BAD_LINKS.values(), ids=BAD_LINKS.keys())
def test_links_that_are_not_bodies_are_refused_by_name(tmp_path, link, values, expect):
    path = trep_r_variant(tmp_path, set_inertial(link, **values))
    with pytest.raises(ModelError) as info:
        Robot.from_urdf(path, ["base_x"], Task("tip", ("x", "y")))
    assert str(info.value).startswith(f"{path}: link '{link}': <inertial>: ")
    assert expect in str(info.value)


def test_a_massless_link_is_a_frame_and_a_joint_moving_nothing_is_refused(tmp_path):
    from trep_pin.urdf import check_moving_inertia as _check_moving_inertia

    massless_tip = trep_r_variant(tmp_path, set_inertial("tip", mass=0))  # zero inertia already
    robot = Robot.from_urdf(massless_tip, ["base_x"], Task("tip", ("x", "y")))
    assert robot.total_mass == pytest.approx(M_TOTAL - 0.095)
    _check_moving_inertia(robot.model, massless_tip)  # link3 still moves with joint 3

    def massless_end(root):
        for name in ("link3", "tip"):
            set_inertial(name, mass=0, ixx=0, iyy=0, izz=0)(root)

    path = trep_r_variant(tmp_path, massless_end, "end.urdf")
    robot = Robot.from_urdf(path, ["base_x"], Task("tip", ("x", "y")))  # statics need no mass
    with pytest.raises(ModelError, match=r"joint 'joint3' moves no mass: the joint-space inertia"):
        _check_moving_inertia(robot.model, path)


@pytest.mark.parametrize("convention", ["world", "without"])
def test_one_update_gives_the_separate_passes_numbers(trep_r, rng, convention, monkeypatch):
    """``update``: the placement, frame Jacobian and mass matrix of CRBA in the world
    convention (which leaves the joint Jacobians behind) equal those of the separate
    passes (forward kinematics and joint Jacobians, then CRBA), and where Pinocchio has
    no conventions the separate passes are run."""
    from trep_pin import kinematics

    if convention == "without":
        monkeypatch.setattr(kinematics, "_CRBA_WORLD", None)
    model, fid = trep_r.model, trep_r.frame_id
    data, ref = model.createData(), model.createData()
    for _ in range(20):
        x = trep_r.full_q(random_xi(trep_r, rng), random_arm_q(trep_r, rng))
        T, J6, M = kinematics.update(model, data, x, fid)
        pin.computeJointJacobians(model, ref, x)
        T_ref = pin.updateFramePlacement(model, ref, fid)
        J_ref = pin.getFrameJacobian(model, ref, fid, pin.LOCAL_WORLD_ALIGNED)
        M_ref = pin.crba(model, ref, x)
        assert np.array_equal(T.homogeneous, T_ref.homogeneous)
        assert np.array_equal(J6, J_ref)
        np.testing.assert_allclose(M, M_ref, rtol=0, atol=1e-15)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=0)  # both triangles filled
        assert np.array_equal(kinematics.mass_matrix(model, ref, x), M)


@pytest.mark.parametrize(
    ("frame", "axes", "rank", "unmoved"),
    [("tip", ("x", "y"), 2, []), ("tip", ("x", "z"), 1, ["z"]),
     ("world", ("x", "y"), 0, ["x", "y"]), ("link2", ("x", "y"), 1, [])],
)  # fmt: skip
def test_task_reach_is_the_rank_of_j_over_the_joint_ranges(frame, axes, rank, unmoved):
    """What the check of a task reads: the largest rank of J over configurations drawn
    across the joint ranges, and the axes no arm joint moves the frame along (link2,
    moved by joint 1 only: rank 1 with no zero row)."""
    from trep_pin.kinematics import task_reach

    model = pin.buildModelFromUrdf(str(TREP_R_URDF))
    arm = [model.getJointId(j) for j in ("joint1", "joint2", "joint3")]
    arm_q = [model.joints[i].idx_q for i in arm]
    fid = model.getFrameId(frame)
    assert task_reach(model, fid, arm_q, arm_q, axes) == (rank, unmoved)
