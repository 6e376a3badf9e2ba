"""A URDF checked before Pinocchio reads it: tree, limits, bodies, the parser's own words.

Each case is TREP-R's URDF with one edit; the error names the file, the joint
or link and what was expected, and nothing reaches the terminal from the C++
parser (file descriptor 2).
"""

from __future__ import annotations

import os
import re
import warnings

import numpy as np
import pytest
from conftest import TREP_R_URDF, make_trep_r

from trep_pin import build_experiment, load_recipe
from trep_pin.exceptions import ModelError, RecipeError
from trep_pin.limits import JointLimits
from trep_pin.native_stderr import captured_stderr, parser_messages
from trep_pin.robot import Robot
from trep_pin.task import Task
from trep_pin.urdf_checks import TRIANGLE_TOLERANCE, inertia_problem

JOINT2_LIMIT = '<limit lower="-2.618" upper="2.618" effort="2.0" velocity="6.0"/>'
LINK2_INERTIA = 'ixx="1e-7" ixy="0" ixz="0" iyy="2.083e-5" iyz="0" izz="2.083e-5"'


def edited(tmp_path, old: str, new: str, count: int = 1):
    text = TREP_R_URDF.read_text()
    assert old in text
    path = tmp_path / "trep_r.urdf"
    path.write_text(text.replace(old, new, count))
    return path


def load(path, **kwargs) -> Robot:
    return Robot.from_urdf(path, ["base_x"], Task("tip"), **kwargs)


BAD = {  # (old text, new text, what the message says after "<file>: ")
    "lower above upper": (
        JOINT2_LIMIT,
        JOINT2_LIMIT.replace('lower="-2.618" upper="2.618"', 'lower="2.618" upper="-2.618"'),
        "joint 'joint2': <limit> lower 2.618 > upper -2.618; expected lower <= upper",
    ),
    "revolute joint without limit": (
        JOINT2_LIMIT,
        "",
        "joint 'joint2': a revolute joint without <limit>; expected <limit",
    ),
    "limit without velocity": (
        JOINT2_LIMIT,
        JOINT2_LIMIT.replace(' velocity="6.0"', ""),
        "joint 'joint2': <limit> without velocity",
    ),
    "limit without effort": (
        JOINT2_LIMIT,
        JOINT2_LIMIT.replace(' effort="2.0"', ""),
        "joint 'joint2': <limit> without effort",
    ),
    "negative velocity": (
        JOINT2_LIMIT,
        JOINT2_LIMIT.replace('velocity="6.0"', 'velocity="-6"'),
        r"joint 'joint2': <limit> velocity -6; expected a number >= 0 \(0: no limit\)",
    ),
    "limit not a number": (
        JOINT2_LIMIT,
        JOINT2_LIMIT.replace('upper="2.618"', 'upper="lots"'),
        "joint 'joint2': <limit> upper 'lots'; expected a number",
    ),
    "parent link missing": (
        '<parent link="link1"/>\n    <child link="link2"/>',
        '<parent link="link9"/>\n    <child link="link2"/>',
        "joint 'joint2': parent link 'link9' does not exist",
    ),
    "child link missing": (
        '<child link="link2"/>',
        '<child link="link9"/>',
        "joint 'joint2': child link 'link9' does not exist",
    ),
    "link twice": ('<link name="link2">', '<link name="link1">', "link 'link1' is defined twice"),
    "joint twice": (
        '<joint name="joint2" type="revolute">',
        '<joint name="joint1" type="revolute">',
        "joint 'joint1' is defined twice",
    ),
    "unknown joint type": (
        '<joint name="joint2" type="revolute">',
        '<joint name="joint2" type="hinge">',
        "joint 'joint2': type 'hinge'; expected one of",
    ),
    "link with two parents": (
        '<child link="link2"/>',
        '<child link="link1"/>',
        "joint 'joint2': link 'link1' is already the child of joint 'joint1'",
    ),
    # the parser took a link its own parent as a second root (the error blamed the task
    # frame), and dropped a detached cycle of links with their masses, silently
    "link its own parent": (
        '<parent link="link2"/>\n    <child link="link3"/>',
        '<parent link="link3"/>\n    <child link="link3"/>',
        "joint 'joint3': link 'link3' is both its parent and its child; expected a tree",
    ),
    "detached cycle": (
        "</robot>",
        '<link name="la"><inertial><mass value="1"/><inertia ixx="1e-3" ixy="0" ixz="0" '
        'iyy="1e-3" iyz="0" izz="1e-3"/></inertial></link><link name="lb"/>'
        '<joint name="ja" type="fixed"><parent link="la"/><child link="lb"/></joint>'
        '<joint name="jb" type="fixed"><parent link="lb"/><child link="la"/></joint></robot>',
        r"joints \['ja', 'jb'\] close a loop through links \['lb', 'la'\]; expected a tree",
    ),
    "axis of no direction": (
        '<axis xyz="0 0 1"/>\n    <limit lower="-2.618"',
        '<axis xyz="0 0 0"/>\n    <limit lower="-2.618"',
        r"joint 'joint2': <axis xyz='0 0 0'> has no direction; expected a nonzero axis",
    ),
    "axis not three numbers": (
        '<axis xyz="0 0 1"/>\n    <limit lower="-2.618"',
        '<axis xyz="0 0 a"/>\n    <limit lower="-2.618"',
        r"joint 'joint2': <axis xyz='0 0 a'>; expected three numbers",
    ),
    "inertia no body has": (
        LINK2_INERTIA,
        'ixx="1e-3" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"',
        r"link 'link1': <inertial>: the principal moments \[1e-06, 1e-06, 0.001\] kg m\^2 "
        "break the triangle inequality",
    ),
}


