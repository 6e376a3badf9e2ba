"""Mounting an arm URDF on a compliant base (trep_pin.mount) and the recipe's robot.mount.

The cross-check: TREP-R's arm, cut out of robots/trep_r.urdf and mounted on
a one-coordinate base with the beam's parameters, is the same model as the
hand-written robots/trep_r.urdf.  Then the composed URDF as a file, the
joints and matrices of 1 to 6 base coordinates, the base's free vibration
with the arm locked, every error, and the 4R recipe.
"""

from __future__ import annotations

import re
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
import yourdfpy
from conftest import TREP_R_URDF, make_trep_r, random_arm_q, trep_r_task

from trep_pin import RecipeError, build_experiment, load_recipe, parse_recipe
from trep_pin.composition import MOUNT_AXES, compose
from trep_pin.equilibrium import static_equilibrium
from trep_pin.exceptions import ModelError
from trep_pin.meshes import missing_meshes
from trep_pin.metrics import summarize
from trep_pin.modal import damped_oscillation, free_response
from trep_pin.mount import Mount, MountError, mount
from trep_pin.recipe import schema_entry
from trep_pin.robot import Robot
from trep_pin.run import simulate
from trep_pin.task import Task
from trep_pin.urdf import read_compliance

ROOT = Path(__file__).resolve().parents[1]
ARM_4R = ROOT / "robots" / "planar_4r.urdf"
RECIPE_4R = ROOT / "recipes" / "planar_4r_pinv_sc.yaml"
TIP_XY = Task("tip", ("x", "y"))

#: TREP-R's base: tip mass m0 [kg], k_b [N/m], d_b [N s/m] (Table 2), and the
#: inertial of robots/trep_r.urdf's base_tip link.
TREP_R_BASE = dict(mass=0.45, stiffness=191.0, damping=0.33, com=[0, 0, -0.01], inertia=1e-4)

# the 4R's base in recipes/planar_4r_pinv_sc.yaml
BASE_4R = dict(stiffness=[200.0, 300.0], damping=[0.4, 0.5], mass=0.5, inertia=[1e-3] * 3)


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    """Composed URDFs of these tests go to tmp_path, not the user's cache."""
    monkeypatch.setenv("TREP_PIN_CACHE", str(tmp_path / "cache"))


def trep_r_arm(tmp_path: Path) -> Path:
    """TREP-R's arm alone: robots/trep_r.urdf without world, base_x and base_tip's inertial."""
    root = ET.parse(TREP_R_URDF).getroot()
    for el in list(root):
        if (el.tag == "link" and el.get("name") == "world") or (
            el.tag == "joint" and el.get("name") == "base_x"
        ):
            root.remove(el)
    base_tip = next(link for link in root.iter("link") if link.get("name") == "base_tip")
    base_tip.remove(base_tip.find("inertial"))
    path = tmp_path / "trep_r_arm.urdf"
    path.write_text(ET.tostring(root, encoding="unicode"))
    return path


def mounted_trep_r(tmp_path: Path) -> Robot:
    return mount(trep_r_arm(tmp_path), Mount(("x",), **TREP_R_BASE), trep_r_task())


def arm_4r(axes, **base) -> Robot:
    values = {**BASE_4R, **base}
    k = len(axes)
    for key in ("stiffness", "damping"):
        if np.ndim(values[key]) == 1 and len(values[key]) != k:
            values[key] = np.linspace(100.0, 100.0 + 50.0 * (k - 1), k) * (
                1 if key == "stiffness" else 2e-3
            )
    return mount(ARM_4R, Mount(tuple(axes), **values), TIP_XY)


# ------------------------------------------------------- TREP-R cross-check
def test_mounted_trep_r_arm_is_trep_r(tmp_path, rng):
    ref, mounted = make_trep_r(), mounted_trep_r(tmp_path)
    assert mounted.base_joints == ("base_x",) and mounted.arm_joints == ref.arm_joints
    assert mounted.total_mass == pytest.approx(ref.total_mass, rel=1e-12)
    np.testing.assert_allclose(mounted.K_b, [[191.0]])
    np.testing.assert_allclose(mounted.D_b, [[0.33]])
    np.testing.assert_allclose(mounted.xi_min, [-0.1])  # the mount's default range
    for _ in range(10):
        xi, q = rng.uniform(-0.05, 0.05, 1), random_arm_q(ref, rng)
        a, b = ref.kinematics(xi, q), mounted.kinematics(xi, q)
        for name in ("p", "J", "J_base", "H_b", "H_bm", "H_m", "n_b"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), atol=1e-12, err_msg=name)
        assert b.det_Jvs == pytest.approx(a.det_Jvs, rel=1e-9, abs=1e-15)
        assert b.det_JJt == pytest.approx(a.det_JJt, rel=1e-9)


def test_source_is_the_composed_urdf(tmp_path):
    robot = mounted_trep_r(tmp_path)
    path = Path(robot.source)
    assert path.is_file() and path.parent == tmp_path / "cache" / "mounted"
    assert path.name.startswith("trep_r_mounted-") and path.suffix == ".urdf"
    assert read_compliance(path) == {"base_x": (191.0, 0.33)}
    assert Path(mounted_trep_r(tmp_path).source) == path  # same arm and base: same file


