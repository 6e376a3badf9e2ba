"""package:// URIs, locked joints and continuous joints: loading real arms."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import PANDA_URI, ROOT, robot_data_file

from trep_pin import packages
from trep_pin.composition import compose
from trep_pin.exceptions import ModelError, RecipeError
from trep_pin.mount import Mount, mount
from trep_pin.recipe import build_robot, parse_recipe
from trep_pin.robot import Robot
from trep_pin.task import Task

POSE = Task("panda_hand_tcp", ("x", "y", "z", "rx", "ry", "rz"))
X_BASE = Mount(axes=("x",), stiffness=2.0e4, damping=13.0, mass=5.0, inertia=0.05)


def test_package_uri_resolves_to_the_installed_file():
    path = robot_data_file(PANDA_URI)
    assert path.is_file() and path.name == "panda.urdf"
    assert path.parts[-4:] == ("robots", "panda_description", "urdf", "panda.urdf")
    assert packages.resolve(str(path)) == path  # a plain path passes through


def test_unknown_package_names_the_package_and_where_it_looked():
    with pytest.raises(ModelError, match=r"package 'no-such-pkg' not found.*looked in \["):
        packages.resolve("package://no-such-pkg/robot.urdf")


def test_missing_file_in_a_package(tmp_path, monkeypatch):
    (tmp_path / "mypkg").mkdir()
    monkeypatch.setenv("TREP_PIN_PACKAGE_PATH", str(tmp_path))
    with pytest.raises(ModelError, match=r"URDF not found: no file .*mypkg/urdf/arm.urdf"):
        packages.resolve("package://mypkg/urdf/arm.urdf", "URDF")
    (tmp_path / "mypkg" / "arm.urdf").write_text("<robot/>")
    assert packages.resolve("package://mypkg/arm.urdf") == tmp_path / "mypkg" / "arm.urdf"


def test_recipe_with_an_unknown_package_names_the_key(tmp_path):
    text = (ROOT / "recipes" / "trep_r_pinv.yaml").read_text()
    text = re.sub(r"urdf: .*", "urdf: package://no-such-pkg/arm.urdf", text, count=1)
    recipe = parse_recipe(text, str(tmp_path / "r.yaml"))
    with pytest.raises(RecipeError, match=r"r.yaml: robot.urdf: package://no-such-pkg/arm.urdf"):
        build_robot(recipe)


@pytest.fixture(scope="module")
def panda(tmp_path_factory):
    path = robot_data_file(PANDA_URI)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every mesh is found: no warning
        return mount(
            path,
            X_BASE,
            POSE,
            directory=tmp_path_factory.mktemp("mounted"),
            locked_joints={"panda_finger_joint1": 0.03},
        )


def test_panda_meshes_are_found_and_written_absolute():
    path = robot_data_file(PANDA_URI)
    comp = compose(path, X_BASE)
    assert comp.missing_meshes == ()
    meshes = re.findall(r'filename="([^"]+)"', comp.xml)
    assert len(meshes) >= 20
    for m in meshes:
        assert Path(m).is_absolute() and Path(m).is_file(), m


def test_locked_fingers_and_their_mimic(panda):
    assert panda.n == 7 and panda.m == 6 and panda.k == 1
    assert panda.arm_joints == tuple(f"panda_joint{i}" for i in range(1, 8))
    # panda_finger_joint2 mimics joint1 (multiplier 1): locked with it
    assert panda.locked_joints == {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.03}
    q = np.array([0.3, -0.3, 0.2, -2.2, 0.1, 1.9, 0.785])
    pin.framesForwardKinematics(panda.model, panda.data, panda.full_q(np.zeros(1), q))
    left = panda.data.oMf[panda.model.getFrameId("panda_leftfinger")]
    right = panda.data.oMf[panda.model.getFrameId("panda_rightfinger")]
    # the fingers open symmetrically, 0.03 m each, along the hand's y axis
    assert np.linalg.norm(left.translation - right.translation) == pytest.approx(0.06, abs=1e-12)
    # their mass stays on the arm: the same total as the unreduced model
    full = pin.buildModelFromUrdf(panda.source)
    assert panda.total_mass == pytest.approx(sum(i.mass for i in full.inertias), rel=1e-12)


def test_locked_joint_errors(tmp_path):
    path = robot_data_file(PANDA_URI)
    cases = [
        ({"panda_joint9": 0.0}, r"locked_joints: joint 'panda_joint9' does not exist"),
        ({"panda_finger_joint1": 0.2}, r"panda_finger_joint1 = 0.2 is outside its limits"),
        ({"panda_finger_joint1": "open"}, r"expected a number \[rad or m\], got 'open'"),
        ({"base_x": 0.0}, r"'base_x' is a base joint"),
        (
            {},
            r"'panda_finger_joint2' mimics 'panda_finger_joint1': 'panda_finger_joint1' moves.*lock 'panda_finger_joint1'",
        ),
    ]
    for locks, message in cases:
        with pytest.raises(ModelError, match=message):
            mount(path, X_BASE, POSE, directory=tmp_path, locked_joints=locks)


def test_recipe_locked_joints_key(tmp_path):
    text = (ROOT / "recipes" / "panda_pinv_sc.yaml").read_text()
    robot_data_file(PANDA_URI)
    bad = text.replace("panda_finger_joint1: 0.02", "panda_finger_jointX: 0.02")
    with pytest.raises(RecipeError, match=r"robot.locked_joints: .*'panda_finger_jointX'"):
        build_robot(parse_recipe(bad, str(ROOT / "recipes" / "x.yaml")))


def test_continuous_joint_is_a_revolute_without_limits(tmp_path):
    text = (ROOT / "robots" / "trep_r.urdf").read_text()
    continuous = text.replace('name="joint2" type="revolute"', 'name="joint2" type="continuous"')
    assert continuous != text
    path = tmp_path / "trep_r_continuous.urdf"
    path.write_text(continuous)
    task = Task("tip", ("x", "y"))
    a = Robot.from_urdf(ROOT / "robots" / "trep_r.urdf", ["base_x"], task)
    b = Robot.from_urdf(path, ["base_x"], task)
    assert b.model.nq == a.model.nq == 4  # one coordinate, not (cos, sin)
    j = b.arm_joints.index("joint2")
    assert b.q_min[j] == -np.inf and b.q_max[j] == np.inf
    q = np.array([2.4, -4.0, -1.0])  # joint2 beyond TREP-R's limits: no limit now
    ka, kb = a.kinematics(np.zeros(1), q), b.kinematics(np.zeros(1), q)
    np.testing.assert_allclose(kb.p, ka.p, atol=1e-15)
    np.testing.assert_allclose(kb.J, ka.J, atol=1e-15)
    np.testing.assert_allclose(kb.H_bm, ka.H_bm, atol=1e-15)
