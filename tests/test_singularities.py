"""Singularity maps (Fig. 2 of the paper) against independent computations on TREP-R."""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import LINK, Q0, ROOT, TREP_R_URDF, make_trep_r

from trep_pin.exceptions import TrepPinError
from trep_pin.outputs import write_csv as write_run_csv
from trep_pin.recipe import build_experiment, load_recipe
from trep_pin.robot import Robot
from trep_pin.rollout import RolloutResult
from trep_pin.run import simulate
from trep_pin.singularities import (
    KINDS,
    SingularityMap,
    SingularityMapError,
    add_subcommand,
    closest_approach,
    distance_to_curves,
    path_crossings,
    singularity_map,
    slice_visit,
    write_csv,
    write_map_recording,
)
from trep_pin.singularities.contours import through_points, zero_curves
from trep_pin.singularities.map import counts_text, plural
from trep_pin.singularities.measures import Sampler, projected_coupling
from trep_pin.singularities.outline import limit_edges, true_runs
from trep_pin.singularities.outputs import view_limits
from trep_pin.singularities.text import path_lines
from trep_pin.singularities.zeros import find_zeros
from trep_pin.task import Task

RECIPE = ROOT / "recipes" / "trep_r_pinv_sc.yaml"
#: Grid of the maps in these tests (the command's default is 400).
RES = 200
#: Largest gap allowed between a curve and the zero set it draws [m].
ON_CURVE = 1e-4
LIMIT = 2.618  # the URDF's limits of joints 2 and 3, +-150 deg [rad]


@pytest.fixture(scope="module")
def robot() -> Robot:
    return make_trep_r()


@pytest.fixture(scope="module")
def fig2(robot) -> dict[int, SingularityMap]:
    """The maps of Fig. 2: q1 = 0° and 45°."""
    return {deg: singularity_map(robot, {"joint1": math.radians(deg)}, RES) for deg in (0, 45)}


def det_Jvs(robot: Robot, q) -> float:
    return robot.kinematics(np.zeros(robot.k), np.asarray(q, dtype=float)).det_Jvs


def roots_along_lines(robot: Robot, q1: float, count: int = 12, samples: int = 241) -> np.ndarray:
    """Zeros of det J_vs along straight lines q2 = c and q3 = c, by bisection.

    An independent computation: ``Robot.kinematics`` at sign changes of
    samples along each line, bisected to 1e-15 rad.
    """
    found = []
    s = np.linspace(-LIMIT, LIMIT, samples)
    for held in (1, 2):
        for c in np.radians(np.linspace(-145.0, 145.0, count)):
            Q = np.zeros((samples, 3))
            Q[:, 0], Q[:, held], Q[:, 3 - held] = q1, c, s
            d = np.array([det_Jvs(robot, q) for q in Q])
            for i in np.flatnonzero(np.sign(d[:-1]) * np.sign(d[1:]) < 0):
                a, b, fa = Q[i].copy(), Q[i + 1].copy(), d[i]
                while np.max(np.abs(b - a)) > 1e-15:
                    mid = 0.5 * (a + b)
                    fm = det_Jvs(robot, mid)
                    if fm == 0.0:
                        a = b = mid
                    elif np.sign(fm) == np.sign(fa):
                        a, fa = mid, fm
                    else:
                        b = mid
                found.append(0.5 * (a + b))
    return np.array(found)


def typical_det_Jvs(robot: Robot, q1: float) -> float:
    rng = np.random.default_rng(7)
    Q = np.column_stack((np.full(200, q1), rng.uniform(-LIMIT, LIMIT, (200, 2))))
    return float(np.median(np.abs([det_Jvs(robot, q) for q in Q])))


def curves_match(a: list[np.ndarray], b: list[np.ndarray], tol: float) -> bool:
    """Every vertex of ``a`` lies within ``tol`` of ``b`` and the other way round."""
    va, vb = np.concatenate(a), np.concatenate(b)
    return bool(distance_to_curves(va, b).max() < tol and distance_to_curves(vb, a).max() < tol)


def rotation(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s], [s, c]])


# ------------------------------------------------------------ Fig. 2 curves
@pytest.mark.parametrize("deg", [0, 45])
def test_fig2_curves_hold_the_roots_of_det_Jvs(robot, fig2, deg):
    smap = fig2[deg]
    roots = roots_along_lines(robot, math.radians(deg))
    assert len(roots) > 20
    tips = np.array([robot.tip_position(np.zeros(robot.k), q) for q in roots])
    assert distance_to_curves(tips, smap.algorithmic).max() < ON_CURVE
    # and the curves in joint space hold the roots too
    assert distance_to_curves(roots[:, 1:], [Q[:, 1:] for Q in smap.algorithmic_q]).max() < 0.01


@pytest.mark.parametrize("deg", [0, 45])
def test_curve_vertices_are_on_the_zero_set(robot, fig2, deg):
    smap = fig2[deg]
    assert smap.measure == "det_Jvs" and len(smap.algorithmic) >= 3
    scale = typical_det_Jvs(robot, math.radians(deg))
    for P, Q in zip(smap.algorithmic, smap.algorithmic_q):
        assert Q.shape == (P.shape[0], 3) and P.shape[1] == 2
        np.testing.assert_allclose(Q[:, 0], math.radians(deg))  # q1 held
        assert np.all(np.abs(Q[:, 1:]) <= LIMIT + 1e-12)
        assert max(abs(det_Jvs(robot, q)) for q in Q) < 1e-9 * scale
        tips = np.array([robot.tip_position(np.zeros(robot.k), q) for q in Q[::25]])
        np.testing.assert_allclose(tips, P[::25], atol=1e-12)


