"""Spatial tasks: orientation axes, the log-map error, orientation references."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, make_trep_r

from trep_pin import Experiment, Robot, Simulator, Task, make_resolver, simulate
from trep_pin.equilibrium import static_equilibrium
from trep_pin.exceptions import DimensionError, ModelError, RecipeError
from trep_pin.paths import Hold, Line, OrientationHold, Slerp, TaskPath, rotation_from_rpy
from trep_pin.recipe import build_experiment, load_recipe

POSE = ("x", "y", "z", "rx", "ry", "rz")
#: Start of the spatial arm, away from its singularities [rad].
Q7 = np.array([0.3, 0.6, -0.2, -1.2, 0.4, 0.9, 0.1])


def _link(name: str, mass: float, length: float) -> str:
    i = 1e-3 * mass
    return f"""
  <link name="{name}">
    <inertial><origin xyz="0 0 {length / 2}"/><mass value="{mass}"/>
      <inertia ixx="{i}" iyy="{i}" izz="{i / 2}" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>"""


def spatial_arm_urdf() -> str:
    """A 7-joint serial arm (axes z y z y z y z) on a compliant prismatic base along x."""
    parts = ['<robot name="spatial7">', '  <link name="world"/>', _link("base", 2.0, 0.0)]
    parts.append("""
  <joint name="base_x" type="prismatic">
    <parent link="world"/><child link="base"/><axis xyz="1 0 0"/>
    <limit lower="-0.05" upper="0.05" effort="100" velocity="1"/>
    <compliance stiffness="2000.0" damping="2.0"/>
  </joint>""")
    parent, length = "base", 0.1
    for j, axis in enumerate("zyzyzyz", start=1):
        xyz = {"z": "0 0 1", "y": "0 1 0"}[axis]
        parts.append(_link(f"link{j}", 0.4, 0.15))
        parts.append(f"""
  <joint name="joint{j}" type="revolute">
    <parent link="{parent}"/><child link="link{j}"/>
    <origin xyz="0 0 {length}"/><axis xyz="{xyz}"/>
    <limit lower="-2.9" upper="2.9" effort="50" velocity="3"/>
  </joint>""")
        parent, length = f"link{j}", 0.15
    parts.append("""
  <link name="tip"/>
  <joint name="tip_joint" type="fixed">
    <parent link="link7"/><child link="tip"/><origin xyz="0 0 0.1"/>
  </joint>
</robot>""")
    return "\n".join(parts)


@pytest.fixture(scope="module")
def spatial(tmp_path_factory):
    path = tmp_path_factory.mktemp("spatial") / "spatial7.urdf"
    path.write_text(spatial_arm_urdf())
    robot = Robot.from_urdf(path, ["base_x"], Task("tip", POSE))
    robot.model.gravity.linear[:] = 0.0  # the arm moves in space, no gravity here
    return robot


# ---------------------------------------------------------------- task axes


def test_task_axes_validation():
    assert Task("tip", POSE).rows == [0, 1, 2, 3, 4, 5]
    t = Task("tip", ("rz", "x", "y"))
    assert t.rows == [5, 0, 1]
    assert t.position_index == [1, 2] and t.orientation_index == [0]
    with pytest.raises(ModelError, match="unknown axis 'rw'"):
        Task("tip", ("x", "rw"))
    with pytest.raises(ModelError, match="repeated axis"):
        Task("tip", ("rz", "rz"))


def test_jacobian_against_finite_differences(spatial):
    r"""Rows 0..2: d p / dq; rows 3..5: world angular velocity, log3(R(q+h) R(q-h)^T) / 2h."""
    xi = np.array([0.003])
    kin = spatial.kinematics(xi, Q7)
    assert kin.J.shape == (6, 7) and kin.J_vs.shape == (7, 7)
    h = 1e-6
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = h
        Rp, Rm = spatial.tip_rotation(xi, Q7 + dq), spatial.tip_rotation(xi, Q7 - dq)
        w = pin.log3(Rp @ Rm.T) / (2 * h)
        np.testing.assert_allclose(kin.J[3:, i], w, atol=1e-8)
        pin.framesForwardKinematics(spatial.model, spatial.data, spatial.full_q(xi, Q7 + dq))
        pp = spatial.data.oMf[spatial.frame_id].translation.copy()
        pin.framesForwardKinematics(spatial.model, spatial.data, spatial.full_q(xi, Q7 - dq))
        pm = spatial.data.oMf[spatial.frame_id].translation.copy()
        np.testing.assert_allclose(kin.J[:3, i], (pp - pm) / (2 * h), atol=1e-8)
    # task coordinates: position and the rotation vector of R
    np.testing.assert_allclose(kin.p[3:], pin.log3(kin.R), atol=1e-14)
    np.testing.assert_allclose(kin.R, spatial.tip_rotation(xi, Q7), atol=1e-14)


def test_determinants_from_the_minors_agree_with_lu(spatial):
    """n = m + 1 = 7: det(J J^T) by Cauchy-Binet and det J_vs by expansion along H_bm, from the
    cofactor minors, are numpy.linalg's determinants of the same matrices."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = rng.uniform(-2.5, 2.5, 7)
        kin = spatial.kinematics(np.array([rng.uniform(-0.01, 0.01)]), q)
        assert kin.n_b is not None and kin.J_vs.shape == (7, 7)
        scale = np.linalg.norm(kin.J) ** 6  # of det(J J^T), m = 6
        assert kin.det_JJt == pytest.approx(
            np.linalg.det(kin.J @ kin.J.T), rel=1e-9, abs=1e-13 * scale
        )
        scale = scale**0.5 * np.linalg.norm(kin.H_bm)
        assert kin.det_Jvs == pytest.approx(np.linalg.det(kin.J_vs), rel=1e-9, abs=1e-13 * scale)
        assert kin.as_measure == abs(kin.det_Jvs)