# ------------------------------------------------ the composed URDF as a file
def test_composed_urdf_loads_alone_in_yourdfpy_and_pinocchio(tmp_path):
    base = Mount(("x", "y"), **BASE_4R)
    comp = compose(ARM_4R, base)
    path = comp.write(tmp_path / "out")
    urdf = yourdfpy.URDF.load(str(path))  # scene graph and geometry too
    assert urdf.validate()
    assert urdf.base_link == "world"
    assert urdf.actuated_joint_names == ["base_x", "base_y", "joint1", "joint2", "joint3", "joint4"]
    assert {j.name: j.type for j in urdf.robot.joints}["base_mount"] == "fixed"
    assert urdf.link_map["base"].inertial.mass == pytest.approx(0.5)
    assert urdf.link_map["base_x_link"].inertial is None  # massless link between the joints
    urdf.update_cfg({"base_x": 0.01, "base_y": -0.02})
    np.testing.assert_allclose(urdf.get_transform("link0", "world")[:3, 3], [0.01, -0.02, 0.0])

    model = pin.buildModelFromUrdf(str(path))
    assert list(model.names)[1:] == ["base_x", "base_y", "joint1", "joint2", "joint3", "joint4"]
    assert sum(i.mass for i in model.inertias) == pytest.approx(0.5 + 0.84)
    np.testing.assert_allclose(model.upperPositionLimit[:2], [0.1, 0.1])
    assert read_compliance(path) == {"base_x": (200.0, 0.4), "base_y": (300.0, 0.5)}
    # the arm's part is the arm's URDF: same links and joints, same kinematics
    arm = pin.buildModelFromUrdf(str(ARM_4R))
    q = np.radians([117.0, -40.0, -35.0, -25.0])
    d_arm, d_all = arm.createData(), model.createData()
    pin.framesForwardKinematics(arm, d_arm, q)
    pin.framesForwardKinematics(model, d_all, np.concatenate(([0.0, 0.0], q)))
    tip_arm = d_arm.oMf[arm.getFrameId("tip")].translation
    np.testing.assert_allclose(d_all.oMf[model.getFrameId("tip")].translation, tip_arm)


def test_mount_pose_places_the_arm(tmp_path):
    xyz, rpy = np.array([0.01, -0.02, 0.03]), np.array([0.1, -0.2, 0.3])
    robot = mount(
        ARM_4R, Mount(("x",), 200.0, mass=0.5, xyz=xyz, rpy=rpy), Task("tip")
    )  # link0 is read below
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.full_q([0.0], np.zeros(4)))
    placement = data.oMf[robot.model.getFrameId("link0")]
    np.testing.assert_allclose(placement.translation, xyz, atol=1e-15)
    expected = pin.rpy.rpyToMatrix(*rpy)
    np.testing.assert_allclose(placement.rotation, expected, atol=1e-15)


# -------------------------------------------------- 1 to 6 base coordinates
AXES_CASES = [
    ("x",),
    ("rz",),
    ("y", "x"),
    ("x", "rz"),
    ("x", "y", "z"),
    ("rx", "ry", "rz"),
    ("z", "rx", "y", "ry"),
    ("x", "y", "z", "rx", "ry"),
    MOUNT_AXES,
]


@pytest.mark.parametrize("axes", AXES_CASES, ids=["".join(a) for a in AXES_CASES])
def test_base_coordinates_give_their_joints_and_matrices(axes):
    k = len(axes)
    stiffness = np.linspace(100.0, 300.0, k)
    damping = np.linspace(0.1, 0.6, k)
    robot = mount(ARM_4R, Mount(axes, stiffness, damping, mass=0.5, inertia=1e-3), TIP_XY)
    assert robot.base_joints == tuple(f"base_{a}" for a in axes)
    assert robot.k == k and robot.n == 4
    for a in axes:
        joint = robot.model.joints[robot.model.getJointId(f"base_{a}")]
        kind = ("P" if len(a) == 1 else "R") + a[-1].upper()
        assert joint.shortname() == f"JointModel{kind}", a
    np.testing.assert_allclose(robot.K_b, np.diag(stiffness))
    np.testing.assert_allclose(robot.D_b, np.diag(damping))
    limits = [0.1 if len(a) == 1 else 0.5 for a in axes]
    np.testing.assert_allclose(robot.xi_max, limits)
    np.testing.assert_allclose(robot.xi_min, -np.array(limits))
    # the chain runs x, y, z, rx, ry, rz whatever the order of Δξ
    chain = [n for n in robot.model.names[1:] if n.startswith("base_")]
    assert chain == [f"base_{a}" for a in MOUNT_AXES if a in axes]
    kin = robot.kinematics(np.zeros(k), np.radians([117.0, -40.0, -35.0, -25.0]))
    assert kin.H_b.shape == (k, k) and kin.H_bm.shape == (k, 4)
    assert (kin.J_vs is not None) == (k == 2)


def test_full_stiffness_and_damping_matrices():
    K = np.array([[200.0, 30.0, 5.0], [30.0, 300.0, -10.0], [5.0, -10.0, 4.0]])
    D = np.array([[0.4, 0.1, 0.0], [0.1, 0.5, 0.0], [0.0, 0.0, 0.02]])
    robot = arm_4r(("x", "y", "rz"), stiffness=K.tolist(), damping=D.tolist())
    np.testing.assert_allclose(robot.K_b, K)
    np.testing.assert_allclose(robot.D_b, D)
    # the URDF keeps the diagonal in <compliance>, the full matrices in a comment
    assert read_compliance(robot.source) == {
        "base_x": (200.0, 0.4),
        "base_y": (300.0, 0.5),
        "base_rz": (4.0, 0.02),
    }
    assert "full matrices" in Path(robot.source).read_text()