def test_q1_0_curves_in_closed_form(fig2):
    """At q1 = 0, det J_vs = 0 where q2 = 0, q2 + q3 = 0 or q2 + q3 = ±π: circles of 0.1 m.

    Links 2 or 3 along the base axis x: q2 = 0 and q2 + q3 = 0 put the tip on
    the circle of radius l about (2 l, 0), q2 + q3 = ±π on the one about the
    origin.
    """
    for Q, P in zip(fig2[0].algorithmic_q, fig2[0].algorithmic):
        q2, q23 = Q[:, 1], Q[:, 1] + Q[:, 2]
        right = (np.abs(q2) < 1e-9) | (np.abs(q23) < 1e-9)
        left = np.abs(np.abs(q23) - math.pi) < 1e-9
        assert np.all(right | left)
        centre = np.where(right[:, None], [2 * LINK, 0.0], [0.0, 0.0])
        np.testing.assert_allclose(np.linalg.norm(P - centre, axis=1), LINK, atol=1e-12)


def test_kinematic_singularities(robot, fig2):
    for smap in fig2.values():
        # within the joint limits only the stretched arm, on the workspace boundary
        assert smap.kinematic.shape == (1, 2) and smap.kinematic_q.shape == (1, 3)
        np.testing.assert_allclose(smap.kinematic_q[0, 1:], 0.0, atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(smap.kinematic[0]), 3 * LINK, atol=1e-12)
        assert robot.kinematics(np.zeros(robot.k), smap.kinematic_q[0]).det_JJt < 1e-20
        assert distance_to_curves(smap.kinematic, smap.boundary)[0] < 1e-6
        # the curves of det J_vs = 0 cross there
        assert distance_to_curves(smap.kinematic, smap.algorithmic)[0] < 1e-9
        assert smap.kinematic_curves == []
    # over full turns the folded arms appear too: q2, q3 in {0, π}
    turn = (-math.pi, math.pi)
    full = singularity_map(robot, {"joint1": 0.0}, 96, ranges={"joint2": turn, "joint3": turn})
    assert len(full.kinematic) == 4
    folded = np.abs(np.abs(full.kinematic_q[:, 1:]) - math.pi) < 1e-9
    stretched = np.abs(full.kinematic_q[:, 1:]) < 1e-9
    assert np.all(folded | stretched)
    radii = np.sort(np.linalg.norm(full.kinematic, axis=1))
    np.testing.assert_allclose(radii, [LINK, LINK, LINK, 3 * LINK], atol=1e-12)
    for q in full.kinematic_q:
        assert robot.kinematics(np.zeros(robot.k), q).det_JJt < 1e-20


def test_boundary_is_the_outline_of_the_reachable_region(fig2):
    """q1 held, |q2|, |q3| <= 150°: around joint 2 the tip is at distance r = 2 l cos(q3/2)
    in the direction q1 + q2 + q3/2, so it reaches the annulus 2 l cos(75°) <= r <= 2 l
    except, where |q3| = theta < 60°, the wedge |direction - q1| > 150° + theta/2 behind
    link 1: the outline is the two circles and the two edges of that wedge."""
    inner = 2 * LINK * math.cos(LIMIT / 2)
    for deg, smap in fig2.items():
        q1 = math.radians(deg)
        joint2 = LINK * np.array([math.cos(q1), math.sin(q1)])
        d = np.concatenate(smap.boundary) - joint2
        r = np.linalg.norm(d, axis=1)
        assert r.max() == pytest.approx(2 * LINK, abs=1e-9)
        assert r.min() == pytest.approx(inner, abs=1e-6)
        outer = [
            c for c in smap.boundary if np.allclose(np.linalg.norm(c - joint2, axis=1), 2 * LINK)
        ]
        assert sum(len(c) for c in outer) >= RES // 4  # the outer circle is drawn
        # inside the annulus the outline runs only along the edges of the wedge
        inside = (r > inner + 0.005) & (r < 2 * LINK - 0.005)
        assert inside.sum() > 10  # the edges are drawn
        theta = 2.0 * np.arccos(np.clip(r[inside] / (2 * LINK), -1.0, 1.0))
        phi = np.angle(np.exp(1j * (np.arctan2(d[inside, 1], d[inside, 0]) - q1)))
        edge = LIMIT + theta / 2
        assert np.all(theta < math.radians(60.0) + 0.02)
        assert np.abs(np.abs(phi) - edge).max() < math.radians(2.0)  # the grid's resolution


# ------------------------------------------------------------ symmetries
def test_q1_45_is_not_the_q1_0_map_rotated(fig2):
    """The base deflects along world x: H_bm depends on q1, the map is no rigid rotation."""
    turned = [c @ rotation(45).T for c in fig2[0].algorithmic]
    assert distance_to_curves(np.concatenate(turned), fig2[45].algorithmic).max() > 0.02
    # the boundary and the kinematic point do turn with q1
    assert curves_match([c @ rotation(45).T for c in fig2[0].boundary], fig2[45].boundary, 1e-6)
    np.testing.assert_allclose(fig2[0].kinematic @ rotation(45).T, fig2[45].kinematic, atol=1e-12)