def test_task_error_is_world_rotation_vector():
    task = Task("tip", POSE)
    R = rotation_from_rpy([0.2, -0.4, 1.0])
    phi = np.array([0.01, -0.02, 0.03])
    R_d = pin.exp3(phi) @ R  # rotated by phi about world axes
    e = task.error(np.zeros(6), np.zeros(6), R_d, R)
    np.testing.assert_allclose(e[3:], phi, atol=1e-15)
    sub = Task("tip", ("x", "rz"))
    e = sub.error(np.zeros(2), np.zeros(2), pin.exp3(np.array([0, 0, 0.4])) @ R, R)
    np.testing.assert_allclose(e, [0.0, 0.4], atol=1e-15)  # exact about one axis


# ------------------------------------------------------------- orientations


@pytest.mark.parametrize("timing", ["smooth", "linear"])
def test_slerp_angular_velocity_matches_finite_differences(timing):
    R0 = rotation_from_rpy([0.1, 0.2, 0.3])
    R1 = rotation_from_rpy([-0.5, 0.7, 1.2])
    s = Slerp(R0, R1, 2.0, timing)
    np.testing.assert_allclose(s.sample(0.0)[0], R0, atol=1e-15)
    np.testing.assert_allclose(s.sample(2.0)[0], R1, atol=1e-15)
    np.testing.assert_allclose(s.sample(2.0 - 1e-12)[0], R1, atol=1e-9)
    h = 1e-6
    for t in np.linspace(0.1, 1.9, 7):
        R, w = s.sample(t)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        w_fd = pin.log3(s.sample(t + h)[0] @ s.sample(t - h)[0].T) / (2 * h)
        np.testing.assert_allclose(w, w_fd, atol=1e-7)
    assert np.all(s.sample(3.0)[1] == 0.0)


def test_task_path_orders_coordinates_as_the_task():
    task = Task("tip", ("rz", "x", "y"))
    R0 = rotation_from_rpy([0.0, 0.0, 0.3])
    path = TaskPath(task, Line([0.1, 0.2], [0.2, 0.2], 1.0), Slerp(R0, np.eye(3), 1.0))
    pd, vd, R_d = path.reference(0.5)
    assert pd[0] == pytest.approx(0.15) and pd[1:] == pytest.approx([0.15, 0.2])
    assert vd[0] == pytest.approx(-0.3 * 1.875)  # quintic rate at mid-way: 1.875/duration
    np.testing.assert_allclose(pin.log3(R_d), [0, 0, 0.15], atol=1e-12)
    with pytest.raises(Exception, match="no orientation axes"):
        TaskPath(Task("tip", ("x", "y")), Hold([0.0, 0.0]), OrientationHold(np.eye(3)))
    with pytest.raises(Exception, match="position path has 3 coordinates"):
        TaskPath(task, Hold([0.0, 0.0, 0.0]), OrientationHold(np.eye(3)))