def test_translating_base_inertia_is_the_total_mass():
    robot = arm_4r(("x", "y", "z"), stiffness=[200.0, 300.0, 400.0], damping=[0.0] * 3)
    for q in (np.zeros(4), np.radians([117.0, -40.0, -35.0, -25.0])):
        kin = robot.kinematics(np.zeros(3), q)
        np.testing.assert_allclose(kin.H_b, robot.total_mass * np.eye(3), rtol=1e-12)


def test_rotating_base_inertia_is_the_inertia_about_the_axis():
    robot = arm_4r(("rz",), stiffness=[50.0], damping=[0.0], inertia=[1e-3, 2e-3, 3e-3])
    q = np.radians([117.0, -40.0, -35.0, -25.0])
    kin = robot.kinematics([0.0], q)
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, robot.full_q([0.0], q))
    izz = 0.0  # sum over bodies of I_zz about the world z axis (parallel axes)
    for i in range(1, model.njoints):
        body = data.oMi[i].act(model.inertias[i])
        c = body.lever
        izz += body.inertia[2, 2] + body.mass * (c[0] ** 2 + c[1] ** 2)
    assert kin.H_b[0, 0] == pytest.approx(izz, rel=1e-12)


# ------------------------------------------------------ free vibration
def _locked_free_vibration(robot: Robot, q: np.ndarray, mode: np.ndarray, duration=3.0):
    """The base alone (arm locked at q, Pinocchio's reduced model) released along ``mode``."""
    locked = [robot.model.getJointId(a) for a in robot.arm_joints]
    reduced = pin.buildReducedModel(
        robot.model, locked, robot.full_q(static_equilibrium(robot, q).xi, q)
    )
    data = reduced.createData()
    order = [reduced.getJointId(b) - 1 for b in robot.base_joints]  # reduced v index per Δξ
    dt, steps = 1e-4, int(duration / 1e-4)
    x = np.zeros(reduced.nq)
    x[order] = 1e-6 * mode
    v = np.zeros(reduced.nv)
    trace = np.empty(steps)
    K = np.zeros((reduced.nv, reduced.nv))
    K[np.ix_(order, order)] = robot.K_b
    for i in range(steps):  # semi-implicit Euler, no damping
        v = v + dt * pin.aba(reduced, data, x, v, -K @ x)
        x = x + dt * v
        trace[i] = x[order] @ mode
    return (
        dt * np.arange(1, steps + 1),
        trace,
        pin.crba(reduced, data, np.zeros(reduced.nq))[np.ix_(order, order)],
    )


@pytest.mark.parametrize("axes", [("x", "y"), ("x", "rz")], ids=["xy", "x-rz"])
def test_base_modes_with_the_arm_locked(axes):
    stiffness = [[200.0, 20.0], [20.0, 300.0]] if axes == ("x", "y") else [[200.0, 0.0], [0.0, 8.0]]
    robot = arm_4r(axes, stiffness=stiffness, damping=[0.0, 0.0], inertia=[3e-3, 3e-3, 5e-3])
    q = np.radians([117.0, -40.0, -35.0, -25.0])
    H_b = robot.kinematics(static_equilibrium(robot, q).xi, q).H_b
    w2, modes = np.linalg.eig(np.linalg.solve(H_b, robot.K_b))  # ω² = eig(H_b⁻¹ K_b)
    for omega2, mode in zip(w2.real, modes.real.T):
        t, x, H_locked = _locked_free_vibration(robot, q, mode / np.abs(mode).max())
        np.testing.assert_allclose(H_locked, H_b, rtol=1e-12)  # the locked system is H_b
        omega, zeta = damped_oscillation(t, x)
        assert omega == pytest.approx(np.sqrt(omega2), rel=2e-3), (axes, mode)


def test_free_response_with_the_servos_holding_the_arm():
    """trep_pin.modal's simulated release (servos hold the arm) gives the same x mode."""
    robot = arm_4r(("x", "y"))
    q = np.radians([117.0, -40.0, -35.0, -25.0])
    t, x = free_response(robot, q, xi0=2e-3, duration=3.0)
    omega, zeta = damped_oscillation(t, x)
    H_b = robot.kinematics(static_equilibrium(robot, q).xi, q).H_b
    assert omega == pytest.approx(np.sqrt(200.0 / H_b[0, 0]), rel=5e-3)
    assert zeta == pytest.approx(0.4 / (2.0 * np.sqrt(200.0 * H_b[0, 0])), rel=0.1)


# ------------------------------------------------------------------ errors
def recipe_text(**robot) -> str:
    data = yaml.safe_load(RECIPE_4R.read_text())
    data["robot"]["urdf"] = str(ARM_4R)
    for key, value in robot.items():
        node, parts = data["robot"], key.split("__")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        if value is None:
            node.pop(parts[-1], None)
        else:
            node[parts[-1]] = value
    data["simulation"]["duration"] = 0.05
    return yaml.safe_dump(data, sort_keys=False)


def build(tmp_path: Path, text: str):
    path = tmp_path / "recipe.yaml"
    path.write_text(text)
    return build_experiment(load_recipe(path)), path


def bad_arm(tmp_path: Path, text: str) -> str:
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    return str(path)


