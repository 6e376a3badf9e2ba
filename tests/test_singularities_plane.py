"""Plane maps of spatial tasks against closed forms and independent computations.

The closed-form arm: a turret (yaw about z) carrying a shoulder and an elbow
(pitch about y, links L1 and L2) and a roll joint about the forearm, whose
axis passes through the tip; on a base that deflects along x.  With the
position task [x, y, z] the roll column of J is zero, so the minimum-norm
IK never turns the roll joint and the other three have the elbow's closed
form: the reach is the shell |L1 - L2| <= d <= L1 + L2 around the shoulder
and det(J Jᵀ) = (L1 L2 sin θ_elbow r)², r the tip's distance from the z axis.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess

import numpy as np
import pytest
from conftest import PANDA_URI, TREP_R_URDF, rerun_cli, robot_data_file

from trep_pin.exceptions import TrepPinError
from trep_pin.recipe import build_experiment, load_recipe
from trep_pin.robot import Robot
from trep_pin.rollout import rollout
from trep_pin.singularities import (
    DampedIK,
    MapPlane,
    SingularityMapError,
    add_subcommand,
    along_path,
    continue_over_grid,
    experiment_plane_map,
    path_plane,
    plane_grid,
    plane_map,
    reference_crossings,
)
from trep_pin.singularities.continuation import TOLERANCE, parents, ring
from trep_pin.singularities.plane_outputs import measure_units
from trep_pin.task import Task

H, L1, L2 = 0.3, 0.3, 0.25  # shoulder height, upper arm, forearm [m]
START = (0.23, 0.0, 0.25)  # the circle's start [m]: 5 cm below the shoulder


def _inertial(mass: float, xyz: str) -> str:
    return (f'<inertial><origin xyz="{xyz}"/><mass value="{mass}"/>'
            '<inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>')  # fmt: skip


def _revolute(name: str, parent: str, child: str, xyz: str, axis: str) -> str:
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>'
            '<limit lower="-3.1" upper="3.1" effort="50" velocity="3"/></joint>')  # fmt: skip


URDF = f"""<?xml version="1.0"?>
<robot name="yaw_pitch_pitch_roll">
  <link name="world"/>
  <joint name="base_x" type="prismatic"><parent link="world"/><child link="plate"/>
    <axis xyz="1 0 0"/><limit lower="-0.05" upper="0.05" effort="0" velocity="10"/>
    <compliance stiffness="2000.0" damping="2.0"/></joint>
  <link name="plate">{_inertial(2.0, "0 0 0")}</link>
  {_revolute("yaw", "plate", "turret", "0 0 0", "0 0 1")}
  <link name="turret">{_inertial(0.5, "0 0 0.1")}</link>
  {_revolute("shoulder", "turret", "upper", f"0 0 {H}", "0 1 0")}
  <link name="upper">{_inertial(1.0, f"{L1 / 2} 0 0")}</link>
  {_revolute("elbow", "upper", "fore", f"{L1} 0 0", "0 1 0")}
  <link name="fore">{_inertial(0.5, f"{L2 / 2} 0 0")}</link>
  {_revolute("roll", "fore", "hand", f"{L2} 0 0", "1 0 0")}
  <link name="hand">{_inertial(0.2, "0 0.03 0.02")}</link>
  <joint name="tip_joint" type="fixed"><parent link="hand"/><child link="tip"/></joint>
  <link name="tip"/>
</robot>
"""


def closed_form_ik(p) -> list[float]:
    """Yaw, shoulder and elbow reaching ``p`` [m], elbow angle positive [rad]."""
    x, y, z = p
    r, w = math.hypot(x, y), H - z
    elbow = math.acos((r * r + w * w - L1 * L1 - L2 * L2) / (2 * L1 * L2))
    shoulder = math.atan2(w, r) - math.atan2(L2 * math.sin(elbow), L1 + L2 * math.cos(elbow))
    return [math.atan2(y, x), shoulder, elbow]


def recipe_text(urdf, axes="[x, y, z]", q0=None) -> str:
    q0 = closed_form_ik(START) + [0.3] if q0 is None else q0
    return f"""name: ypp_circle