# ---------------------------------------------------------- closed loop, 6-D


def test_pose_hold_with_orientation_error_decays_like_exp_minus_Kt(spatial):
    K = 10.0
    xi0 = static_equilibrium(spatial, Q7).xi  # where the run starts
    p0 = spatial.tip_position(xi0, Q7)[:3]
    R0 = spatial.tip_rotation(xi0, Q7)
    phi = 0.05 * np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)  # 50 mrad, world axes
    path = TaskPath(spatial.task, Hold(p0, 1.0), OrientationHold(pin.exp3(phi) @ R0))
    exp = Experiment(spatial, path, make_resolver("pinv"), K=K, G_b=0.0, q0=Q7,
                     duration=0.4, simulator=Simulator(spatial), start_tolerance=0.1)  # fmt: skip
    tr = simulate(exp)
    assert tr.completed
    np.testing.assert_allclose(tr.e[0, 3:], phi, atol=1e-12)
    for t in (0.1, 0.2, 0.3):
        i = int(round(t / 1e-3))
        ratio = tr.e_rot[i] / (0.05 * math.exp(-K * t))
        assert ratio == pytest.approx(1.0, abs=0.1), (t, ratio)
    assert tr.e_track.max() < 2e-3  # the position stays put while the tip turns
    # the error keeps its direction (linear regime): it shrinks along phi
    i = 200
    assert np.dot(tr.e[i, 3:], phi) / (np.linalg.norm(tr.e[i, 3:]) * 0.05) > 0.99


def test_an_oriented_task_refuses_a_path_without_an_orientation_reference(spatial):
    xi0 = static_equilibrium(spatial, Q7).xi
    # six coordinates, the tip's start pose (its rotation as log3), but no rotation R_d
    pose = np.r_[spatial.tip_position(xi0, Q7)[:3], pin.log3(spatial.tip_rotation(xi0, Q7))]
    exp = Experiment(spatial, Hold(pose, 1.0), make_resolver("pinv"), K=10.0, G_b=0.0, q0=Q7,
                     duration=0.1, simulator=Simulator(spatial))  # fmt: skip
    with pytest.raises(DimensionError, match=r"orientation axes \['rx', 'ry', 'rz'\]") as err:
        simulate(exp)
    assert err.value.field == "path"
    assert "expected a path with an orientation reference" in str(err.value)


def test_pose_interpolation_tracks_on_spatial_arm(spatial):
    xi0 = static_equilibrium(spatial, Q7).xi  # where the run starts
    p0 = spatial.tip_position(xi0, Q7)[:3]
    R0 = spatial.tip_rotation(xi0, Q7)
    R1 = pin.exp3(np.array([0.0, 0.0, 0.3])) @ R0
    path = TaskPath(spatial.task, Line(p0, p0 + [0.0, 0.03, -0.02], 1.0), Slerp(R0, R1, 1.0))
    exp = Experiment(spatial, path, make_resolver("pinv_sc", {"mode": "damped", "lam": 1e-4}),
                     K=10.0, G_b=10.0, q0=Q7, duration=1.2,
                     simulator=Simulator(spatial))  # fmt: skip
    tr = simulate(exp)
    assert tr.completed
    assert tr.e_track.max() < 1e-3 and tr.e_rot.max() < 5e-3
    R_end = spatial.tip_rotation(tr.xi[-1], tr.q[-1])
    assert np.linalg.norm(pin.log3(R1 @ R_end.T)) < 1e-3


# ------------------------------------------------------- planar rz, recipes

PLANAR_RECIPE = """
name: planar_4r_rz
robot:
  urdf: {urdf}
  mount: {{axes: [x, y], stiffness: [200.0, 300.0], damping: [0.4, 0.5], mass: 0.5}}
  task: {{frame: tip, axes: {axes}}}
initial: {{q_deg: [117, -40, -35, -25]}}
path:
  type: line
  end: [0.10, 0.25]
  duration: 1.0
  orientation: {orientation}
gains: {{K: 10.0, g_b: 10.0}}
resolver: {{name: pinv}}
simulation: {{duration: 1.3}}
output: {{recording: false}}
"""