ARM_ONE_JOINT = """<robot name="one">
  <link name="{root}"><inertial><mass value="0.1"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>{visual}</link>
  <joint name="{joint}" type="revolute"><parent link="{root}"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="2" velocity="6"/>{compliance}</joint>
  <link name="l1"><inertial><origin xyz="0.05 0 0"/><mass value="0.1"/>
    <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.1 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="2" velocity="6"/></joint>
  <link name="l2"><inertial><origin xyz="0.05 0 0"/><mass value="0.1"/>
    <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
</robot>"""


def small_arm(root="root", joint="j1", visual="", compliance="") -> str:
    return ARM_ONE_JOINT.format(root=root, joint=joint, visual=visual, compliance=compliance)


BAD = {
    "urdf does not parse": (
        lambda tmp: {"urdf": bad_arm(tmp, "<robot name='x'><link name='a'></robot>")},
        r"robot\.urdf",
        "does not parse",
    ),
    "urdf not a robot": (
        lambda tmp: {"urdf": bad_arm(tmp, "<model name='x'/>")},
        r"robot\.urdf",
        "does not parse.*expected <robot>",
    ),
    "urdf with two roots": (
        lambda tmp: {
            "urdf": bad_arm(tmp, small_arm().replace("</robot>", '<link name="x"/></robot>'))
        },
        r"robot\.urdf",
        r"one root link.*\['root', 'x'\]",
    ),
    "arm already compliant": (
        lambda tmp: {"urdf": bad_arm(tmp, small_arm(compliance='<compliance stiffness="1"/>'))},
        r"robot\.urdf",
        r"already has compliant joints \['j1'\].*robot\.base\.joints",
    ),
    "arm joint limits lower above upper": (
        lambda tmp: {
            "urdf": bad_arm(
                tmp, small_arm().replace('lower="-3" upper="3"', 'lower="3" upper="-3"', 1)
            )
        },
        r"robot\.urdf",
        r"arm\.urdf: joint 'j1': <limit> lower 3 > upper -3; expected lower <= upper",
    ),
    "arm joint without velocity limit": (
        lambda tmp: {"urdf": bad_arm(tmp, small_arm().replace(' velocity="6"', "", 1))},
        r"robot\.urdf",
        r"arm\.urdf: joint 'j1': <limit> without velocity",
    ),
    "arm joint to a link that does not exist": (
        lambda tmp: {
            "urdf": bad_arm(tmp, small_arm().replace('child link="l2"', 'child link="l9"'))
        },
        r"robot\.urdf",
        r"arm\.urdf: joint 'j2': child link 'l9' does not exist",
    ),
    "arm link defined twice": (
        lambda tmp: {
            "urdf": bad_arm(tmp, small_arm().replace('<link name="l2">', '<link name="l1">'))
        },
        r"robot\.urdf",
        r"arm\.urdf: link 'l1' is defined twice",
    ),
    "arm link that is not a body": (
        lambda tmp: {"urdf": bad_arm(tmp, small_arm().replace('ixx="1e-6"', 'ixx="1e-3"', 1))},
        r"robot\.urdf",
        r"arm\.urdf: link 'l1': <inertial>: the principal moments .* triangle inequality",
    ),
    "task frame does not exist": (
        lambda tmp: {"task__frame": "gripper"},
        r"robot\.task\.frame",
        "task frame 'gripper' does not exist",
    ),
    "unknown axis": (
        lambda tmp: {"mount__axes": ["x", "w"]},
        r"robot\.mount\.axes",
        "unknown axis 'w'",
    ),
    "repeated axis": (lambda tmp: {"mount__axes": ["x", "x"]}, r"robot\.mount\.axes", "repeated"),
    "negative stiffness": (
        lambda tmp: {"mount__stiffness": [200.0, -1.0]},
        r"robot\.mount\.stiffness",
        "negative",
    ),
    "non-symmetric stiffness": (
        lambda tmp: {"mount__stiffness": [[200.0, 1.0], [0.0, 300.0]]},
        r"robot\.mount\.stiffness",
        "symmetric",
    ),
    "stiffness of the wrong size": (
        lambda tmp: {"mount__stiffness": [1.0, 2.0, 3.0]},
        r"robot\.mount\.stiffness",
        "expected 2 diagonal values",
    ),
    "negative damping": (
        lambda tmp: {"mount__damping": -0.1},
        r"robot\.mount\.damping",
        "negative",
    ),
    "zero mass": (lambda tmp: {"mount__mass": 0.0}, r"robot\.mount\.mass", "positive mass"),
    "bad inertia": (
        lambda tmp: {"mount__inertia": [1e-3, -1e-3, 1e-3]},
        r"robot\.mount\.inertia",
        "negative",
    ),
    "inertia no body has": (
        lambda tmp: {"mount__inertia": [1e-3, 1e-3, 5e-3]},
        r"robot\.mount\.inertia",
        "triangle inequality",
    ),
    "bad pose": (
        lambda tmp: {"mount__pose": {"xyz": [0.0, 0.0]}},
        r"robot\.mount\.pose\.xyz",
        "3 finite numbers",
    ),
    "bad max_deflection": (
        lambda tmp: {"mount__max_deflection": [0.1, 0.0]},
        r"robot\.mount\.max_deflection",
        "positive",
    ),
    "bad plate": (
        lambda tmp: {"mount__plate": [0.3, 0.3, 0.0]},
        r"robot\.mount\.plate",
        "3 positive sizes",
    ),
    "missing stiffness": (
        lambda tmp: {"mount__stiffness": None},
        r"robot\.mount\.stiffness",
        "missing",
    ),
    "base and mount": (
        lambda tmp: {"base": {"joints": ["base_x"]}},
        r"robot\.base",
        "not used with robot.mount.*base_x, base_y",
    ),
    "no base at all": (
        lambda tmp: {"mount": None},
        r"robot\.base\.joints",
        "missing.*robot.mount",
    ),
}