robot:
  urdf: {urdf}
  base:
    joints: [base_x]
  task:
    frame: tip
    axes: {axes}
initial:
  q: {q0}
path:
  type: arc
  radius: 0.15
  start_angle_deg: 180
  sweep_deg: 360
  plane: [x, y]
  duration: 2.0
gains:
  K: 10.0
  g_b: 10.0
resolver:
  name: pinv
simulation:
  duration: 2.0
  control_period: 0.002
"""


@pytest.fixture(scope="module")
def arm_recipe(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ypp")
    (folder / "arm.urdf").write_text(URDF)
    path = folder / "ypp_circle.yaml"
    path.write_text(recipe_text(folder / "arm.urdf"))
    return path


@pytest.fixture(scope="module")
def arm_exp(arm_recipe):
    return build_experiment(load_recipe(arm_recipe))


@pytest.fixture(scope="module")
def arm_map(arm_exp):
    return experiment_plane_map(arm_exp, 61)


def shoulder_distance(points: np.ndarray) -> np.ndarray:
    return np.sqrt(points[..., 0] ** 2 + points[..., 1] ** 2 + (H - points[..., 2]) ** 2)


def test_the_map_lies_in_the_arcs_plane_around_the_path(arm_map):
    g = arm_map.grid
    assert g.plane.kind == "arc" and g.plane.names == ("x", "y")
    assert g.plane.describe() == "the arc's plane z = 0.25 m"
    np.testing.assert_allclose(g.points[..., 2], 0.25, atol=1e-15)
    # 1.5 times the circle's diameter, centred on it, the start a node
    assert g.side == pytest.approx(0.45) and g.us.size == g.vs.size == 61
    np.testing.assert_allclose(g.points[g.start], START, atol=1e-15)
    np.testing.assert_allclose(0.5 * (g.us[0] + g.us[-1]), 0.38, atol=g.spacing)
    assert arm_map.path_offset < 1e-12 and arm_map.square and arm_map.measure == "det_Jvs"


def test_reach_is_the_closed_form_shell(arm_map):
    """Reached exactly where the shoulder-to-tip distance is at most L1 + L2."""
    d = shoulder_distance(arm_map.grid.points)
    assert (~arm_map.reached).sum() > 400  # the corners beyond the reach
    assert np.array_equal(arm_map.reached, d <= L1 + L2)
    assert np.isnan(arm_map.q[~arm_map.reached]).all()
    assert np.isnan(arm_map.det_JJt[~arm_map.reached]).all()


def test_configurations_are_the_closed_form_branch_of_the_start(arm_exp, arm_map):
    """The IK reaches every node, on the elbow branch it starts on, the roll joint unmoved."""
    robot = arm_exp.robot
    points = arm_map.grid.points[arm_map.reached]
    Q = arm_map.q[arm_map.reached]
    for q, p in zip(Q, points):
        np.testing.assert_allclose(q[:3], closed_form_ik(p), atol=1e-6)
        np.testing.assert_allclose(robot.tip_position(arm_map.xi, q), p, atol=10 * TOLERANCE)
    np.testing.assert_allclose(Q[:, 3], arm_exp.q0[3], atol=1e-12)


def test_measures_in_closed_form_and_recomputed(arm_exp, arm_map):
    """det(J Jᵀ) = (L1 L2 sin θ r)²; det J_vs and det(H_bm P H_bmᵀ) from Robot.kinematics."""
    P = arm_map.grid.points
    ok = arm_map.reached
    d, r = shoulder_distance(P), np.hypot(P[..., 0], P[..., 1])
    cos_elbow = (d**2 - L1**2 - L2**2) / (2 * L1 * L2)
    expected = (L1 * L2 * r) ** 2 * (1.0 - cos_elbow**2)
    np.testing.assert_allclose(arm_map.det_JJt[ok], expected[ok], rtol=1e-5, atol=1e-14)
    robot = arm_exp.robot
    for j, i in [*np.argwhere(ok)[::97], arm_map.grid.start]:
        kin = robot.kinematics(arm_map.xi, arm_map.q[j, i])
        assert arm_map.det_Jvs[j, i] == pytest.approx(kin.det_Jvs, rel=1e-9)
        assert arm_map.det_HPH[j, i] == pytest.approx(kin.det_Jvs**2 / kin.det_JJt, rel=1e-7)


def test_continuation_agrees_with_a_direct_ik_from_the_start(arm_exp, arm_map):
    """Where the IK from the initial configuration converges, it lands where the
    continuation did (here: everywhere)."""
    ik = DampedIK(arm_exp.robot, arm_map.xi)
    agree = 0
    for (j, i), q in zip(np.argwhere(arm_map.reached)[::7], arm_map.q[arm_map.reached][::7]):
        direct, ok = ik.solve(arm_exp.q0, arm_map.grid.points[j, i])
        if ok:
            np.testing.assert_allclose(direct, q, atol=1e-6)
            agree += 1
    assert agree > 400


def test_the_ik_tells_what_it_cannot_reach(arm_exp):
    ik = DampedIK(arm_exp.robot, np.zeros(1))
    q, ok = ik.solve(arm_exp.q0, np.array([0.6, 0.0, H]))  # 5 cm past full stretch
    assert not ok and np.all(q >= arm_exp.robot.q_min) and np.all(q <= arm_exp.robot.q_max)
    q, ok = ik.solve(arm_exp.q0, np.array([0.4, 0.1, 0.2]))
    assert ok and np.max(np.abs(ik.error(q, np.array([0.4, 0.1, 0.2]))[0])) <= TOLERANCE


def test_continuation_walks_rings_along_rays():
    """Each node's first parent is one ring in, next to it, on the line back to the start."""
    start = (10, 10)
    assert len(ring(start, 3, (40, 40))) == 24 and len(ring((0, 0), 2, (40, 40))) == 5
    for d in range(1, 9):
        for node in ring(start, d, (21, 21)):
            first, *others = parents(start, node)
            for p in (first, *others):
                assert max(abs(p[0] - node[0]), abs(p[1] - node[1])) == 1
                assert max(abs(p[0] - start[0]), abs(p[1] - start[1])) == d - 1
            ray = np.subtract(node, start) * (d - 1) / d + start
            assert np.max(np.abs(np.subtract(first, ray))) <= 0.5