def test_q1_plus_half_turn_mirrors_the_map(robot, fig2):
    """q1 -> q1 + π flips the sign of det J_vs, not its zero set: the map turns by 180°."""
    half = singularity_map(robot, {"joint1": math.radians(45 - 180)}, RES)
    assert curves_match([-c for c in half.algorithmic], fig2[45].algorithmic, ON_CURVE)


def test_q1_45_is_the_q1_0_map_of_a_turned_base(tmp_path, fig2):
    """Turning the arm by α is turning the base axis by -α: map_x(α) = R(α) map_u(0)."""
    text = TREP_R_URDF.read_text()
    axis = '<axis xyz="1 0 0"/>'
    assert text.count(axis) == 1  # the base joint's
    c = math.cos(math.radians(45))
    urdf = tmp_path / "turned_base.urdf"
    urdf.write_text(text.replace(axis, f'<axis xyz="{c:.17g} {-c:.17g} 0"/>'))
    turned = Robot.from_urdf(urdf, ["base_x"], Task("tip", ("x", "y")))
    base_map = singularity_map(turned, {"joint1": 0.0}, RES)
    rotated = [p @ rotation(45).T for p in base_map.algorithmic]
    assert curves_match(rotated, fig2[45].algorithmic, ON_CURVE)


# ------------------------------------------------------------ the paper's start
def test_start_lies_next_to_an_algorithmic_singularity(robot):
    """q = [139°, -53°, -60°]: det J_vs > 0, a curve 1 cm away, crossed at t ≈ 0.15 s."""
    smap = singularity_map(robot, {"joint1": Q0[0]}, RES)
    p0 = robot.tip_position(np.zeros(robot.k), Q0)
    np.testing.assert_allclose(p0, [0.021, 0.209], atol=1e-3)
    d0 = distance_to_curves(p0[None, :], smap.algorithmic)[0]
    assert 0.005 < d0 < 0.015
    # a curve of the start's own elbow branch (q3 < 0), about 12° away in (q2, q3)
    near = min(np.min(np.linalg.norm(Q[:, 1:] - Q0[1:], axis=1)) for Q in smap.algorithmic_q)
    assert math.degrees(near) < 15.0
    # the circle of the experiments (centre 0.08 m to -x, ccw, 6 s) crosses it at once
    centre = p0 - [0.08, 0.0]

    def circle(t):
        a = 2 * math.pi * t / 6.0
        return centre + 0.08 * np.array([math.cos(a), math.sin(a)])

    times = np.linspace(0.0, 6.0, 601)
    a = closest_approach(smap, np.array([circle(t) for t in times]), times, 0.005, circle)
    first = a.passages[0]
    assert first.distance < 1e-5 and 0.1 < first.time < 0.2
    assert first.start > 0.0  # the start itself is not within 5 mm


# ------------------------------------------------------------ general measure
def test_general_measure_is_det_Jvs_squared_over_det_JJt(robot, rng):
    """det(H_bm P H_bmᵀ) = det(J_vs)² / det(J Jᵀ) when J_vs is square."""
    for _ in range(20):
        kin = robot.kinematics(np.zeros(robot.k), rng.uniform(-LIMIT, LIMIT, 3))
        HP = projected_coupling(kin.J[None], kin.H_bm[None])[0]
        general = np.linalg.det(HP @ kin.H_bm.T)
        assert general == pytest.approx(kin.det_Jvs**2 / kin.det_JJt, rel=1e-9)


@pytest.fixture(scope="module")
def arm4(tmp_path_factory) -> Robot:
    """TREP-R with a fourth link: n - m = 2 > k = 1, J_vs is not square."""
    text = TREP_R_URDF.read_text()
    mount = '<joint name="tip_mount" type="fixed">\n    <parent link="link3"/>'
    assert mount in text
    link4 = """<joint name="joint4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="2.0" velocity="6.0"/>
  </joint>
  <link name="link4">
    <inertial><origin xyz="0.05 0 0"/><mass value="0.05"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="2e-5" iyz="0" izz="2e-5"/></inertial>
  </link>
  """
    urdf = tmp_path_factory.mktemp("arm4") / "arm4.urdf"
    urdf.write_text(text.replace(mount, link4 + mount.replace("link3", "link4")))
    return Robot.from_urdf(urdf, ["base_x"], Task("tip", ("x", "y")))


def projected_coupling_norm(robot: Robot, q: np.ndarray) -> float:
    """|H_bm P| relative to |H_bm|: zero where det(H_bm P H_bmᵀ) is."""
    kin = robot.kinematics(np.zeros(robot.k), q)
    HP = projected_coupling(kin.J[None], kin.H_bm[None])[0]
    return float(np.linalg.norm(HP) / np.linalg.norm(kin.H_bm))


def test_non_square_maps_have_isolated_algorithmic_points(arm4):
    """Generic held values: det(H_bm P H_bmᵀ) = 0 at isolated points of the map."""
    smap = singularity_map(arm4, {"joint1": 0.0, "joint2": 0.5}, 120)
    assert smap.measure == "det_HPH" and smap.free == ("joint3", "joint4")
    assert len(smap.algorithmic) >= 1 and all(len(c) == 1 for c in smap.algorithmic)
    for (q,) in smap.algorithmic_q:
        assert projected_coupling_norm(arm4, q) < 1e-9