def test_arm_joint_without_speed_limit_warns_naming_the_arm(tmp_path):
    """velocity="0" is no limit: the warning names the arm's file, the composed one beside it."""
    arm = bad_arm(tmp_path, small_arm().replace('velocity="6"', 'velocity="0"', 1))
    with pytest.warns(UserWarning) as caught:
        robot = mount(arm, Mount(("x",), stiffness=100.0, mass=1.0), Task("l2", ("x", "rz")))
    expect = re.escape(f"{arm} (mounted as {robot.source}): joint 'j1': velocity limit 0")
    assert any(re.match(expect, str(w.message)) for w in caught), [str(w.message) for w in caught]
    np.testing.assert_array_equal(robot.dq_max, [0.0, 6.0])


@pytest.mark.parametrize("changes,key,expect", BAD.values(), ids=BAD.keys())
def test_bad_mount_names_file_key_and_expectation(tmp_path, changes, key, expect):
    path = tmp_path / "recipe.yaml"
    path.write_text(recipe_text(**changes(tmp_path)))
    with pytest.raises(RecipeError) as info:
        build_experiment(load_recipe(path))
    msg = str(info.value)
    assert msg.startswith(f"{path}: "), msg
    assert re.fullmatch(key, info.value.key), msg
    assert re.search(expect, msg), msg


def test_base_joint_that_is_not_prismatic_or_revolute(tmp_path):
    """Without mount, robot.base.joints must name 1-DoF prismatic or revolute joints."""
    data = yaml.safe_load((ROOT / "recipes" / "trep_r_pinv_sc.yaml").read_text())
    data["robot"]["urdf"] = str(TREP_R_URDF)
    data["robot"]["base"]["joints"] = ["motor2_mount"]
    data["robot"]["base"]["stiffness"] = 100.0
    with pytest.raises(
        RecipeError,
        match=r"robot\.base\.joints: .*base joint 'motor2_mount' is a fixed joint; expected a prismatic or revolute",
    ):
        build(tmp_path, yaml.safe_dump(data))
    data["robot"]["base"]["joints"] = ["base_y"]
    with pytest.raises(
        RecipeError, match=r"robot\.base\.joints: .*base joint 'base_y' does not exist"
    ):
        build(tmp_path, yaml.safe_dump(data))


def test_mount_errors_from_python():
    with pytest.raises(MountError, match=r"axes: unknown axis 'yaw'") as info:
        Mount(("yaw",), 1.0, mass=1.0)
    assert info.value.key == "axes" and isinstance(info.value, ModelError)
    with pytest.raises(MountError, match=r"axes: expected 1 to 6"):
        Mount((), 1.0, mass=1.0)
    with pytest.raises(MountError, match=r"stiffness: expected a symmetric matrix"):
        Mount(("x", "y"), [[1.0, 2.0], [0.0, 1.0]], mass=1.0)
    with pytest.raises(MountError, match=r"URDF file not found"):
        compose("/nonexistent/arm.urdf", Mount(("x",), 1.0, mass=1.0))


def test_plate_is_a_visual_box_under_the_base_frame():
    """The plate is drawn only: the same model with and without it."""
    with_plate = compose(ARM_4R, Mount(("x", "y"), 200.0, mass=0.5, plate=[0.3, 0.2, 0.02]))
    without = compose(ARM_4R, Mount(("x", "y"), 200.0, mass=0.5))
    base = with_plate.urdf.link_map["base"]
    assert len(base.visuals) == 1 and base.collisions == []
    np.testing.assert_array_equal(base.visuals[0].geometry.box.size, [0.3, 0.2, 0.02])
    np.testing.assert_allclose(base.visuals[0].origin[:3, 3], [0.0, 0.0, -0.01])
    a = pin.buildModelFromXML(with_plate.xml)
    b = pin.buildModelFromXML(without.xml)
    q = pin.randomConfiguration(a)
    np.testing.assert_array_equal(pin.crba(a, a.createData(), q), pin.crba(b, b.createData(), q))


def test_missing_meshes_warn_and_are_left_out(tmp_path):
    import trimesh

    trimesh.creation.box((0.02, 0.02, 0.02)).export(tmp_path / "found.stl")
    visual = (
        '<visual><geometry><mesh filename="found.stl"/></geometry></visual>'
        '<visual><geometry><mesh filename="package://nowhere/meshes/lost.stl"/></geometry></visual>'
        '<collision><geometry><mesh filename="lost_too.stl"/></geometry></collision>'
    )
    arm = Path(bad_arm(tmp_path, small_arm(visual=visual)))
    assert missing_meshes(arm) == ["lost_too.stl", "package://nowhere/meshes/lost.stl"]
    base = Mount(("x",), 100.0, mass=0.5)
    with pytest.warns(UserWarning, match=r"mesh files not found.*lost_too\.stl.*lost\.stl"):
        robot = mount(arm, base, Task("l2", ("x", "rz")), directory=tmp_path / "out")
    assert robot.n == 2
    meshes = [m.get("filename") for m in ET.parse(robot.source).getroot().iter("mesh")]
    assert meshes == [str((tmp_path / "found.stl").resolve())]  # absolute: the file moved
    assert yourdfpy.URDF.load(robot.source).validate()
    # a URDF used as it is (no mount) warns too, and still loads
    with_base = ET.parse(robot.source).getroot()
    with_base.find("link").append(ET.fromstring(visual.split("</visual>")[1] + "</visual>"))
    given = tmp_path / "given.urdf"
    given.write_text(ET.tostring(with_base, encoding="unicode"))
    with pytest.warns(UserWarning, match=r"given\.urdf: mesh files not found.*lost\.stl"):
        Robot.from_urdf(given, ["base_x"], Task("l2", ("x", "rz")))