@pytest.mark.parametrize("old,new,expect", BAD.values(), ids=BAD.keys())
def test_bad_urdf_names_file_and_joint_or_link(tmp_path, capfd, old, new, expect):
    path = edited(tmp_path, old, new)
    with pytest.raises(ModelError) as info:
        load(path)
    assert re.match(re.escape(f"{path}: ") + expect, str(info.value)), str(info.value)
    assert info.value.field == "urdf"
    assert capfd.readouterr().err == ""  # no line of the C++ parser on the terminal


def test_what_only_the_parser_refuses_is_in_the_error_not_on_the_terminal(tmp_path, capfd):
    path = edited(
        tmp_path,
        '<child link="base_tip"/>\n    <origin xyz="0 0 0"',
        '<child link="base_tip"/>\n    <origin xyz="0 0 a"',
    )
    with pytest.raises(ModelError) as info:
        load(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: Pinocchio cannot build a model: the URDF parser says: "), msg
    assert "Malformed parent origin element for joint [base_x]" in msg
    assert "at line" not in msg  # the parser's own source lines are left out
    assert capfd.readouterr().err == ""


def test_recipe_names_the_urdf_and_the_joint(tmp_path):
    """`trep-pin check` of a recipe whose URDF has joint limits lower > upper: the key is
    robot.urdf, and the message names the URDF and the joint (not a key `lower`)."""
    urdf = edited(tmp_path, JOINT2_LIMIT, JOINT2_LIMIT.replace('lower="-2.618"', 'lower="2.7"'))
    recipe = (TREP_R_URDF.parents[1] / "recipes" / "trep_r_pinv_sc.yaml").read_text()
    path = tmp_path / "recipe.yaml"
    path.write_text(recipe.replace("../robots/trep_r.urdf", urdf.name))
    with pytest.raises(RecipeError) as info:
        build_experiment(load_recipe(path))
    assert info.value.key == "robot.urdf"
    assert f"{urdf}: joint 'joint2': <limit> lower 2.7 > upper 2.618" in str(info.value)


def test_zero_velocity_or_effort_is_no_limit_with_one_warning(tmp_path):
    path = edited(tmp_path, 'effort="2.0" velocity="6.0"', 'effort="0" velocity="0"', count=2)
    with pytest.warns(UserWarning) as caught:
        robot = load(path)
    messages = [str(w.message) for w in caught]
    assert f"{path}: joints 'joint1', 'joint2': velocity limit 0 taken as no limit" in messages
    assert f"{path}: joints 'joint1', 'joint2': effort limit 0 taken as no limit" in messages
    assert len(messages) == 2
    np.testing.assert_array_equal(robot.dq_max, [0.0, 0.0, 6.0])
    np.testing.assert_array_equal(JointLimits.from_robot(robot).velocity, [np.inf, np.inf, 6.0])


def test_a_continuous_joint_without_limit_warns_that_it_has_none(tmp_path):
    """A continuous joint may leave out <limit> (legal URDF): no velocity or effort limit, as
    for a limit of 0, and one warning says so (it was silent)."""
    text = TREP_R_URDF.read_text()
    head, tail = text.split('<joint name="joint2" type="revolute">', 1)
    tail = tail.replace(JOINT2_LIMIT, "", 1)
    path = tmp_path / "trep_r.urdf"
    path.write_text(head + '<joint name="joint2" type="continuous">' + tail)
    with pytest.warns(UserWarning) as caught:
        robot = load(path)
    messages = [str(w.message) for w in caught]
    assert messages == [
        f"{path}: continuous joint 'joint2' without <limit>: no velocity or effort limit"
    ]
    assert robot.dq_max[1] == 0.0 and robot.tau_max[1] == 0.0 and robot.q_max[1] == np.inf


def test_no_warning_for_a_base_joint_without_effort():
    """TREP-R's base joint has effort="0": a base joint has no servo, nothing to warn about."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load(TREP_R_URDF)


def test_a_folder_is_not_a_urdf(tmp_path):
    with pytest.raises(
        ModelError, match=re.escape(f"{tmp_path} is a folder; expected a URDF file")
    ):
        load(tmp_path)


def test_inertia_problem():
    assert inertia_problem(np.diag([1e-7, 2.083e-5, 2.083e-5])) is None  # a thin rod
    assert inertia_problem(np.diag([1.0, 1.0, 2.0])) is None  # a flat disc: I1 + I2 = I3
    assert inertia_problem(np.diag([1.0, 1.0, 2.0 * (1.0 + 0.5 * TRIANGLE_TOLERANCE)])) is None
    assert "triangle" in inertia_problem(
        np.diag([1.0, 1.0, 2.0 * (1.0 + 2.0 * TRIANGLE_TOLERANCE)])
    )
    assert "positive semi-definite" in inertia_problem(np.diag([1.0, -1.0, 1.0]))
    R = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))[0]  # in any axes
    assert "triangle" in inertia_problem(R @ np.diag([1e-3, 1e-6, 1e-6]) @ R.T)


def test_captured_stderr(capfd):
    with captured_stderr() as out:
        os.write(2, b"Error:   it went wrong\n         at line 7 in /src/x.cpp\n")
    assert out.text.startswith("Error:   it went wrong")
    assert capfd.readouterr().err == ""
    assert parser_messages(out.text) == ["it went wrong"]
    os.write(2, b"after\n")  # the descriptor is back
    assert capfd.readouterr().err == "after\n"


def test_a_missing_temporary_folder_loads_the_urdf_uncaptured(tmp_path, monkeypatch):
    """No temporary file to capture into (``TMPDIR`` gone): the block runs, nothing is
    captured, and a URDF still loads."""
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "gone"))
    with captured_stderr() as out:
        pass
    assert out.text == ""
    assert make_trep_r().n == 3


def test_a_joint_with_two_compliance_elements_is_refused(tmp_path):
    """The first was used and the second ignored, silently (a recipe's key given twice is
    refused too)."""
    text = TREP_R_URDF.read_text()
    old = '<compliance stiffness="191.0"'
    assert old in text
    path = tmp_path / "twice.urdf"
    path.write_text(text.replace(old, '<compliance stiffness="5.0"/>' + old, 1))
    with pytest.raises(
        ModelError, match=r"joint 'base_x' has 2 <compliance> elements; expected one"
    ):
        load(path)


def test_a_compliant_joint_left_out_of_the_base_joints_is_refused(tmp_path):
    """A <compliance> on a joint the recipe does not name as a base joint made it an arm
    joint, servo-driven, its spring dropped, silently: refused at robot.base.joints, naming
    the URDF and the joint; holding it fixed (locked_joints) is what may be meant instead."""
    path = edited(
        tmp_path, JOINT2_LIMIT, JOINT2_LIMIT + '\n    <compliance stiffness="50" damping="0.1"/>'
    )
    with pytest.raises(ModelError) as info:
        load(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: joint ['joint2'] carries a <compliance> element"), msg
    assert "base.joints names ['base_x']" in msg and info.value.field == "base.joints"
    locked = load(path, locked_joints={"joint2": 0.0})  # held fixed: no servo, no spring
    assert locked.arm_joints == ("joint1", "joint3")
    recipe = (TREP_R_URDF.parents[1] / "recipes" / "trep_r_pinv_sc.yaml").read_text()
    yaml_path = tmp_path / "recipe.yaml"
    yaml_path.write_text(recipe.replace("../robots/trep_r.urdf", path.name))
    with pytest.raises(RecipeError) as info:
        build_experiment(load_recipe(yaml_path))
    assert info.value.key == "robot.base.joints" and str(yaml_path) in str(info.value)


MIMIC_FINGERS = """
  <joint name="g3" type="prismatic">
    <parent link="f2"/><child link="f3"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
    <mimic joint="g2" multiplier="2"/>
  </joint>
  <link name="f3"><inertial><mass value="0.01"/>
    <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>
  <joint name="g1" type="prismatic">
    <parent link="link3"/><child link="f1"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <link name="f1"><inertial><mass value="0.01"/>
    <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>
  <joint name="g2" type="prismatic">
    <parent link="f1"/><child link="f2"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
    <mimic joint="g1" multiplier="-1" offset="0.1"/>
  </joint>
  <link name="f2"><inertial><mass value="0.01"/>
    <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>
</robot>"""


def test_chains_of_mimic_joints_follow_their_leader_in_any_order(tmp_path):
    """g3 mimics g2 mimics g1, g3 first in the file: locking g1 was refused ('g3 mimics g2 ...
    lock both', g2 already following g1), and values of one's own were kept though they
    broke the mimic (g2 = 0.5 where g1 = 0.3 makes it -0.2)."""
    path = tmp_path / "fingers.urdf"
    path.write_text(TREP_R_URDF.read_text().replace("</robot>", MIMIC_FINGERS))
    robot = load(path, locked_joints={"g1": 0.3})
    assert robot.locked_joints == pytest.approx({"g1": 0.3, "g2": -0.2, "g3": -0.4})
    assert robot.arm_joints == ("joint1", "joint2", "joint3")
    same = load(path, locked_joints={"g1": 0.3, "g2": -0.2, "g3": -0.4})  # consistent: kept
    assert same.locked_joints == pytest.approx(robot.locked_joints)
    with pytest.raises(ModelError, match=r"g2 = 0.5 but it mimics 'g1' \(-1 x 0.3 \+ 0.1 = -0.2\)"):
        load(path, locked_joints={"g1": 0.3, "g2": 0.5, "g3": 0.9})
    with pytest.raises(ModelError, match=r"joint 'g3' mimics 'g2' mimics 'g1': 'g1' moves"):
        load(path, locked_joints={"g2": -0.2, "g3": -0.4})  # their leader is left free


def test_an_arm_joint_with_an_empty_range_warns_that_it_cannot_move(tmp_path):
    """lower = upper: an arm joint that cannot move, loaded without a word (its run said so
    only after, by joint_limit and command_saturated warnings); unless joint_limits gives
    it a range."""
    path = edited(tmp_path, JOINT2_LIMIT, JOINT2_LIMIT.replace("-2.618", "0").replace("2.618", "0"))
    with pytest.warns(UserWarning) as caught:
        load(path)
    assert [str(w.message) for w in caught] == [
        f"{path}: joint 'joint2': an empty range (lower = upper): it cannot move; hold it "
        "fixed (locked_joints) or give it a range (joint_limits)"
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        robot = load(path, joint_limits={"joint2": (-1.0, 1.0)})
    assert (robot.q_min[1], robot.q_max[1]) == (-1.0, 1.0)


def test_a_compliance_on_a_fixed_joint_is_refused(tmp_path):
    """A fixed joint cannot deflect: its <compliance> was dropped without a word."""
    text = TREP_R_URDF.read_text()
    head, tail = text.split('<joint name="tip_mount" type="fixed">', 1)
    path = tmp_path / "fixed.urdf"
    path.write_text(
        head + '<joint name="tip_mount" type="fixed">\n    <compliance stiffness="5"/>' + tail
    )
    with pytest.raises(ModelError, match=r"joint 'tip_mount' carries a <compliance> element "
                       r"but does not move \(fixed\)"):  # fmt: skip
        load(path)