def test_non_square_maps_trace_curves_of_singularities(arm4):
    """Links 1, 2 along the base axis: det(H_bm P H_bmᵀ) = 0 on lines of (q3, q4), traced.

    They are q4 = -q3 (link 4 parallel to link 2), q3 = 0 and q3 + q4 = ±π.
    """
    smap = singularity_map(arm4, {"joint1": 0.0, "joint2": 0.0}, 80)
    assert all(len(Q) > 40 for Q in smap.algorithmic_q)
    lines = {
        "q4 = -q3": lambda q3, q4: q3 + q4,
        "q3 = 0": lambda q3, q4: q3,
        "q3 + q4 = pi": lambda q3, q4: q3 + q4 - math.pi,
        "q3 + q4 = -pi": lambda q3, q4: q3 + q4 + math.pi,
    }
    found = set()
    for Q in smap.algorithmic_q:
        on = [name for name, f in lines.items() if np.all(np.abs(f(Q[:, 2], Q[:, 3])) < 1e-6)]
        assert len(on) == 1, "each traced curve lies on one of the lines"
        found.add(on[0])
        away = np.linalg.norm(Q[:, 2:], axis=1) > 0.05  # P jumps at the stretched arm
        assert max(projected_coupling_norm(arm4, q) for q in Q[away]) < 1e-7
        assert np.max(np.abs(Q[:, 2:])) > LIMIT - 1e-6  # from one joint limit to another
    assert found == set(lines)