def test_arm_names_that_the_mount_uses_are_renamed(tmp_path):
    arm = Path(bad_arm(tmp_path, small_arm(root="world", joint="base_x").replace('"l1"', '"base"')))
    base = Mount(("x",), 100.0, mass=0.5)
    with pytest.warns(UserWarning, match=r"renamed.*'base' -> 'arm_base'.*'world' -> 'arm_world'"):
        comp = compose(arm, base)
    assert comp.renamed == {"base": "arm_base", "base_x": "arm_base_x", "world": "arm_world"}
    with pytest.warns(UserWarning, match="renamed"):
        robot = mount(arm, base, Task("l2", ("x", "rz")))
    assert robot.base_joints == ("base_x",)
    assert robot.arm_joints == ("arm_base_x", "j2")
    urdf = yourdfpy.URDF.load(robot.source, load_meshes=False)
    assert urdf.base_link == "world"
    joints = {j.name: (j.parent, j.child) for j in urdf.robot.joints}
    assert joints["base_mount"] == ("base", "arm_world")
    assert joints["arm_base_x"] == ("arm_world", "arm_base")


# ------------------------------------------------------------------ recipes
def test_recipe_schema_knows_the_mount_keys():
    assert schema_entry("robot.mount.stiffness")[0] == (int, float, list)
    assert schema_entry("robot.mount.pose.xyz")[0] is list
    recipe = load_recipe(RECIPE_4R)
    assert recipe.data["robot"]["mount"]["axes"] == ["x", "y"]
    stiffer = recipe.with_overrides({"robot.mount.stiffness.1": 400.0})
    np.testing.assert_allclose(build_experiment(stiffer).robot.K_b, np.diag([200.0, 400.0]))
    # a recipe without mount keeps robot.mount None and needs base.joints (today's form)
    trep_r = load_recipe(ROOT / "recipes" / "trep_r_pinv_sc.yaml")
    assert trep_r.data["robot"]["mount"] is None


def test_4r_recipe_builds_the_mounted_arm():
    exp = build_experiment(load_recipe(RECIPE_4R))
    robot = exp.robot
    assert (robot.n, robot.m, robot.k) == (4, 2, 2)
    assert robot.base_joints == ("base_x", "base_y")
    assert Path(robot.source).name.startswith("planar_4r_mounted-")
    kin = robot.kinematics(exp.xi_eq, exp.q0)
    assert kin.J_vs.shape == (4, 4) and np.isfinite(kin.det_Jvs) and kin.det_Jvs != 0.0
    assert robot.total_mass == pytest.approx(1.34)
    # the path passes near full reach (0.36 m): a kinematic singularity
    reach = max(np.linalg.norm(exp.path.sample(t)[0]) for t in np.linspace(0.0, 6.0, 601))
    assert 0.35 < reach < 0.36


def test_4r_pinv_sc_suppresses_vibration_that_pinv_does_not():
    recipe = load_recipe(RECIPE_4R)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no mesh, rename or partial-suppression warnings
        sc = simulate(build_experiment(recipe))
    plain = simulate(
        build_experiment(recipe.with_overrides({"resolver.name": "pinv", "resolver.params": None}))
    )
    s_sc, s_plain = summarize(sc), summarize(plain)
    assert sc.completed
    assert s_sc.max_abs_xi < 3e-3 and s_sc.rms_xi_last_2s < 5e-4  # [m]
    assert s_sc.max_e_track < 3e-3 and s_sc.max_abs_dq_cmd < 6.0
    # pinv alone: the vibration grows until the base leaves its range (0.1 m)
    assert plain.diverged or s_plain.rms_xi_last_2s > 20 * s_sc.rms_xi_last_2s
    assert s_plain.max_abs_xi > 20 * s_sc.max_abs_xi


def test_recipe_text_with_mount_parses():
    recipe = parse_recipe(recipe_text(), "<string>")
    assert recipe.data["robot"]["base"]["joints"] is None
    assert recipe.data["robot"]["mount"]["pose"] == {"xyz": [0.0] * 3, "rpy": [0.0] * 3}


# ------------------------------------------------------- real arms that used to crash
ERD = "package://example-robot-data/robots/"
SMALL_BASE = Mount(("x",), stiffness=2e4, damping=10.0, mass=5.0, inertia=0.05)