def test_continue_over_grid_from_an_unreachable_start(arm_exp):
    ik = DampedIK(arm_exp.robot, np.zeros(1))
    targets = np.full((4, 4, 3), [0.9, 0.0, H])
    cont = continue_over_grid(ik, targets, (1, 1), arm_exp.q0)
    assert not cont.reached.any() and np.isnan(cont.q).all()


def test_planes_of_paths_that_are_not_arcs():
    rng = np.random.default_rng(3)
    # a tilted plane: the least-squares fit recovers it
    n = np.array([0.2, -0.3, 0.93]) / np.linalg.norm([0.2, -0.3, 0.93])
    e1 = np.cross(n, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    P = np.array([0.4, 0.1, 0.3]) + rng.normal(size=(50, 1)) * e1 + rng.normal(size=(50, 1)) * e2
    plane = path_plane(0.1 * P, ("x", "y", "z"))
    assert plane.kind == "fit" and plane.names == ("u", "v") and plane.normal @ n > 1 - 1e-12
    np.testing.assert_allclose(plane.distance(0.1 * P), 0.0, atol=1e-12)
    np.testing.assert_allclose(plane.world(plane.coordinates(0.1 * P)), 0.1 * P, atol=1e-12)
    assert "normal (0.2" in plane.describe()
    # a horizontal line: the vertical plane through it, world axes
    line = np.linspace([0.3, 0.2, 0.4], [0.5, 0.2, 0.4], 20)
    plane = path_plane(line, ("x", "y", "z"))
    assert (plane.kind, plane.names) == ("line", ("x", "z"))
    assert plane.describe() == "the plane through the line and the vertical y = 0.2 m"
    # a vertical line: the plane through it and the world origin
    plane = path_plane(np.linspace([0.3, 0.3, 0.2], [0.3, 0.3, 0.5], 20), ("x", "y", "z"))
    assert plane.kind == "line" and abs(plane.distance(np.zeros(3))) < 1e-12
    # a point: the vertical plane through it and the z axis
    plane = path_plane(np.tile([0.0, 0.4, 0.3], (5, 1)), ("x", "y", "z"))
    assert (plane.kind, plane.names) == ("point", ("y", "z"))
    # two position axes: their plane, whatever the path
    plane = path_plane(line, ("x", "y"))
    assert (plane.kind, plane.names) == ("axes", ("x", "y"))


def test_a_grid_puts_the_start_on_a_node_and_covers_the_path():
    plane = MapPlane(np.zeros(3), np.eye(3)[0], np.eye(3)[1], "axes", ("x", "y"))
    path = np.column_stack((np.linspace(0.123, 0.3, 30), np.linspace(0.0, 0.05, 30)))
    g = plane_grid(plane, path, 33, extent=2.0)
    assert g.side == pytest.approx(2.0 * 0.177) and g.spacing == pytest.approx(g.side / 32)
    np.testing.assert_allclose(g.uv[g.start], path[0], atol=1e-15)
    assert g.us[0] <= path[:, 0].min() and g.us[-1] >= path[:, 0].max()
    assert g.vs[0] <= path[:, 1].min() and g.vs[-1] >= path[:, 1].max()
    hold = plane_grid(plane, np.zeros((3, 2)), 17)
    assert hold.side == pytest.approx(0.1)  # a hold: the smallest map


def test_a_planar_arm_with_its_orientation_in_the_task(tmp_path):
    """TREP-R with a fourth link and the task [x, y, rz] (m = 3, J_vs square): the plane of
    its two position axes, the tip's rotation held at the start's at every reached node."""
    text = TREP_R_URDF.read_text()
    mount = '<joint name="tip_mount" type="fixed">\n    <parent link="link3"/>'
    link4 = (
        '<joint name="joint4" type="revolute"><parent link="link3"/><child link="link4"/>'
        '<origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-2.967" upper="2.967" effort="2.0" velocity="6.0"/></joint>'
        f'<link name="link4">{_inertial(0.05, "0.05 0 0")}</link>'
    )
    urdf = tmp_path / "arm4.urdf"
    urdf.write_text(text.replace(mount, link4 + mount.replace("link3", "link4")))
    robot = Robot.from_urdf(urdf, ["base_x"], Task("tip", ("x", "y", "rz")))
    q0 = np.radians([139.0, -53.0, -60.0, 30.0])
    xi = np.zeros(1)
    p0 = robot.tip_position(xi, q0)
    R0 = robot.tip_rotation(xi, q0)
    circle = np.array([[p0[0] - 0.05 + 0.05 * math.cos(a), p0[1] + 0.05 * math.sin(a), 0.0]
                       for a in np.linspace(0.0, 2 * math.pi, 50)])  # fmt: skip
    pmap = plane_map(robot, circle, q0, xi, rotation=R0, resolution=21)
    assert (pmap.grid.plane.kind, pmap.grid.plane.names) == ("axes", ("x", "y"))
    assert pmap.square and pmap.reached[pmap.grid.start] and pmap.reached.mean() > 0.5
    for j, i in np.argwhere(pmap.reached)[::5]:
        kin = robot.kinematics(xi, pmap.q[j, i])
        np.testing.assert_allclose(kin.p[:2], pmap.grid.points[j, i, :2], atol=1e-8)
        np.testing.assert_allclose(kin.R, R0, atol=1e-8)
        assert pmap.det_Jvs[j, i] == pytest.approx(kin.det_Jvs, rel=1e-8)
    with pytest.raises(SingularityMapError, match="expected the rotation to hold"):
        plane_map(robot, circle, q0, xi, resolution=21)


def test_units_of_the_measures(arm_exp):
    assert measure_units(arm_exp.robot) == {"det_JJt": "m⁶", "det_Jvs": "kg m⁴",
                                            "det_HPH": "kg² m²"}  # fmt: skip


def test_tasks_a_plane_map_cannot_draw(arm_recipe):
    urdf = arm_recipe.parent / "arm.urdf"
    high = Robot.from_urdf(urdf, ["base_x"], Task("tip", ("z", "rx", "ry")))
    with pytest.raises(SingularityMapError, match="at least two position axes"):
        plane_map(high, np.zeros((3, 3)), np.zeros(4), np.zeros(1))
    pose = Robot.from_urdf(urdf, ["base_x"], Task("tip", ("x", "y", "z", "rx")))
    with pytest.raises(SingularityMapError, match="cannot be met in any configuration"):
        plane_map(pose, np.zeros((3, 3)), np.zeros(4), np.zeros(1))
    spatial = Robot.from_urdf(urdf, ["base_x"], Task("tip", ("x", "y", "z")))
    path = np.tile(START, (3, 1))
    with pytest.raises(SingularityMapError, match="resolution: expected at least 16"):
        plane_map(spatial, path, np.zeros(4), np.zeros(1), resolution=8)
    with pytest.raises(SingularityMapError, match="extent: expected a factor of at least 1"):
        plane_map(spatial, path, np.zeros(4), np.zeros(1), extent=0.5)
    with pytest.raises(SingularityMapError, match="does not reach the path's start"):
        plane_map(spatial, np.tile([2.0, 0.0, 0.3], (3, 1)), np.zeros(4), np.zeros(1))


@pytest.mark.filterwarnings("ignore:.*renamed to free the mount's names")
@pytest.mark.parametrize("recipe", ["panda_pinv_sc", "ur5_pinv_sc"])
def test_shipped_spatial_arms(recipe, root):
    """m = 6 (Panda: square J_vs) and m = 3 (UR5: not square): every reached node holds the
    target and the held orientation; the measures agree with Robot.kinematics there."""
    robot_data_file(PANDA_URI)
    exp = build_experiment(load_recipe(root / "recipes" / f"{recipe}.yaml"), import_code=False)
    pmap = experiment_plane_map(exp, 24)
    robot = exp.robot
    assert pmap.reached[pmap.grid.start] and 0.5 < pmap.reached.mean() < 1.0
    np.testing.assert_allclose(pmap.q[pmap.grid.start], exp.q0, atol=2e-3)
    R = exp.path.reference(0.0)[2] if robot.task.orientation_axes else None
    for j, i in np.argwhere(pmap.reached)[::11]:
        q = pmap.q[j, i]
        kin = robot.kinematics(pmap.xi, q)
        np.testing.assert_allclose(kin.p[:3], pmap.grid.points[j, i], atol=1e-8)
        if R is not None:
            np.testing.assert_allclose(kin.R, R, atol=1e-8)
        assert pmap.det_JJt[j, i] == pytest.approx(kin.det_JJt, rel=1e-8)
        if pmap.square:
            assert pmap.det_Jvs[j, i] == pytest.approx(kin.det_Jvs, rel=1e-8)
        else:
            assert pmap.det_HPH[j, i] == pytest.approx(kin.as_measure**2 / kin.det_JJt, rel=1e-6)
    assert pmap.square == (recipe == "panda_pinv_sc")
    if pmap.square:  # the Panda's circle crosses det J_vs = 0 twice along its path
        assert len(pmap.zero_curves) >= 1
        alg = pmap.det_Jvs[pmap.reached]
        assert alg.min() < 0.0 < alg.max()


def test_the_panda_map_crosses_where_the_rollout_does(root):
    """Along the reference, the map's det J_vs changes sign where the kinematic rollout's
    joint path crosses det J_vs = 0 (the map is continued across the plane, the rollout
    along the circle: the same minimum-norm self-motion, to a few ms)."""
    robot_data_file(PANDA_URI)
    exp = build_experiment(load_recipe(root / "recipes" / "panda_pinv_sc.yaml"))
    pmap = experiment_plane_map(exp, 41)
    np.testing.assert_allclose(reference_crossings(pmap), rollout(exp).crossings(), atol=0.01)
    # det(J Jᵀ) falls towards the far point of the circle, 1.2 cm short of full stretch,
    # reached half-way round, at 2.5 s (the rollout: closest at 2.500 s)
    values = along_path(pmap, pmap.det_JJt)
    assert pmap.path_t[int(np.nanargmin(values))] == pytest.approx(2.5, abs=0.25)


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="trep-pin")
    add_subcommand(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(["singularities", *argv])


def test_command_writes_the_plane_map(arm_recipe, tmp_path, capsys):
    out = tmp_path / "maps"
    args = parse([str(arm_recipe), "--resolution", "31", "--joint-path", "rollout",
                  "--out", str(out)])  # fmt: skip
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "plane map: the arc's plane z = 0.25 m, a 0.45 m square around the path" in text
    assert "(31 x 31 nodes, 15 mm apart)" in text and "the damped IK continued" in text
    assert "det J_vs changes sign along" in text and "along the path (full joint space)" in text
    assert sorted(p.name for p in out.iterdir()) == [
        ".trep-pin-singularities", "path.csv", "plane.csv", "singularities.json", "singularities.png", "singularities.rrd",
    ]  # fmt: skip
    table = np.genfromtxt(out / "plane.csv", delimiter=",", names=True)
    assert len(table) == 31 * 31
    assert table.dtype.names[:8] == ("i", "j", "u", "v", "p_x", "p_y", "p_z", "reached")
    reached = table["reached"] == 1
    d = shoulder_distance(np.column_stack((table["p_x"], table["p_y"], table["p_z"])))
    assert np.array_equal(reached, d <= L1 + L2)
    assert (
        np.isnan(table["det_JJt"][~reached]).all() and np.isfinite(table["det_Jvs"][reached]).all()
    )
    summary = json.loads((out / "singularities.json").read_text())
    assert summary["slices"] == [] and summary["path"]["source"] == "rollout"
    plane = summary["plane"]
    assert plane["kind"] == "arc" and plane["reached"] == int(reached.sum())
    assert plane["nodes"] == 961 and plane["det_JJt"]["unit"] == "m⁶"
    assert (out / "singularities.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rrd = out / "singularities.rrd"
    done = subprocess.run([rerun_cli(), "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--fixed", "yaw=0"], "--fixed: a spatial task (['x', 'y', 'z']) is mapped over a plane"),
        (["--full-turn"], "--full-turn: a spatial task"),
        (["--slice-tolerance", "2"], "--slice-tolerance: a spatial task"),
        (
            ["--resolution", "8"],
            "--resolution: expected at least 16 nodes per side of the plane, got 8",
        ),
        (["--resolution", "500"], "--resolution 500: 2.5e+05 nodes of a plane map, more than"),
        (["--extent", "0.5"], "--extent: expected a factor of at least 1"),
        (
            ["--extent", "nan"],
            "--extent: expected a factor of at least 1 (the map covers the path), got nan",
        ),  # fmt: skip
    ],
)
def test_bad_options_are_named(arm_recipe, tmp_path, argv, message):
    args = parse([str(arm_recipe), *argv, "--out", str(tmp_path / "maps")])
    with pytest.raises(SingularityMapError) as err:
        args.func(args)
    assert isinstance(err.value, TrepPinError) and message in str(err.value)
    assert not (tmp_path / "maps").exists()


def test_extent_is_refused_for_a_planar_task(root, tmp_path):
    args = parse([str(root / "recipes" / "trep_r_pinv_sc.yaml"), "--extent", "2",
                  "--out", str(tmp_path / "maps")])  # fmt: skip
    with pytest.raises(SingularityMapError, match=r"--extent: only for a spatial task's plane"):
        args.func(args)
    assert not (tmp_path / "maps").exists()