def _recipe(
    tmp_path, axes="[x, y, rz]", orientation="{type: interpolate, end_rpy_deg: [0, 0, 30]}"
):
    text = PLANAR_RECIPE.format(
        urdf=ROOT / "robots" / "planar_4r.urdf", axes=axes, orientation=orientation
    )
    f = tmp_path / "planar.yaml"
    f.write_text(text)
    return f


def test_planar_rz_task_from_recipe(tmp_path):
    exp = build_experiment(load_recipe(_recipe(tmp_path)))
    assert exp.robot.m == 3 and isinstance(exp.path.orientation, Slerp)
    kin = exp.robot.kinematics(exp.xi0, exp.q0)
    np.testing.assert_allclose(kin.J[2], np.ones(4), atol=1e-12)  # rz row of a planar arm
    assert kin.p[2] == pytest.approx(math.radians(17.0), abs=1e-12)  # sum of the joint angles
    tr = simulate(exp)
    assert tr.completed
    assert tr.e_track.max() < 1e-3 and tr.e_rot.max() < 1e-3
    assert tr.p[-1, 2] == pytest.approx(math.radians(30.0), abs=1e-3)
    np.testing.assert_allclose(tr.e[:, 2], tr.pd[:, 2] - tr.p[:, 2], atol=1e-12)


@pytest.mark.parametrize(
    ("axes", "orientation", "key", "match"),
    [
        ("[x, rw]", "{type: hold}", "robot.task.axes", "unknown axis 'rw'"),
        ("[x, y, x]", "{type: hold}", "robot.task.axes", "axis 'x' given twice"),
        ("[x, y]", "{type: hold}", "path.orientation", "no orientation axis"),
        ("[x, y, rz]", "{type: spin}", "path.orientation.type", "expected 'hold' or"),
        ("[x, y, rz]", "{type: interpolate}", "path.orientation.end_rpy_deg", "missing"),
        ("[x, y, rz]", "{type: hold, end_rpy_deg: [0, 0, 1]}", "path.orientation.end_rpy_deg",
         "not used by a 'hold'"),
        ("[rz]", "{type: hold}", "path.type", "no position axis"),
    ],
)  # fmt: skip
def test_recipe_task_errors_name_file_and_key(tmp_path, axes, orientation, key, match):
    f = _recipe(tmp_path, axes, orientation)
    with pytest.raises(RecipeError, match=match) as info:
        build_experiment(load_recipe(f))
    assert str(info.value).startswith(f"{f}: {key}: ")


def test_arc_plane_must_be_position_axes(tmp_path):
    f = _recipe(tmp_path)
    text = f.read_text().replace("type: line\n  end: [0.10, 0.25]", "type: arc\n  radius: 0.02\n"
                                 "  plane: [x, rz]")  # fmt: skip
    f.write_text(text)
    with pytest.raises(RecipeError, match="two distinct position axes") as info:
        build_experiment(load_recipe(f))
    assert str(info.value).startswith(f"{f}: path.plane: ")


# ------------------------------------------------------- TREP-R untouched


def test_trep_r_position_task_keeps_its_coordinates():
    robot = make_trep_r()
    q = np.radians([139.0, -53.0, -60.0])
    kin = robot.kinematics(np.array([0.002]), q)
    pin.framesForwardKinematics(robot.model, robot.data, robot.full_q([0.002], q))
    T = robot.data.oMf[robot.frame_id]
    assert np.array_equal(kin.p, T.translation[:2])
    assert np.array_equal(kin.R, T.rotation)
    assert np.array_equal(robot.tip_position([0.002], q), T.translation[:2])


def test_recording_of_an_orientation_task(tmp_path):
    """Only the position axes place the tip paths in 3D; the rz series still recorded."""
    from trep_pin.recording import write_recording

    exp = build_experiment(
        load_recipe(_recipe(tmp_path)).with_overrides({"simulation.duration": 0.2})
    )
    tr = simulate(exp)
    out = tmp_path / "rz.rrd"
    write_recording(out, tr, exp)
    rerun = Path(sys.executable).with_name("rerun")
    done = subprocess.run([str(rerun), "rrd", "verify", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