def test_mount_takes_a_package_uri_as_text_or_path():
    from conftest import PANDA_URI, robot_data_file

    file = robot_data_file(PANDA_URI)
    task, locks = Task("panda_hand_tcp", ("x", "y", "z")), {"panda_finger_joint1": 0.02}
    for given in (PANDA_URI, Path(PANDA_URI)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            robot = mount(given, SMALL_BASE, task, locked_joints=locks)
        assert robot.n == 7 and f"the arm of {file}" in Path(robot.source).read_text()
    with pytest.raises(MountError, match=r"package 'no-such-package' not found") as info:
        mount("package://no-such-package/arm.urdf", SMALL_BASE, task)
    assert info.value.key == "urdf"


@pytest.mark.parametrize(
    "file,task,locks,arm",
    [
        # a task frame that is a link and a fixed joint
        ("z1_description/urdf/z1.urdf", "gripperStator", {}, 7),
        # a locked joint ('gripper') named like its parent link
        ("so_arm_description/urdf/so100.urdf", "gripper", {"gripper": 0.0}, 5),
        # fixed joints with a <mimic> of the locked gripper joint
        (
            "talos_data/robots/talos_left_arm.urdf",
            "arm_left_7_link",
            {"gripper_left_joint": 0.0},
            6,
        ),
    ],
    ids=["z1", "so100", "talos"],
)
def test_real_arms_that_used_to_crash(file, task, locks, arm):
    from conftest import robot_data_file

    path = robot_data_file(ERD + file)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = mount(path, SMALL_BASE, Task(task, ("x", "y", "z")), locked_joints=locks)
    assert robot.n == arm and robot.model.frames[robot.frame_id].name == task
    assert robot.model.frames[robot.frame_id].type == pin.FrameType.BODY
    assert set(locks) <= set(robot.locked_joints)
    # the tip is the link: where Pinocchio puts that body
    q = random_arm_q(robot, np.random.default_rng(1))
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, robot.full_q([0.0], q))
    fid = next(
        i for i, f in enumerate(model.frames) if f.name == task and f.type == pin.FrameType.BODY
    )
    np.testing.assert_allclose(robot.tip_position([0.0], q), data.oMf[fid].translation[:3])


# ---------------------------------------- the base's inertia from the mount parameters
def skew(c) -> np.ndarray:
    return np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])


def base_spatial_inertia(m: float, c, I_c) -> np.ndarray:
    r"""The 6x6 spatial inertia about the base frame's origin, in (v, ω) order, of a body of
    mass ``m``, centre of mass ``c`` and inertia ``I_c`` about it, written from the mount's
    parameters: :math:`\begin{bmatrix} m E & -m[c]_\times \\ m[c]_\times &
    I_c - m[c]_\times^2 \end{bmatrix}`."""
    cx = skew(np.asarray(c, float))
    return np.block([[m * np.eye(3), -m * cx], [m * cx, np.asarray(I_c, float) - m * cx @ cx]])


def arm_spatial_inertia(q: np.ndarray) -> np.ndarray:
    """The arm's spatial inertia about its root frame, from the arm's URDF alone (Pinocchio
    on the file, not on the composed model)."""
    model = pin.buildModelFromUrdf(str(ARM_4R))
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    total = pin.Inertia.Zero()
    for i in range(model.njoints):
        total += data.oMi[i].act(model.inertias[i])
    return total.matrix()


@pytest.mark.parametrize("q_deg", [[0.0, 0.0, 0.0, 0.0], [117.0, -40.0, -35.0, -25.0]])
def test_base_inertia_is_placed_as_the_mount_parameters_say(q_deg):
    """H_b of a six-axis base at ξ = 0 is the base's spatial inertia (mass, centre of mass,
    rotational inertia with off-diagonal terms, as given) plus the arm's: a centre of mass at
    -com, inertia axes swapped or transposed, or a wrong parallel-axis term each show."""
    m, c = 0.7, np.array([0.03, -0.02, 0.05])
    I_c = np.array([[2e-3, 3e-4, -2e-4], [3e-4, 3e-3, 1e-4], [-2e-4, 1e-4, 4e-3]])
    axes = ("x", "y", "z", "rx", "ry", "rz")
    robot = arm_4r(axes, mass=m, com=c.tolist(), inertia=I_c.tolist(),
                   stiffness=[200.0] * 6, damping=[0.0] * 6)  # fmt: skip
    q = np.radians(q_deg)
    H_b = robot.kinematics(np.zeros(6), q).H_b
    expected = base_spatial_inertia(m, c, I_c) + arm_spatial_inertia(q)
    np.testing.assert_allclose(H_b, expected, rtol=1e-12, atol=1e-15)
    # what the base alone contributes is not symmetric in c: the coupling terms see its sign
    assert np.abs(base_spatial_inertia(m, c, I_c) - base_spatial_inertia(m, -c, I_c)).max() > 0.04


def test_a_tilting_base_sags_as_its_centre_of_mass_says():
    """A base tilting about y, its centre of mass ahead of the axis and above it, with the
    arm's own weight: the static equilibrium from a closed form written from the parameters
    (small angles: K ξ = -Σ m g x_c, about the tilt axis)."""
    m, c = 2.0, np.array([0.05, 0.0, 0.1])
    q = np.radians([117.0, -40.0, -35.0, -25.0])
    robot = arm_4r(("ry",), mass=m, com=c.tolist(), inertia=[1e-3] * 3,
                   stiffness=[2000.0], damping=[0.0])  # fmt: skip
    if not robot.model.gravity.linear[2] < 0:
        pytest.skip("gravity is along -z in the mounted model")
    g = 9.81
    # the arm's centre of mass from its own URDF, in the base frame (pose zero)
    arm = pin.buildModelFromUrdf(str(ARM_4R))
    data = arm.createData()
    pin.centerOfMass(arm, data, q)
    m_arm = sum(i.mass for i in arm.inertias)
    # gravity's torque about +y of a mass at x: rotating about +y by θ lowers +x points:
    # τ_y = m g x; the spring balances it: k θ = m g x (first order)
    moment = g * (m * c[0] + m_arm * data.com[0][0])
    xi = static_equilibrium(robot, q).xi[0]
    assert xi == pytest.approx(moment / 2000.0, rel=0.05)
    assert abs(xi) > 2e-4