# ------------------------------------------------------------ outputs
def test_csv_long_format(tmp_path, fig2):
    maps = [fig2[0], fig2[45]]
    path = tmp_path / "s.csv"
    write_csv(path, maps)
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    assert header == [
        "map",
        "kind",
        "curve",
        "point",
        "q_joint1",
        "q_joint2",
        "q_joint3",
        "p_x",
        "p_y",
    ]
    rows = [line.split(",") for line in lines[1:]]
    for smap, name in zip(maps, ("joint1=0deg", "joint1=45deg")):
        mine = [r for r in rows if r[0] == name]
        expected = {
            "algorithmic": sum(len(c) for c in smap.algorithmic),
            "kinematic": len(smap.kinematic) + sum(len(c) for c in smap.kinematic_curves),
            "boundary": sum(len(c) for c in smap.boundary),
        }
        for kind in KINDS:
            assert sum(r[1] == kind for r in mine) == expected[kind]
        first = [r for r in mine if r[1] == "algorithmic" and r[2] == "1"]
        values = np.array([[float(v) for v in r[4:]] for r in first])
        np.testing.assert_allclose(values[:, :3], smap.algorithmic_q[1], atol=1e-11)
        np.testing.assert_allclose(values[:, 3:], smap.algorithmic[1], atol=1e-11)
        assert [int(r[3]) for r in first] == list(range(len(first)))
    assert len(rows) == sum(
        sum(len(c) for c in (*m.algorithmic, *m.boundary, *m.kinematic_curves)) + len(m.kinematic)
        for m in maps
    )


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="trep-pin")
    add_subcommand(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(["singularities", *argv])


def test_command_writes_png_csv_and_a_valid_recording(tmp_path, capsys):
    """The paper's slices q1 = 0°, 45°: the arm's path (q1 above 100°) lies in neither."""
    out = tmp_path / "maps"
    args = parse([str(RECIPE), "--fixed", "joint1=0,45", "--resolution", "100", "--out", str(out)])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "joint1 = 0°" in text and "joint1 = 45°" in text and "algorithmic curve" in text
    # the headline: the first crossing along the simulated path, in full joint space
    assert "simulation of the recipe" in text
    assert "det J_vs changes sign 1 time, first at t = 0.125 s" in text
    # the reference circle meets the q1 = 45° curves in task space, but the arm is not there
    assert text.count("the path never lies in this slice") == 2
    assert "crosses this slice" not in text and "crosses at" not in text
    png, csv, rrd = (out / f"singularities.{e}" for e in ("png", "csv", "rrd"))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert {line.split(",")[0] for line in csv.read_text().splitlines()[1:]} == {
        "joint1=0deg",
        "joint1=45deg",
    }
    summary = json.loads((out / "singularities.json").read_text())
    assert summary["path"]["source"] == "simulation" and summary["path"]["crossings"] == 1
    assert summary["path"]["first_crossing_t"] == pytest.approx(0.125, abs=3e-3)
    for sl in summary["slices"]:
        assert sl["path_in_slice"] == [] and sl["crossings_in_slice_t"] == []
        lo, hi = sl["held_range_along_path"]["joint1"]
        assert math.radians(100) < lo < hi  # 0° and 45° are never reached
    path = np.genfromtxt(out / "path.csv", delimiter=",", names=True)
    assert path["t"][-1] == pytest.approx(8.0) and len(path) == 8001
    assert np.count_nonzero(np.diff(np.sign(path["det_Jvs"])) != 0) == 1
    rerun = Path(sys.executable).with_name("rerun")
    done = subprocess.run([str(rerun), "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_command_defaults(tmp_path, monkeypatch, capsys):
    """Default: joint1 at the recipe's 139°, files in runs/singularities-<recipe>/.

    Not inside the run folder runs/<recipe>/, which `trep-pin run` replaces whole.  The
    simulated path is in the q1 = 139° slice when it crosses det J_vs = 0 at 0.125 s.
    """
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "runs" / "singularities-trep_r_pinv_sc"
    args = parse([str(RECIPE), "--resolution", "64"])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "joint1 = 139°" in text
    assert "the path lies in this slice (|joint1 - 139.0°| <= 1.0°) for t in [0.000, " in text
    assert "crosses this slice's algorithmic curves there, at t = 0.125 s" in text
    assert sorted(p.name for p in out.iterdir()) == [
        ".trep-pin-singularities",
        "path.csv",
        "singularities.csv",
        "singularities.json",
        "singularities.png",
        "singularities.rrd",
    ]
    assert sorted(p.name for p in out.parent.iterdir()) == [out.name]  # no lock, no leftover
    summary = json.loads((out / "singularities.json").read_text())
    (sl,) = summary["slices"]
    assert sl["crossings_in_slice_t"] == [pytest.approx(0.125, abs=3e-3)]
    assert sl["geometry"]["counts"].startswith("3 algorithmic curves")


def test_command_with_a_rollout_or_a_run_folder(tmp_path, capsys):
    """--joint-path rollout: no deflection, no self-motion, other crossings (and said so);
    --run: the q_* columns of a run's timeseries.csv."""
    args = parse([str(RECIPE), "--resolution", "32", "--joint-path", "rollout",
                  "--out", str(tmp_path / "a")])  # fmt: skip
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "kinematic rollout of PinvSC" in text and "self-motion the deflection drives" in text
    assert "det J_vs changes sign 2 times, first at t = 0.742 s" in text
    assert "crosses none of this slice's algorithmic curves there" in text
    assert "the path leaves" not in text  # joint 1 turns to 184°, within its 250°
    run = tmp_path / "run"
    run.mkdir()
    exp = build_experiment(load_recipe(RECIPE))
    exp.duration = 0.3
    write_run_csv(run / "timeseries.csv", simulate(exp))
    args = parse(
        [str(RECIPE), "--resolution", "32", "--run", str(run), "--out", str(tmp_path / "b")]
    )
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert f"the q_* columns of {run / 'timeseries.csv'}" in text
    assert "det J_vs changes sign 1 time, first at t = 0.125 s" in text
    summary = json.loads((tmp_path / "b" / "singularities.json").read_text())
    assert summary["path"]["source"] == str(run) and summary["path"]["t_end"] == pytest.approx(0.3)


def visit_path(robot, t, q1_deg, det_Jvs, det_JJt=None) -> RolloutResult:
    """A hand-built joint path: q1 as given, q2 = q3 = 0, measures as given."""
    n = len(t)
    q = np.column_stack((np.radians(q1_deg), np.zeros(n), np.zeros(n)))
    JJ = np.ones(n) if det_JJt is None else det_JJt
    return RolloutResult(t, q, np.zeros((n, 2)), JJ, det_Jvs, np.abs(det_Jvs), "hand")


def hand_map(q1_deg: float) -> SingularityMap:
    return SingularityMap(
        fixed={"joint1": math.radians(q1_deg)}, algorithmic=[], algorithmic_q=[],
        kinematic=np.empty((0, 2)), kinematic_q=np.empty((0, 3)), boundary=[], boundary_q=[],
        joints=("joint1", "joint2", "joint3"), axes=("x", "y"), label=f"joint1 = {q1_deg}°",
    )  # fmt: skip


def test_slices_count_only_the_crossings_made_inside_them(robot):
    """q1 sweeps 129° -> 149° in 2 s; det J_vs = cos(πt) crosses zero at 0.5 s and 1.5 s."""
    t = np.linspace(0.0, 2.0, 2001)
    path = visit_path(robot, t, 129.0 + 10.0 * t, np.cos(math.pi * t), 1.0 + (t - 1.2) ** 2)
    pc = path_crossings(path)
    assert pc.count == 2 and pc.first == pytest.approx(0.5, abs=1e-6) and pc.square
    assert pc.closest_kinematic == pytest.approx((1.2, 1.0))
    # the slice the path passes at 1 s: in it for |t - 1| <= 0.1 s, no crossing there
    mid = slice_visit(robot, hand_map(139.0), path)
    assert mid.visited and len(mid.intervals) == 1
    np.testing.assert_allclose(mid.intervals[0], [0.9, 1.1], atol=1.5e-3)  # one sample
    assert mid.crossings.size == 0
    # the slice it passes at 1.5 s holds the second crossing only
    late = slice_visit(robot, hand_map(144.0), path)
    np.testing.assert_allclose(late.crossings, [1.5], atol=1e-6)
    # a wider tolerance takes in more of the path, and the first crossing with it
    wide = slice_visit(robot, hand_map(139.0), path, {"joint1": math.radians(6.0)})
    np.testing.assert_allclose(wide.crossings, [0.5, 1.5], atol=1e-6)
    # a slice the path never reaches: nothing is crossed in it
    never = slice_visit(robot, hand_map(0.0), path)
    assert not never.visited and never.crossings.size == 0
    np.testing.assert_allclose(np.degrees(never.held_range["joint1"]), [129.0, 149.0])


def test_a_path_at_a_singularity_throughout_is_reported(robot):
    """Measures zero along the whole path: no share of a zero median to give."""
    t = np.linspace(0.0, 1.0, 11)
    path = visit_path(robot, t, np.full(11, 139.0), np.zeros(11), np.zeros(11))
    lines = path_lines(robot, path, path_crossings(path))
    assert lines[0] == (
        "  along the path (full joint space): det J_vs does not change sign; smallest "
        "|det J_vs| 0 at t = 0.000 s (its median along the path is 0 too)"
    )
    assert lines[1] == (
        "    closest to a kinematic singularity at t = 0.000 s: det(J Jᵀ) = 0 (its median "
        "along the path is 0 too)"
    )
    w = RolloutResult(t, path.q, path.p, np.ones(11), np.full(11, np.nan), np.zeros(11), "hand")
    assert lines_with(path_lines(robot, w, path_crossings(w)), "w_as is smallest at t = 0.000 s (0,"
                      " its median along the path is 0 too)")  # fmt: skip


def lines_with(lines: list[str], text: str) -> bool:
    return any(text in line for line in lines)


@pytest.mark.parametrize(
    "frame, axes, key, what",
    [("world", ["x", "y"], "robot.task.frame", "no arm joint moves task frame 'world' along x, y"),
     ("base_tip", ["x", "y"], "robot.task.frame", "no arm joint moves task frame 'base_tip'"),
     ("tip", ["x", "z"], "robot.task.axes", "no arm joint moves task frame 'tip' along z "),
     ("link2", ["x", "y"], "robot.task.frame",
      "the arm joints do not move task frame 'link2' along its 2 axes apart (J has rank 1")],
)  # fmt: skip
def test_a_task_the_arm_cannot_serve_is_refused(tmp_path, capsys, frame, axes, key, what):
    """A frame no arm joint moves (or joint 1 only: link2), or an axis the planar arm cannot move
    it along: det(J Jᵀ) and det J_vs are zero everywhere; one line, before any work."""
    from trep_pin.cli import main

    path = short_recipe(tmp_path, task={"frame": frame, "axes": axes})
    assert main(["singularities", str(path), "--out", str(tmp_path / "s")]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"trep-pin: error: {path}: {key}: ") and what in line, line
    assert not (tmp_path / "s").exists()


def short_recipe(tmp_path: Path, **robot) -> Path:
    """The TREP-R recipe of Exp. 2 over 0.3 s, ``robot`` keys replaced."""
    import yaml

    data = yaml.safe_load(RECIPE.read_text())
    data["robot"]["urdf"] = str(TREP_R_URDF)
    data["robot"].update(robot)
    data["simulation"]["duration"] = 0.3
    path = tmp_path / "recipe.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_a_resolver_of_ones_own_needs_a_run_folder(tmp_path, capsys):
    """The command reads a resolver file without running it: without --run it says how to
    get the joint path; with --run it maps it."""
    from trep_pin.cli import main

    recipe = ROOT / "recipes" / "trep_r_user_resolver.yaml"
    out = tmp_path / "s"
    assert main(["singularities", str(recipe), "--out", str(out)]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"trep-pin: error: {recipe}: resolver '../examples/transpose_resolver.py:"
        "TransposeSuppression' is code of one's own, which `trep-pin singularities` reads "
        "without running it, so it cannot simulate or roll out the joint path; run the recipe "
        f"first (`trep-pin run {recipe}` writes runs/trep_r_user_resolver/) and give its "
        "folder: --run runs/trep_r_user_resolver"
    ]
    assert not out.exists()
    run = tmp_path / "run"
    run.mkdir()
    exp = build_experiment(load_recipe(short_recipe(tmp_path)))
    write_run_csv(run / "timeseries.csv", simulate(exp))
    argv = ["singularities", str(recipe), "--resolution", "24", "--run", str(run)]
    assert main([*argv, "--out", str(out)]) == 0
    assert f"the q_* columns of {run / 'timeseries.csv'}" in capsys.readouterr().out
    assert json.loads((out / "singularities.json").read_text())["path"]["source"] == str(run)


def test_slices_of_revolute_joints_wrap_around(robot):
    t = np.linspace(0.0, 1.0, 11)
    path = visit_path(robot, t, np.full(11, -179.6), t - 0.55)
    visit = slice_visit(robot, hand_map(179.9), path)  # 0.5° apart across ±180°
    assert visit.intervals == [(0.0, 1.0)]
    np.testing.assert_allclose(visit.crossings, [0.55])


def test_non_square_paths_have_no_sign_to_change(robot):
    t = np.linspace(0.0, 1.0, 101)
    w = (t - 0.3) ** 2 + 1e-6
    path = RolloutResult(t, np.zeros((101, 3)), np.zeros((101, 2)), np.ones(101),
                         np.full(101, np.nan), w, "hand")  # fmt: skip
    pc = path_crossings(path)
    assert not pc.square and pc.count == 0 and pc.first is None
    assert pc.closest_algorithmic == pytest.approx((0.3, 1e-6))


@pytest.mark.parametrize(
    "fixed, message",
    [
        ("joint9=0", "unknown arm joint 'joint9'; arm joints are ['joint1', 'joint2', 'joint3']"),
        ("joint1", "expected JOINT=DEG[,DEG...]"),
        ("joint1=", "'' is not a number; expected JOINT=DEG"),
        ("joint1=abc", "'abc' is not a number"),
        ("=45", "missing joint name"),
        ("joint1=0,joint2=0", "expected n - m = 3 - 2 = 1 held arm joints"),
        ("joint1=0,joint1=5", "joint 'joint1' given twice"),
        ("joint1=260", "joint1 = 260° is outside its joint range [-250°, 250°]"),
    ],
)
def test_bad_fixed_values(tmp_path, fixed, message):
    args = parse([str(RECIPE), "--fixed", fixed, "--out", str(tmp_path)])
    with pytest.raises(SingularityMapError, match=None) as err:
        args.func(args)
    assert isinstance(err.value, TrepPinError)
    assert message in str(err.value)


def test_bad_maps(robot):
    with pytest.raises(SingularityMapError, match=r"expected n - m = 3 - 2 = 1 held arm joints"):
        singularity_map(robot, {}, RES)
    with pytest.raises(SingularityMapError, match="resolution: expected at least 16"):
        singularity_map(robot, {"joint1": 0.0}, 4)
    with pytest.raises(SingularityMapError, match="'joint1' is not a free joint"):
        singularity_map(robot, {"joint1": 0.0}, RES, ranges={"joint1": (0.0, 1.0)})
    flat = Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x",)))
    with pytest.raises(SingularityMapError, match="expected m = 2 task coordinates"):
        singularity_map(flat, {"joint1": 0.0, "joint2": 0.0}, RES)
    stiff = Robot.from_urdf(TREP_R_URDF, ["base_x", "joint1"], Task("tip", ("x", "y")),
                            stiffness=[191.0, 10.0], damping=[0.33, 0.1])  # fmt: skip
    with pytest.raises(SingularityMapError, match="cannot be met in any configuration"):
        singularity_map(stiff, {}, RES)


def test_map_names_for_files_and_entities():
    smap = SingularityMap(
        fixed={"shoulder_pan": 0.2, "slide": 0.05},
        algorithmic=[], algorithmic_q=[], kinematic=np.empty((0, 2)),
        kinematic_q=np.empty((0, 3)), boundary=[], boundary_q=[],
        joints=("shoulder_pan", "slide", "elbow"), axes=("x", "y"),
        label="shoulder_pan = 12.5°, slide = 0.05 m",
    )  # fmt: skip
    assert smap.name == "shoulder_pan=12.5deg;slide=0.05m"
    assert smap.slug == "shoulder_pan_12.5deg__slide_0.05m"
    assert smap.free == ("elbow",)
    assert "0 algorithmic curves" in repr(smap)


@pytest.mark.parametrize("value", ["0", "-1", "nan"])
def test_bad_slice_tolerance(tmp_path, value):
    args = parse([str(RECIPE), "--slice-tolerance", value, "--out", str(tmp_path)])
    with pytest.raises(SingularityMapError, match="--slice-tolerance: expected a positive angle"):
        args.func(args)


def test_a_grid_past_the_limit_is_refused_before_it_is_computed(tmp_path):
    args = parse([str(RECIPE), "--resolution", "4000", "--out", str(tmp_path / "maps")])
    with pytest.raises(SingularityMapError, match=r"--resolution 4000 over 1 map\(s\) is 1.6e\+07"):
        args.func(args)
    args = parse([str(RECIPE), "--fixed", "joint1=0,10,20,30,40,50,60,70,80,90", "--resolution",
                  "500", "--out", str(tmp_path / "maps")])  # fmt: skip
    with pytest.raises(SingularityMapError, match=r"over 10 map\(s\) is 2.5e\+06 grid nodes"):
        args.func(args)
    assert not (tmp_path / "maps").exists()


def test_csv_names_with_commas_are_quoted(tmp_path, fig2, monkeypatch):
    import csv as csv_module

    monkeypatch.setattr(type(fig2[0]), "name", property(lambda self: "joint1=0deg,joint2=5deg"))
    path = tmp_path / "s.csv"
    write_csv(path, [fig2[0]])
    with path.open(newline="") as fh:
        rows = list(csv_module.reader(fh))
    assert len(rows) > 10 and all(len(r) == 9 for r in rows)
    assert {r[0] for r in rows[1:]} == {"joint1=0deg,joint2=5deg"}


# ------------------------------------------------------------ building blocks
def test_sampler_evaluates_at_the_base_coordinates_it_is_given(robot):
    """Sampler: J, H_bm and the tip as Robot.kinematics gives them, the base at rest by default."""
    free = np.array([1, 2])
    F = np.array([[0.3, -1.1], [-2.0, 0.4], [1.2, 2.5]])
    rest = Sampler(robot, np.array([0.7, 0.0, 0.0]), free)
    np.testing.assert_array_equal(rest.xi, np.zeros(robot.k))
    for xi in (np.zeros(robot.k), np.array([0.01])):
        sampler = Sampler(robot, np.array([0.7, 0.0, 0.0]), free, xi=xi)
        J, H, tip = sampler.jacobians(F)
        Q = sampler.q(F)
        np.testing.assert_array_equal(Q[:, 0], 0.7)
        np.testing.assert_array_equal(Q[:, 1:], F)
        np.testing.assert_allclose(sampler.tips(Q), tip, atol=1e-15)
        for i, q in enumerate(Q):
            kin = robot.kinematics(xi, q)
            np.testing.assert_allclose(J[i], kin.J, atol=1e-12)
            np.testing.assert_allclose(H[i], kin.H_bm, atol=1e-12)
            np.testing.assert_allclose(tip[i], robot.tip_position(xi, q), atol=1e-15)
    moved = Sampler(robot, np.zeros(3), free, xi=[0.01]).tips(Q)
    assert np.max(np.abs(moved - rest.tips(Q))) > 1e-3  # the base is not ignored


def test_true_runs():
    mask = np.array([0, 1, 1, 0, 1, 0, 1, 1, 1], dtype=bool)
    assert true_runs(mask, 2) == [slice(1, 3), slice(6, 9)]
    assert true_runs(mask, 1) == [slice(1, 3), slice(4, 5), slice(6, 9)]
    assert true_runs(np.zeros(4, dtype=bool), 1) == []


def test_zero_curves_are_moved_onto_the_zero_set():
    """A circle of radius 0.5 through a coarse grid: every vertex on it, to rounding."""
    xs, ys = np.linspace(-1.0, 1.0, 21), np.linspace(-1.0, 1.0, 17)
    X, Y = np.meshgrid(xs, ys)

    def f(P):
        return np.sum(P * P, axis=1) - 0.25

    (curve,) = zero_curves(xs, ys, X**2 + Y**2 - 0.25, f)
    assert len(curve) > 20
    np.testing.assert_allclose(np.linalg.norm(curve, axis=1), 0.5, atol=1e-12)


def test_through_points_puts_a_crossing_back_on_its_chord():
    h = np.array([0.1, 0.1])
    chord = np.array([[0.0, 0.0], [0.1, 0.1], [0.2, 0.2]])
    near, far = np.array([0.05, 0.06]), np.array([0.05, 0.5])
    (out,) = through_points([chord], np.array([near, far]), h)
    np.testing.assert_array_equal(out, [chord[0], near, chord[1], chord[2]])
    assert through_points([chord], np.empty((0, 2)), h)[0] is chord


def test_find_zeros_refines_points_and_traces_curves():
    xs = ys = np.linspace(-1.0, 1.0, 41)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1)
    lo, hi, h = np.array([-1.0, -1.0]), np.array([1.0, 1.0]), np.array([0.05, 0.05])
    periodic = np.array([False, False])
    p0 = np.array([0.123, -0.456])  # off the grid nodes

    def point(F):
        return F - p0

    def line(F):  # zero on y = x / 2, residual Jacobian of rank one
        d = F[:, 0] - 2.0 * F[:, 1]
        return np.column_stack((d, 3.0 * d))

    for residual in (point, line):
        values = np.sum(residual(grid.reshape(-1, 2)) ** 2, axis=1).reshape(41, 41)
        points, curves = find_zeros(grid, values, residual, lo, hi, h, periodic)
        if residual is point:
            assert curves == [] and np.allclose(points, [p0], atol=1e-12)
        else:
            assert len(points) == 0 and len(curves) == 1
            (C,) = curves
            np.testing.assert_allclose(C[:, 0], 2.0 * C[:, 1], atol=1e-9)
            assert np.ptp(C[:, 0]) > 1.9  # from one edge of the grid to the other


def test_limit_edges_and_full_turns():
    xs, ys = np.linspace(-1.0, 1.0, 5), np.linspace(-math.pi, math.pi, 7)
    edges = limit_edges(xs, ys, [(-1.0, 1.0), (-math.pi, math.pi)], np.array([True, False]))
    assert [E.shape for E in edges] == [(7, 2)] * 2 + [(5, 2)] * 2
    np.testing.assert_array_equal(edges[0][:, 0], -1.0)
    np.testing.assert_array_equal(edges[3][:, 1], math.pi)
    full = limit_edges(xs, ys, [(-1.0, 1.0), (-math.pi, math.pi)], np.array([False, True]))
    assert len(full) == 2  # a full turn has no edge: the edges of the first joint only


def test_view_limits_show_every_map_and_the_reference(fig2):
    (x0, x1), (y0, y1) = view_limits([fig2[0]], None)
    P = np.concatenate([*fig2[0].boundary, *fig2[0].algorithmic, fig2[0].kinematic])
    lo, hi = P.min(axis=0), P.max(axis=0)
    pad = 0.05 * np.max(hi - lo)
    assert (x0, x1, y0, y1) == pytest.approx((lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad))
    far = np.array([[5.0, -4.0]])
    (_, x1), (y0, _) = view_limits([fig2[0]], far)
    assert x1 > 5.0 and y0 < -4.0


def test_counts_in_words(fig2):
    assert plural(1, "map") == "1 map" and plural(0, "map") == "0 maps"
    assert counts_text(fig2[0]) == (
        f"{len(fig2[0].algorithmic)} algorithmic curves "
        f"({sum(len(c) for c in fig2[0].algorithmic)} points), 1 kinematic point, "
        f"{len(fig2[0].boundary)} boundary curves"
    )


def test_a_recording_needs_a_map(tmp_path):
    with pytest.raises(SingularityMapError, match="write_map_recording: expected at least one map"):
        write_map_recording(tmp_path / "none.rrd", [], None, "none")


def test_ctrl_c_in_the_simulation_stops_the_command(tmp_path, monkeypatch, capsys):
    """A Ctrl-C in the simulation that gives the joint path stops ``trep-pin singularities``
    (exit 130) instead of mapping the part of the path run so far as if it were the path."""
    from trep_pin.cli import main
    from trep_pin.simulation import Simulator

    step = Simulator.step

    def ctrl_c(self, *args, **kwargs):
        if self.t >= 0.1:
            raise KeyboardInterrupt
        return step(self, *args, **kwargs)

    monkeypatch.setattr(Simulator, "step", ctrl_c)
    recipe = ROOT / "recipes" / "trep_r_pinv_sc.yaml"
    code = main(["singularities", str(recipe), "--out", str(tmp_path / "s"), "--resolution", "41"])
    assert code == 130
    assert "trep-pin: interrupted" in capsys.readouterr().err
    assert not (tmp_path / "s" / "singularities.json").exists()