# ----------------------------------------------------------------- Mount's values
def test_mount_defaults_are_the_readme_s():
    """damping 0, inertia 0, com and pose at the origin, max_deflection 0.1 m / 0.5 rad."""
    m = Mount(("x", "rz"), 1.0, mass=1.0)
    np.testing.assert_array_equal(m.damping, np.zeros((2, 2)))
    np.testing.assert_array_equal(m.inertia, np.zeros((3, 3)))
    for v in (m.com, m.xyz, m.rpy):
        np.testing.assert_array_equal(v, np.zeros(3))
    np.testing.assert_array_equal(m.max_deflection, [0.1, 0.5])
    assert m.plate is None
    same = Mount(("x", "rz"), 1.0, mass=1.0, com=None, xyz=None, rpy=None)
    np.testing.assert_array_equal(same.com, np.zeros(3))


def test_recipe_mount_without_damping_or_inertia_takes_zero(tmp_path):
    exp, _ = build(tmp_path, recipe_text(mount__damping=None, mount__inertia=None))
    np.testing.assert_array_equal(exp.robot.D_b, np.zeros((2, 2)))


@pytest.mark.parametrize(
    "value", ["abc", {}, [0.1, "a", 0.2], [0.0, np.nan, 0.0], [0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]
)
def test_mount_vectors_that_are_not_three_numbers_are_refused(value):
    with pytest.raises(MountError, match=r"com: expected 3 finite numbers") as info:
        Mount(("x",), 1.0, mass=1.0, com=value)
    assert info.value.key == "com"


@pytest.mark.parametrize(
    ("given", "expect"), [(0.2, [0.2, 0.2]), ([0.05, 0.3], [0.05, 0.3]), ((1e-6, 3.0), [1e-6, 3.0])]
)
def test_mount_max_deflection_as_given(given, expect):
    m = Mount(("x", "rz"), 1.0, mass=1.0, max_deflection=given)
    np.testing.assert_array_equal(m.max_deflection, expect)


@pytest.mark.parametrize("given", [-0.1, [0.1, -0.2], [0.1, np.inf], "abc", {}, [0.1, 0.2, 0.3]])
def test_mount_max_deflection_refused(given):
    with (
        warnings.catch_warnings(),
        pytest.raises(MountError, match="max_deflection: expected a positive limit") as info,
    ):
        warnings.simplefilter("error")  # refused, not a NumPy warning on the way
        Mount(("x", "rz"), 1.0, mass=1.0, max_deflection=given)
    assert info.value.key == "max_deflection"


def test_mount_is_hashable_and_equal_to_itself_only():
    """A mount compares by identity (its fields are arrays): usable as a key."""
    a, b = Mount(("x",), 1.0, mass=1.0), Mount(("x",), 1.0, mass=1.0)
    assert {a: 1}[a] == 1 and a == a and a != b


def test_mount_repr_shows_its_values():
    m = Mount(("x",), 2.0, mass=1.5, com=[0.1234567890123, 0.0, 0.0])  # shown to 12 places
    assert repr(m) == (
        "Mount(axes=['x'], stiffness=[[2.0]], damping=[[0.0]], mass=1.5, "
        "inertia=[[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], "
        "com=[0.123456789012, 0.0, 0.0], xyz=[0.0, 0.0, 0.0], rpy=[0.0, 0.0, 0.0], "
        "max_deflection=[0.1])"
    )
    plated = Mount(("x",), 2.0, mass=1.5, plate=[0.3, 0.3, 0.02])
    assert repr(plated).endswith("max_deflection=[0.1], plate=[0.3, 0.3, 0.02])")


def test_mount_from_a_recipe_section_with_only_what_it_needs():
    from trep_pin.mount import from_recipe_section

    m = from_recipe_section({"axes": ["x", "rz"], "stiffness": 1.0, "mass": 2.0})
    np.testing.assert_array_equal(m.damping, np.zeros((2, 2)))
    np.testing.assert_array_equal(m.inertia, np.zeros((3, 3)))
    assert m.k == 2 and m.mass == 2.0 and m.plate is None


@pytest.mark.parametrize(
    ("changes", "key", "words"),
    [
        ({"mass": -1.0}, "mass", "expected a positive mass"),
        ({"mass": "heavy"}, "mass", "expected a number"),
        ({"mass": None}, "mass", "expected a number"),
        ({"plate": [0.3, -0.3, 0.02]}, "plate", "expected 3 positive sizes"),
    ],
)
def test_mount_values_refused_by_key(changes, key, words):
    with pytest.raises(MountError, match=f"{key}: {words}") as info:
        Mount(("x",), 1.0, **{"mass": 1.0, **changes})
    assert info.value.key == key


def test_mount_is_frozen():
    import dataclasses

    m = Mount(("x",), 1.0, mass=1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.mass = 2.0


def test_a_mounted_arm_that_fails_to_load_is_named_first(tmp_path):
    base = Mount(("x",), 200.0, mass=0.5)
    with pytest.raises(ModelError) as info:
        mount(ARM_4R, base, Task("no_such_frame", ("x", "y")), directory=tmp_path)
    assert str(info.value).startswith(f"{ARM_4R} (mounted as {tmp_path}"), str(info.value)
