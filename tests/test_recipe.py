"""Recipes: the shipped ones load, and bad input fails with file, key and expectation."""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trep_pin import RecipeError, ResolverError, build_experiment, load_recipe, parse_recipe
from trep_pin.convergence import ConvergenceTolerances
from trep_pin.recipe import SCHEMA
from trep_pin.recipe.yaml_loader import RecipeLoader
from trep_pin.resolvers import Exact, PinvSC

ROOT = Path(__file__).resolve().parents[1]
NAN, INF = float("nan"), float("inf")
RECIPES = sorted((ROOT / "recipes").glob("trep_r_*.yaml"))
BASE = ROOT / "recipes" / "trep_r_pinv_sc.yaml"


def write(tmp_path: Path, data: dict, name: str = "bad.yaml") -> Path:
    """A recipe in tmp_path whose URDF path still points at robots/."""
    data = dict(data)
    robot = dict(data.get("robot", {}))
    if "urdf" in robot and not Path(robot["urdf"]).is_absolute():
        robot["urdf"] = str((ROOT / "recipes" / robot["urdf"]).resolve())
    data["robot"] = robot
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def base_data() -> dict:
    return yaml.safe_load(BASE.read_text())


def edited(**changes) -> dict:
    """The base recipe with dotted keys set (value None deletes the key)."""
    data = base_data()
    for dotted, value in changes.items():
        node = data
        parts = dotted.split("__")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        if value is None:
            node.pop(parts[-1], None)
        else:
            node[parts[-1]] = value
    return data


@pytest.mark.parametrize("path", RECIPES, ids=[p.stem for p in RECIPES])
def test_shipped_recipes_build(path):
    exp = build_experiment(load_recipe(path))
    assert exp.name == path.stem
    assert exp.robot.n == 3 and exp.robot.m == 2 and exp.robot.k == 1
    np.testing.assert_allclose(np.degrees(exp.q0), [139, -53, -60])
    assert exp.simulator.control_period == pytest.approx(1e-3)
    np.testing.assert_allclose(exp.K, 10.0 * np.eye(2))
    np.testing.assert_allclose(exp.G_b, [[10.0]])
    # the paper's circle: radius 0.08 m in 6 s, starting at the tip
    assert exp.path.radius == pytest.approx(0.08) and exp.path.duration == pytest.approx(6.0)
    p0 = exp.robot.tip_position(exp.xi0, exp.q0)
    np.testing.assert_allclose(exp.path.sample(0.0)[0], p0, atol=1e-12)
    np.testing.assert_allclose(exp.path.centre, p0 - [0.08, 0.0], atol=1e-12)


def test_stiffness_and_damping_default_to_urdf_and_can_be_overridden(tmp_path):
    exp = build_experiment(load_recipe(BASE))
    assert exp.robot.K_b[0, 0] == 191.0 and exp.robot.D_b[0, 0] == 0.33
    data = edited(robot__base__stiffness=250.0, robot__base__damping=0.5)
    exp = build_experiment(load_recipe(write(tmp_path, data)))
    assert exp.robot.K_b[0, 0] == 250.0 and exp.robot.D_b[0, 0] == 0.5
    assert exp.simulator._kp[0] == 250.0  # the simulator uses the override too


def test_resolver_parameters_reach_the_resolver():
    exp = build_experiment(load_recipe(BASE))
    assert isinstance(exp.resolver, PinvSC)
    assert exp.resolver.mode == "damped" and exp.resolver.lam == pytest.approx(3e-5)
    exp = build_experiment(load_recipe(ROOT / "recipes" / "trep_r_pinv_sc_constant.yaml"))
    assert exp.resolver.mode == "constant" and exp.resolver.b_b == pytest.approx(-5000.0)
    assert isinstance(
        build_experiment(load_recipe(ROOT / "recipes" / "trep_r_exact.yaml")).resolver, Exact
    )


def test_yaml_numbers_without_signed_exponent_are_numbers(tmp_path):
    # PyYAML alone would read 3.0e-5 as a float but 3.0e4 as the string "3.0e4"
    text = BASE.read_text().replace("lam: 3.0e-5", "lam: 3.0e4")
    text = text.replace("../robots", str(ROOT / "robots"))
    recipe = parse_recipe(text, "x.yaml")
    assert recipe.data["resolver"]["params"]["lam"] == 3.0e4


def test_yaml_integers_are_decimal_as_in_yaml_1_2():
    """YAML 1.1 (PyYAML) reads -053 as octal (-43) and 10:00 as base 60 (600): a start of
    [139, -053, -060] deg ran at -43 and -48 deg, a gain 10:00 at 600, silently."""
    from trep_pin.recipe import load_yaml

    assert load_yaml("[139, -053, -060, 0o10, 0x1F, 1_000, +7]") == [139, -53, -60, 8, 31, 1000, 7]
    assert load_yaml("[10:00, 190:20:30.15]") == ["10:00", "190:20:30.15"]  # strings, refused
    text = BASE.read_text().replace("../robots", str(ROOT / "robots"))
    start = parse_recipe(text.replace("q_deg: [139, -53, -60]", "q_deg: [139, -053, -060]"))
    assert start.data["initial"]["q_deg"] == [139, -53, -60]
    with pytest.raises(RecipeError, match=r"gains.K: expected .*got '10:00'"):
        parse_recipe(re.sub(r"\n  K: [^\n]*", "\n  K: 10:00", text, count=1), "x.yaml")


def test_overrides_revalidate():
    recipe = load_recipe(BASE).with_overrides({"gains.g_b": 5.0, "simulation.substeps": 8})
    exp = build_experiment(recipe)
    assert exp.G_b[0, 0] == 5.0 and exp.simulator.substeps == 8
    with pytest.raises(RecipeError, match=r"gains\.gb: unknown key"):
        load_recipe(BASE).with_overrides({"gains.gb": 5.0})


@pytest.mark.parametrize("path", sorted((ROOT / "recipes").rglob("*.yaml")), ids=lambda p: p.stem)
def test_overrides_are_written_and_read_as_pythons_yaml_would(path):
    """with_overrides writes its text and reads it back with libyaml where PyYAML has it:
    Python's YAML reads from that text what it reads from its own (libyaml wraps long
    strings elsewhere), and parse_recipe the same recipe."""
    tricky = {
        "name": "x_1e4",
        "description": "1e4, yes, null, ~, 'quoted' \"too\", é, # not a comment: [1, {a: b}]\n2nd",
        "simulation.duration": 2.5,
    }
    recipe = load_recipe(path).with_overrides(tricky)
    raw = yaml.load(recipe.text, Loader=RecipeLoader)
    assert raw == recipe.raw
    assert yaml.load(yaml.safe_dump(raw, sort_keys=False), Loader=RecipeLoader) == raw
    again = parse_recipe(recipe.text, recipe.source)
    assert (again.raw, again.data) == (recipe.raw, recipe.data)
    assert recipe.data["description"] == tricky["description"]
    assert recipe.data["simulation"]["duration"] == 2.5
    # a string that YAML 1.2 numbers, unlike YAML 1.1's, would read as a number
    assert load_recipe(path).with_overrides({"description": "3.0e4"}).data["description"] == "3.0e4"


def test_initial_q_by_joint_name(tmp_path):
    data = edited(initial__q_deg={"joint1": 139, "joint2": -53, "joint3": -60})
    exp = build_experiment(load_recipe(write(tmp_path, data)))
    np.testing.assert_allclose(exp.q0, np.radians([139, -53, -60]))
    data = edited(initial__q_deg=None, initial__q=[math.radians(a) for a in (139, -53, -60)])
    exp2 = build_experiment(load_recipe(write(tmp_path, data, "rad.yaml")))
    np.testing.assert_allclose(exp2.q0, exp.q0)


def test_a_prismatic_arm_joint_takes_its_start_in_metres_not_degrees(tmp_path):
    """``initial.q_deg`` of an arm with a prismatic joint: the length was read as degrees and
    multiplied by pi/180, a start 57x off, silently; refused, naming the joint.  In
    ``initial.q`` it is metres, and a start past its range says so in mm, not degrees."""
    text = (ROOT / "robots" / "trep_r.urdf").read_text()
    old = '<joint name="joint3" type="revolute">'
    head, tail = text.split(old)
    tail = tail.replace('<axis xyz="0 0 1"/>', '<axis xyz="1 0 0"/>', 1)
    (tmp_path / "slider.urdf").write_text(head + '<joint name="joint3" type="prismatic">' + tail)
    data = edited(robot__urdf=str(tmp_path / "slider.urdf"))
    data["initial"] = {"q_deg": [139, -53, 0.01]}
    with pytest.raises(RecipeError) as info:
        build_experiment(load_recipe(write(tmp_path, data)))
    assert info.value.key == "initial.q_deg"
    assert "arm joint ['joint3'] is prismatic (a length, not an angle)" in str(info.value)
    data["initial"] = {"q": [math.radians(139), math.radians(-53), 0.01]}
    exp = build_experiment(load_recipe(write(tmp_path, data, "m.yaml")))
    assert exp.q0[2] == 0.01  # metres, as given
    data["initial"] = {"q": [math.radians(139), math.radians(-53), 3.0]}
    with pytest.raises(RecipeError, match=r"joint3 = 3000\.00 mm not in \[-2618\.00 mm, 2618"):
        build_experiment(load_recipe(write(tmp_path, data, "far.yaml")))


# --- bad input: (changes to the base recipe, key named in the message, expectation) ---
BAD = {
    "unknown top-level key": ({"gainz": {"K": 1}}, "gainz", "unknown key"),
    "unknown nested key": (
        {"simulation__servo__bandwith": 100},
        r"simulation\.servo\.bandwith",
        "unknown key",
    ),
    "wrong type": ({"simulation__duration": "long"}, r"simulation\.duration", "expected a number"),
    "bool for number": ({"gains__K": True}, r"gains\.K", "expected"),
    "missing section": ({"path": None}, "path", "missing section"),
    "missing required key": ({"robot__task__frame": None}, r"robot\.task\.frame", "missing"),
    "missing URDF": ({"robot__urdf": "/nonexistent/robot.urdf"}, r"robot\.urdf", "not found"),
    "URDF a folder": ({"robot__urdf": "."}, r"robot\.urdf", "is a folder; expected a URDF file"),
    "joint does not exist": ({"robot__base__joints": ["base_y"]}, r"robot\.base\.joints", "base_y"),
    "joint twice": ({"robot__base__joints": ["base_x"] * 2}, r"robot\.base\.joints", "twice"),
    "base starts beyond its range": ({"initial__xi": [0.2]}, r"initial\.xi", "unreachable start"),
    "offset beyond the range": (
        {"initial__xi_offset": [-1.0]},
        r"initial\.xi_offset",
        r"base_x starts at -1, outside its range \[-0\.05, 0\.05\]",
    ),
    "frame does not exist": ({"robot__task__frame": "gripper"}, r"robot\.task\.frame", "gripper"),
    "frame the arm does not move": (
        {"robot__task__frame": "world"},
        r"robot\.task\.frame",
        "no arm joint moves task frame 'world' along x, y",
    ),
    "axis the arm cannot move": (
        {"robot__task__axes": ["x", "z"]},
        r"robot\.task\.axes",
        r"no arm joint moves task frame 'tip' along z \(J has rank 1 of 2",
    ),
    "bad axis": ({"robot__task__axes": ["x", "w"]}, r"robot\.task\.axes", "'x', 'y', 'z'"),
    "unknown resolver": ({"resolver__name": "magic"}, r"resolver\.name", "pinv_sc"),
    "a resolver file without its class": (
        {"resolver__name": "mine.py"},
        r"resolver\.name",
        "expected the file and the name in it, 'mine.py:Name'",
    ),
    "rest of the wrong length, unused": (
        {"resolver__params": {"rest": [1, 2]}},
        r"resolver\.params",
        "rest: expected 3 finite joint values",
    ),
    "rest not numbers": (
        {"resolver__params": {"rest": [1, 2, "a"]}},
        r"resolver\.params",
        "rest: expected 3 finite joint values",
    ),
    "compared resolver's unknown parameter": (
        {"compare": {"resolvers": ["pinv", {"name": "pinv_sc", "params": {"zz": 1}}]}},
        r"compare\.resolvers\[1\]\.params",
        "no parameter 'zz'",
    ),
    "unknown resolver parameter": (
        {"resolver__params": {"mode": "damped", "lamda": 1.0}},
        r"resolver\.params",
        "lamda",
    ),
    "bad resolver mode": (
        {"resolver__params": {"mode": "sometimes"}},
        r"resolver",
        "mode must be one of",
    ),
    "b_b twice": ({"gains__b_b": 1.0, "resolver__params": {"b_b": 2.0}}, r"gains\.b_b", "twice"),
    # the user wrote gains.b_b, not resolver.params: the error names it
    "b_b for pinv": (
        {"gains__b_b": 1.0, "resolver__name": "pinv", "resolver__params": None},
        r"gains\.b_b",
        "Pinv.. takes no arguments .gains.b_b is a parameter of",
    ),
    "path type": ({"path__type": "spiral"}, r"path\.type", "'arc', 'line' or 'hold'"),
    "key of another path type": (
        {"path__end": [0.1, 0.2]},
        r"path\.end",
        "not used by a 'arc' path",
    ),
    "negative radius": ({"path__radius": -0.08}, r"path\.radius", "positive"),
    "bad direction": ({"path__direction": "up"}, r"path\.direction", "'ccw' or 'cw'"),
    "q wrong length": (
        {"initial__q_deg": [139, -53]},
        r"initial\.q_deg",
        "a list of 3 numbers .* got \\[139, -53\\]",
    ),
    "q unknown joint": (
        {"initial__q_deg": {"joint1": 1, "joint9": 2, "joint3": 3}},
        r"initial\.q_deg",
        "joint9",
    ),
    "q and q_deg": ({"initial__q": [1, 2, 3]}, r"initial\.q_deg", "not both"),
    "start outside limits": ({"initial__q_deg": [139, -53, -175]}, r"initial", "unreachable start"),
    "path away from the tip": ({"path__centre": [0.5, 0.5]}, "path", "unreachable start"),
    "path beyond reach": ({"path__radius": 0.25}, r"path", "unreachable path: at t = "),
    "K wrong shape": ({"gains__K": [1, 2, 3]}, r"gains\.K", "2x2"),
    "g_b wrong shape": ({"gains__g_b": [[1, 0], [0, 1]]}, r"gains\.g_b", "1x1"),
    "integrator": ({"simulation__integrator": "euler"}, r"simulation\.integrator", "rk4"),
    "equilibrium": ({"simulation__equilibrium": "moving"}, r"simulation\.equilibrium", "track"),
    "zero substeps": ({"simulation__substeps": 0}, r"simulation\.substeps", ">= 1"),
    "negative stiffness": ({"robot__base__stiffness": -1.0}, r"robot\.base\.stiffness", "negative"),
    "negative deflection limit": (
        {"simulation__limits__max_deflection": -1.0},
        r"simulation\.limits\.max_deflection",
        r"expected > 0, got -1",
    ),
    "zero deflection limit": (
        {"simulation__limits__max_deflection": 0.0},
        r"simulation\.limits\.max_deflection",
        r"expected > 0, got 0",
    ),
    "negative velocity factor": (
        {"simulation__limits__max_velocity_factor": -3.0},
        r"simulation\.limits\.max_velocity_factor",
        r"expected > 0, got -3",
    ),
}


_SWEEP = {"parameters": {"gains.g_b": {"values": [1.0]}}}
#: Every tolerance of the convergence check (recipe validity.convergence), floor included.
_TOLERANCES = (*ConvergenceTolerances().figures(), "floor")
_LINE = {"type": "line", "end": [0.0, 0.2], "duration": 6.0}
#: (what, changes taken at the edge of a check, changes just past it, the key refused there)
EDGES = [
    ("arc radius", {"path__radius": 1e-9}, {"path__radius": 0.0}, "path.radius"),
    ("arc without radius", {}, {"path__radius": None}, "path.radius"),
    ("line without end", {"path": _LINE}, {"path": {**_LINE, "end": None}}, "path.end"),
    ("path timing", {"path__timing": "linear"}, {"path__timing": "constant"}, "path.timing"),
    ("path duration", {"path__duration": 1e-3}, {"path__duration": 0.0}, "path.duration"),
    ("run duration", {"simulation__duration": 1e-3}, {"simulation__duration": 0.0},
     "simulation.duration"),
    ("control period", {"simulation__control_period": 1e-4},
     {"simulation__control_period": 0.0}, "simulation.control_period"),
    ("substeps", {"simulation__substeps": 1}, {"simulation__substeps": 0}, "simulation.substeps"),
    ("substeps word", {"simulation__substeps": "auto"}, {"simulation__substeps": "two"},
     "simulation.substeps"),
    ("max_steps", {"simulation__max_steps": 8000}, {"simulation__max_steps": 7999},
     "simulation.duration"),  # 8 s at 1 ms; too long at the default period too
    ("max_steps, the period", {"simulation__control_period": 5e-4, "simulation__max_steps": 16000},
     {"simulation__control_period": 5e-4, "simulation__max_steps": 15999},
     "simulation.control_period"),  # 8 000 steps at the default period: the period's
    ("max_steps of one",
     {"simulation__duration": 1e-3, "path__duration": 1e-3, "simulation__max_steps": 1},
     {"simulation__duration": 1e-3, "path__duration": 1e-3, "simulation__max_steps": 0},
     "simulation.max_steps"),
    ("max_physics_steps", {"simulation__substeps": 2, "simulation__max_physics_steps": 16000},
     {"simulation__substeps": 3, "simulation__max_physics_steps": 16000}, "simulation.substeps"),
    ("max_physics_steps of one", {"simulation__duration": 1e-3, "simulation__max_physics_steps": 1},
     {"simulation__duration": 1e-3, "simulation__max_physics_steps": 0},
     "simulation.max_physics_steps"),
    ("period beyond the run", {"simulation__duration": 0.5, "simulation__control_period": 0.5},
     {"simulation__duration": 0.5, "simulation__control_period": 0.6}, "simulation.control_period"),
    ("path steps", {"simulation__max_steps": 8000, "path__duration": 8.0},
     {"simulation__max_steps": 8000, "path__duration": 8.0005}, "path.duration"),
    ("max_steps, a tie at the default period",
     {"simulation__control_period": 5e-4, "simulation__max_steps": 16000},
     {"simulation__control_period": 5e-4, "simulation__max_steps": 8000},
     "simulation.control_period"),  # 8 s at 1 ms is 8 000 steps, not more: the period's
    ("auto substeps count as one",
     {"simulation__substeps": "auto", "simulation__max_physics_steps": 8000},
     {"simulation__substeps": "auto", "simulation__max_physics_steps": 7999},
     "simulation.substeps"),
    ("noise seed above zero", {"simulation__sensor_noise__seed": 1},
     {"simulation__sensor_noise__seed": -1}, "simulation.sensor_noise.seed"),
    ("noise above zero", {"simulation__sensor_noise__deflection": 1e-4},
     {"simulation__sensor_noise__deflection": -1e-12}, "simulation.sensor_noise.deflection"),
    ("saturation share past one", {"validity__saturation_fraction": 0.5},
     {"validity__saturation_fraction": 1.5}, "validity.saturation_fraction"),
    *[(f"small {k}", {f"simulation__limits__{k}": 1e-9}, {f"simulation__limits__{k}": 0.0},
       f"simulation.limits.{k}") for k in ("max_deflection", "max_velocity_factor")],
    *[(f"negative {key}", {}, {key.replace(".", "__"): -1.0}, key)
      for key in ("path.duration", "simulation.duration", "simulation.control_period",
                  "simulation.servo.bandwidth", "simulation.end_stops.bandwidth",
                  *[f"validity.{k}" for k in ("tracking_error", "orientation_error",
                                             "tracking_time", "limit_band")],
                  *[f"validity.convergence.{k}" for k in _TOLERANCES])],
    ("start tolerance", {"simulation__start_tolerance": 0.0},
     {"simulation__start_tolerance": -1e-9}, "simulation.start_tolerance"),
    ("servo bandwidth", {"simulation__servo__bandwidth": 1e-9},
     {"simulation__servo__bandwidth": 0.0}, "simulation.servo.bandwidth"),
    ("servo damping", {"simulation__servo__damping_ratio": 1e-9},
     {"simulation__servo__damping_ratio": 0.0}, "simulation.servo.damping_ratio"),
    ("stop bandwidth", {"simulation__end_stops__bandwidth": 1e-9},
     {"simulation__end_stops__bandwidth": 0.0}, "simulation.end_stops.bandwidth"),
    ("stop damping", {"simulation__end_stops__damping_ratio": 0.0},
     {"simulation__end_stops__damping_ratio": -1e-9}, "simulation.end_stops.damping_ratio"),
    ("noise seed", {"simulation__sensor_noise__seed": 0},
     {"simulation__sensor_noise__seed": -1}, "simulation.sensor_noise.seed"),
    ("sweep seed", {"sweep": {**_SWEEP, "seed": 0}}, {"sweep": {**_SWEEP, "seed": -1}},
     "sweep.seed"),
    ("noise", {"simulation__sensor_noise__deflection": 0.0},
     {"simulation__sensor_noise__deflection": -1e-12}, "simulation.sensor_noise.deflection"),
    *[(f"validity {k}", {f"validity__{k}": 1e-12}, {f"validity__{k}": 0.0}, f"validity.{k}")
      for k in ("tracking_error", "orientation_error", "tracking_time", "limit_band")],
    ("saturation share", {"validity__saturation_fraction": 0.0},
     {"validity__saturation_fraction": -1e-9}, "validity.saturation_fraction"),
    ("saturation share below one", {"validity__saturation_fraction": 0.999},
     {"validity__saturation_fraction": 1.0}, "validity.saturation_fraction"),
    *[(f"convergence {k}", {f"validity__convergence__{k}": 1e-12, "validity__convergence__check": True},
       {f"validity__convergence__{k}": 0.0}, f"validity.convergence.{k}")
      for k in _TOLERANCES],
]  # fmt: skip


@pytest.mark.parametrize(("what", "taken", "refused", "key"), EDGES, ids=[e[0] for e in EDGES])
def test_each_value_check_takes_its_edge_and_refuses_just_past_it(
    tmp_path, what, taken, refused, key
):
    """Every check of recipe/checks.py at its boundary: the value on it loads, the next one
    past it is refused at its key (a check moved by one, or its comparison flipped, fails)."""
    load_recipe(write(tmp_path, edited(**taken), "taken.yaml"))
    with pytest.raises(RecipeError) as info:
        load_recipe(write(tmp_path, edited(**refused)))
    assert info.value.key == key, str(info.value)


def test_a_path_longer_than_max_steps_says_how_many_periods_it_is(tmp_path):
    changes = {"simulation__duration": 0.01, "simulation__max_steps": 10, "path__duration": 0.0125}
    with pytest.raises(RecipeError, match=r"a path of 0.0125 s is 12.5 control periods of 0.001 s"):
        load_recipe(write(tmp_path, edited(**changes)))


@pytest.mark.parametrize("changes,key,expect", BAD.values(), ids=BAD.keys())
def test_bad_recipe_names_file_key_and_expectation(tmp_path, changes, key, expect):
    path = write(tmp_path, edited(**changes))
    with pytest.raises(RecipeError) as info:
        build_experiment(load_recipe(path))
    msg = str(info.value)
    assert msg.startswith(str(path)), msg
    assert info.value.key.startswith(key.replace("\\", "").split(".")[0]), msg
    assert re.search(key, msg), msg
    assert re.search(expect, msg), msg


@pytest.mark.parametrize(
    "name, expect",
    [
        (".", "'.': it is '.', the folder itself"),
        ("", "'': it is empty"),
        ("../../x", "'../../x': it contains '/'"),
        ("/abs/run", "'/abs/run': it is an absolute path"),
        (".hidden", "'.hidden': it starts with '.'"),
        ("a.incomplete", "'a.incomplete': it ends with '.incomplete'"),
    ],
)
def test_name_must_be_a_folder_name(tmp_path, name, expect):
    path = write(tmp_path, edited(name=name))
    with pytest.raises(RecipeError) as err:
        load_recipe(path)
    assert (err.value.source, err.value.key) == (str(path), "name")
    assert f"name: {expect}" in str(err.value) and "expected a folder name" in str(err.value)
    # the name a file gives when the recipe has none is checked alike
    nameless = write(tmp_path, edited(name=None), name="..yaml")
    with pytest.raises(RecipeError, match=r"name: not given, and the file name gives '\.'"):
        load_recipe(nameless)


def test_not_yaml_and_not_a_mapping(tmp_path):
    p = tmp_path / "broken.yaml"
    p.write_text("robot: [unclosed\n")
    with pytest.raises(RecipeError, match=r"broken\.yaml: recipe: not valid YAML"):
        load_recipe(p)
    # one line, at its line and column (the parser's text named '<unicode string>')
    p.write_text("name: x\nrobot:\n\turdf: a\n")
    with pytest.raises(RecipeError) as info:
        load_recipe(p)
    assert "not valid YAML: line 3, column 1: found character '\\t'" in str(info.value)
    assert "\n" not in str(info.value) and "<unicode string>" not in str(info.value)
    p.write_text("- just\n- a list\n")
    with pytest.raises(RecipeError, match=r"recipe: expected a mapping"):
        load_recipe(p)
    with pytest.raises(RecipeError, match=r"missing\.yaml: recipe: cannot read the file"):
        load_recipe(tmp_path / "missing.yaml")


def test_resolver_by_file_path_relative_to_recipe(tmp_path):
    (tmp_path / "mine.py").write_text(
        "from trep_pin import Resolver, Resolution\n"
        "from trep_pin.resolvers import pinv_apply\n"
        "class Half(Resolver):\n"
        "    def __init__(self, scale=0.5):\n"
        "        self.scale = scale\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        return Resolution(self.scale * pinv_apply(kin.J, v_ref))\n"
    )
    data = edited(resolver={"name": "mine.py:Half", "params": {"scale": 0.25}})
    exp = build_experiment(load_recipe(write(tmp_path, data)))
    assert type(exp.resolver).__name__ == "Half" and exp.resolver.scale == 0.25
    data = edited(resolver={"name": "nothere.py:Half"})
    with pytest.raises(RecipeError, match=r"resolver\.name: .*nothere\.py not found"):
        build_experiment(load_recipe(write(tmp_path, data, "b.yaml")))
    data = edited(resolver={"name": "mine.py:Missing"})
    with pytest.raises(RecipeError, match=r"resolver\.name: .*has no 'Missing'"):
        build_experiment(load_recipe(write(tmp_path, data, "c.yaml")))


def test_resolver_by_import_path(tmp_path, monkeypatch):
    pkg = tmp_path / "lab_resolvers"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "damped.py").write_text(
        "from trep_pin import Resolver, Resolution\n"
        "from trep_pin.resolvers import pinv_apply\n"
        "class Scaled(Resolver):\n"
        "    def __init__(self, scale=1.0):\n"
        "        self.scale = scale\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        return Resolution(self.scale * pinv_apply(kin.J, v_ref))\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    for spec in ("lab_resolvers.damped:Scaled", "lab_resolvers.damped.Scaled"):
        data = edited(resolver={"name": spec, "params": {"scale": 0.5}})
        exp = build_experiment(load_recipe(write(tmp_path, data)))
        assert type(exp.resolver).__name__ == "Scaled" and exp.resolver.scale == 0.5
    data = edited(resolver={"name": "lab_resolvers.nothere:Scaled"})
    with pytest.raises(
        RecipeError, match=r"resolver\.name: .*cannot import module 'lab_resolvers\.nothere'"
    ):
        build_experiment(load_recipe(write(tmp_path, data)))


def test_equilibrium_mode_reaches_the_experiment():
    recipe = load_recipe(ROOT / "recipes" / "vertical_3r_pinv_sc.yaml")
    assert build_experiment(recipe).equilibrium == "track"  # the default
    start = recipe.with_overrides({"simulation.equilibrium": "start"})
    assert build_experiment(start).equilibrium == "start"


# ------------------------------------------------------ numbers: finite, integers, sizes
NOT_FINITE = {
    "nan start tolerance": ({"simulation__start_tolerance": NAN}, "simulation.start_tolerance"),
    "nan start angle": ({"path__start_angle_deg": NAN}, "path.start_angle_deg"),
    "nan sweep": ({"path__sweep_deg": NAN}, "path.sweep_deg"),
    "inf bandwidth": ({"simulation__servo__bandwidth": INF}, "simulation.servo.bandwidth"),
    "inf radius": ({"path__radius": INF}, "path.radius"),
    "inf duration": ({"simulation__duration": INF}, "simulation.duration"),
    "nan in a list": ({"initial__q_deg": [139, NAN, -60]}, r"initial.q_deg[1]"),
    "inf in resolver params": (
        {"resolver__params": {"mode": "damped", "lam": INF}},
        "resolver.params.lam",
    ),
    "-inf in a limit": ({"simulation__limits": {"max_deflection": -INF}}, "simulation.limits"),
    "integer beyond floats": ({"gains__K": 10**400}, "gains.K"),
}


@pytest.mark.parametrize("changes,key", NOT_FINITE.values(), ids=NOT_FINITE.keys())
def test_numbers_that_are_not_finite_are_refused_at_their_key(tmp_path, changes, key):
    path = write(tmp_path, edited(**changes))
    with pytest.raises(RecipeError) as info:
        load_recipe(path)
    assert info.value.source == str(path)
    assert info.value.key.startswith(key), str(info.value)
    assert "expected a finite number" in str(info.value) or "below 1.8e308" in str(info.value)


def test_inf_means_no_limit_only_in_the_limits(tmp_path):
    data = edited(simulation__limits={"max_deflection": INF, "max_velocity_factor": INF})
    exp = build_experiment(load_recipe(write(tmp_path, data)))
    assert exp.limits.max_deflection == INF and exp.limits.max_velocity_factor == INF
    with pytest.raises(RecipeError, match=r"simulation\.limits\.max_deflection: .*got nan"):
        load_recipe(write(tmp_path, edited(simulation__limits={"max_deflection": NAN})))


INTEGERS = {
    "noise seed": (
        {"simulation__sensor_noise": {"deflection": 0.0, "seed": -1}},
        "simulation.sensor_noise.seed",
        "an integer >= 0",
    ),
    "sweep seed": ({"sweep": {"seed": -3}}, "sweep.seed", "an integer >= 0"),
    "max steps": ({"simulation__max_steps": 0}, "simulation.max_steps", ">= 1"),
    "substeps as float": ({"simulation__substeps": 1e9}, "simulation.substeps", "an integer"),
}


@pytest.mark.parametrize("changes,key,expect", INTEGERS.values(), ids=INTEGERS.keys())
def test_integer_keys_are_checked_at_load(tmp_path, changes, key, expect):
    with pytest.raises(RecipeError) as info:
        load_recipe(write(tmp_path, edited(**changes)))  # load alone, as trep-pin check does
    assert info.value.key == key and expect in str(info.value), str(info.value)


STEPS = {
    "1e308 s": ({"simulation__duration": 1e308}, "simulation.duration", "simulation.max_steps"),
    "1e5 s": ({"simulation__duration": 1e5}, "simulation.duration", "1e+08 control steps"),
    "1e-12 s period": (
        {"simulation__control_period": 1e-12},
        "simulation.control_period",
        "simulation.max_steps = 200000",
    ),
    "period past the run": (
        {"simulation__control_period": 20.0},
        "simulation.control_period",
        "longer than the run",
    ),
    "1e9 substeps": (
        {"simulation__substeps": 10**9},
        "simulation.substeps",
        "simulation.max_physics_steps",
    ),
    "long path": ({"path__duration": 1e9}, "path.duration", "simulation.max_steps"),
}


@pytest.mark.parametrize("changes,key,expect", STEPS.values(), ids=STEPS.keys())
def test_runs_that_cannot_fit_are_refused_stating_the_limit(tmp_path, changes, key, expect):
    with pytest.raises(RecipeError) as info:
        load_recipe(write(tmp_path, edited(**changes)))
    assert info.value.key == key and expect in str(info.value), str(info.value)


def test_raising_the_limits_lets_a_long_run_through(tmp_path):
    data = edited(simulation__duration=400.0)  # 400 000 steps
    with pytest.raises(RecipeError, match="max_steps"):
        load_recipe(write(tmp_path, data))
    data["simulation"]["max_steps"] = 400_000
    recipe = load_recipe(write(tmp_path, data))  # not run: checked only
    assert round(recipe.data["simulation"]["duration"] / 1e-3) == 400_000
    data["simulation"]["substeps"] = 10
    with pytest.raises(RecipeError, match=r"substeps: .*4e\+06 physics steps"):
        load_recipe(write(tmp_path, data))


# ------------------------------------------------------ the YAML document
def bomb(levels: int = 9) -> str:
    """A flow list whose aliases expand to 10**levels numbers (a billion laughs)."""
    items = ["&a0 [" + ", ".join(["1"] * 10) + "]"]
    items += [f"&a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, levels)]
    return "[" + ", ".join(items) + "]"


def test_an_alias_bomb_in_a_list_value_is_refused_at_once(tmp_path):
    text = BASE.read_text().replace("../robots", str(ROOT / "robots"))
    path = tmp_path / "bomb.yaml"
    path.write_text(text.replace("q_deg: [139, -53, -60]", f"q_deg: {bomb()}"))
    t0 = time.perf_counter()
    with pytest.raises(RecipeError) as info:
        load_recipe(path)
    assert time.perf_counter() - t0 < 1.0
    assert info.value.key.startswith("initial.q_deg[")
    assert "more than 100000 YAML values" in str(info.value)
    assert len(str(info.value)) < 500


def test_aliases_within_the_bound_still_work():
    text = BASE.read_text().replace("../robots", str(ROOT / "robots"))
    text = text.replace("q_deg: [139, -53, -60]", "q_deg: &q [139, -53, -60]")
    text += "sweep: {parameters: {initial.q_deg: {values: [*q, [139, -53, -61]]}}}\n"
    recipe = parse_recipe(text, "x.yaml")
    values = recipe.data["sweep"]["parameters"]["initial.q_deg"]["values"]
    assert values == [[139, -53, -60], [139, -53, -61]]


@pytest.mark.parametrize(
    "text,key,expect",
    [
        ("a: &a [*a]\n", "a[0]", "an alias inside the value it names"),
        ("a: " + "[" * 60 + "]" * 60 + "\n", "a[0][0]", "nested too deeply; expected at most 50"),
        ("a: " + "[" * 5000 + "]" * 5000 + "\n", "recipe", "nested too deeply"),
        ("a: 1\n" + "#" * 1_000_001 + "\n", "recipe", "at most 1000000"),
        ("a: " + "9" * 5000 + "\n", "recipe", "not valid YAML"),
    ],
    ids=["recursive alias", "deep", "deeper than the parser", "too long", "huge integer"],
)
def test_documents_past_the_bounds_are_refused(text, key, expect):
    with pytest.raises(RecipeError) as info:
        parse_recipe(text, "x.yaml")
    assert info.value.key.startswith(key) and expect in str(info.value), str(info.value)
    assert len(str(info.value)) < 1000


def test_values_in_messages_are_truncated(tmp_path):
    data = edited(description=list(range(10_000)))
    with pytest.raises(
        RecipeError, match=r"description: expected a string, got \[0, 1, .*\.\.\.\]"
    ) as info:
        load_recipe(write(tmp_path, data))
    assert len(str(info.value)) < 300


@pytest.mark.parametrize(
    "old,new,key,lines",
    [
        ("gains:\n", "gains:\n  g_b: 3.0\n", "gains.g_b", "lines 23 and 25"),
        ("resolver:\n", "name: again\nresolver:\n", "name", "lines 2 and 25"),
        ("    axes: [x, y]\n", "    axes: [x, y]\n    frame: tip\n", "robot.task.frame", "lines 10 and 12"),
        ("    mode: damped\n", "    mode: {a: 1, a: 2}\n", "resolver.params.mode.a", "line 28"),
    ],
    ids=["section", "top level", "nested", "flow mapping"],
)  # fmt: skip
def test_duplicate_keys_are_refused_naming_both_lines(tmp_path, old, new, key, lines):
    text = BASE.read_text().replace("../robots", str(ROOT / "robots"))
    assert old in text
    path = tmp_path / "twice.yaml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(RecipeError) as info:
        load_recipe(path)
    assert info.value.source == str(path) and info.value.key == key, str(info.value)
    assert f"given twice, on {lines}; keep one" in str(info.value)


def test_a_recipe_that_is_not_utf8_is_refused_with_where(tmp_path):
    text = BASE.read_text().replace("../robots", str(ROOT / "robots"))
    path = tmp_path / "latin.yaml"
    path.write_bytes(text.replace("# the paper's start", "# départ").encode("latin-1"))
    with pytest.raises(RecipeError) as info:
        load_recipe(path)
    assert info.value.key == "recipe"
    assert "not UTF-8 text: byte 0xe9 at line 13, column 34" in str(info.value)
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())  # a byte-order mark is fine
    assert load_recipe(path).name == "trep_r_pinv_sc"


# ------------------------------------------------------ gains and paths
@pytest.mark.parametrize(
    "changes,key",
    [
        ({"gains__K": -10.0}, "gains.K"),
        ({"gains__K": [10.0, -1.0]}, "gains.K"),
        ({"gains__K": [[1.0, 3.0], [3.0, 1.0]]}, "gains.K"),  # eigenvalues 4 and -2
        ({"gains__g_b": -10.0}, "gains.g_b"),
    ],
    ids=["negative", "one negative", "indefinite", "negative g_b"],
)
def test_gains_must_be_positive_semi_definite(tmp_path, changes, key):
    with pytest.raises(RecipeError) as info:
        build_experiment(load_recipe(write(tmp_path, edited(**changes))))
    assert info.value.key == key and "positive semi-definite" in str(info.value)


def test_gains_must_be_symmetric(tmp_path):
    with pytest.raises(RecipeError, match=r"gains\.K: expected a symmetric matrix"):
        build_experiment(load_recipe(write(tmp_path, edited(gains__K=[[10.0, 1.0], [0.0, 10.0]]))))
    exp = build_experiment(
        load_recipe(write(tmp_path, edited(gains__K=[[10.0, 1.0], [1.0, 10.0]])))
    )
    np.testing.assert_array_equal(exp.K, [[10.0, 1.0], [1.0, 10.0]])


@pytest.mark.parametrize(
    "changes,key",
    [
        ({"path__plane": [[], "y"]}, "path.plane"),
        ({"robot__task__axes": ["x", "y", "rz"], "path__orientation": {"type": []}}, "path.orientation.type"),
    ],
    ids=["plane", "orientation type"],
)  # fmt: skip
def test_lists_where_names_are_expected(tmp_path, changes, key):
    with pytest.raises(RecipeError) as info:  # not a TypeError: unhashable type 'list'
        build_experiment(load_recipe(write(tmp_path, edited(**changes))))
    assert info.value.key == key, str(info.value)


def test_an_arc_needs_two_position_axes(tmp_path):
    with pytest.raises(RecipeError, match=r"path\.type: an 'arc' path lies in a plane"):
        load_recipe(write(tmp_path, edited(robot__task__axes=["x"])))


def test_a_urdf_whose_links_are_not_bodies_names_the_link_or_joint(tmp_path):
    import xml.etree.ElementTree as ET

    root = ET.parse(ROOT / "robots" / "trep_r.urdf").getroot()
    for link in root.iter("link"):
        if link.get("name") in ("link3", "tip"):  # joint 3 then moves nothing
            link.find("inertial/mass").set("value", "0")
            for key in link.find("inertial/inertia").attrib:
                link.find("inertial/inertia").set(key, "0")
    urdf = tmp_path / "massless.urdf"
    urdf.write_text(ET.tostring(root, encoding="unicode"))
    with pytest.raises(RecipeError) as info:
        build_experiment(load_recipe(write(tmp_path, edited(robot__urdf=str(urdf)))))
    assert info.value.key == "robot.urdf" and "joint 'joint3' moves no mass" in str(info.value)
    next(x for x in root.iter("link") if x.get("name") == "link2").find("inertial/mass").set(
        "value", "-1"
    )
    urdf.write_text(ET.tostring(root, encoding="unicode"))
    with pytest.raises(RecipeError) as info:
        build_experiment(load_recipe(write(tmp_path, edited(robot__urdf=str(urdf)))))
    assert info.value.key == "robot.urdf" and "link 'link2': <inertial>" in str(info.value)


# ------------------------------------------------------ code that runs
MARKER_RESOLVER = """
import pathlib
pathlib.Path(__file__).with_name("imported").write_text("yes")
from trep_pin import Resolver, Resolution
from trep_pin.resolvers import pinv_apply
class Half(Resolver):
    def __init__(self, scale=0.5):
        self.scale = scale
    def solve(self, kin, v_ref, ref):
        return Resolution(self.scale * pinv_apply(kin.J, v_ref))
"""


def test_check_reads_a_resolver_file_without_running_it(tmp_path):
    (tmp_path / "mine.py").write_text(MARKER_RESOLVER)
    data = edited(resolver={"name": "mine.py:Half", "params": {"scale": 0.25}})
    path = write(tmp_path, data)
    exp = build_experiment(load_recipe(path), import_code=False)
    assert "read without running it" in repr(exp.resolver)
    assert not (tmp_path / "imported").exists()
    with pytest.raises(ResolverError, match="was not imported"):
        exp.resolver.solve(None, None, None)
    for bad, expect in (({"scale": 1, "scael": 2}, "no parameter 'scael'"),):
        data = edited(resolver={"name": "mine.py:Half", "params": bad})
        with pytest.raises(RecipeError, match=expect):
            build_experiment(load_recipe(write(tmp_path, data, "b.yaml")), import_code=False)
    data = edited(resolver={"name": "mine.py:Other"})
    with pytest.raises(RecipeError, match="defines no 'Other' at its top level"):
        build_experiment(load_recipe(write(tmp_path, data, "c.yaml")), import_code=False)
    assert not (tmp_path / "imported").exists()
    build_experiment(load_recipe(path))  # a run imports it
    assert (tmp_path / "imported").read_text() == "yes"


def test_compare_section_files_are_read_not_run_by_run_and_check(tmp_path):
    (tmp_path / "mine.py").write_text(MARKER_RESOLVER)
    data = edited(compare={"resolvers": ["pinv", {"name": "mine.py:Half", "params": {"scale": 1}}]})
    path = write(tmp_path, data)
    build_experiment(load_recipe(path))
    assert not (tmp_path / "imported").exists()
    data = edited(compare={"resolvers": ["mine.py:Missing"]})
    with pytest.raises(RecipeError, match=r"compare\.resolvers\[0\]: .*defines no 'Missing'"):
        load_recipe(write(tmp_path, data, "b.yaml"))


# --------------------------------------- property: every mutated shipped recipe ends well
SHIPPED = sorted((ROOT / "recipes").rglob("*.yaml"))
#: Recipes whose URDF is in robots/ (no example-robot-data, milliseconds to build).
LOCAL = [p for p in SHIPPED if "package://" not in p.read_text()]
EXAMPLES = int(os.environ.get("TREP_PIN_RECIPE_EXAMPLES", "60"))
ODD = [NAN, INF, -INF, 1e308, -1e308, 5e-324, 1e-300, 1e-12, 1e12, 0.0, -0.0, -1.0, 2.5,
       0, -1, 7, 2**64, 10**400, True, None, "", "x", "a,b", "two\nlines", "café",
       [], [NAN], [1.0, 2.0], {}, {"x": 1}]  # fmt: skip


def _schema_keys(schema: dict, path=()) -> list[tuple[str, ...]]:
    keys = []
    for key, spec in schema.items():
        keys += _schema_keys(spec, (*path, key)) if isinstance(spec, dict) else [(*path, key)]
    return keys


SCHEMA_KEYS = [k for k in _schema_keys(SCHEMA) if k != ("name",)]
NAMES = ["tip", "", "joint2,elbow", "new\nline", "é", "a" * 300, "../up", "0"]


def _absolute(data: dict, recipe: Path) -> dict:
    """The recipe with its URDF and resolver file named by absolute paths."""
    robot = data["robot"]
    if not str(robot["urdf"]).startswith("package://"):
        robot["urdf"] = str((recipe.parent / robot["urdf"]).resolve())
    target, colon, cls = data["resolver"]["name"].rpartition(":")
    if colon and target.endswith(".py"):
        data["resolver"]["name"] = f"{(recipe.parent / target).resolve()}:{cls}"
    return data


def _entries(node, path=()):
    """Every (path, value) of a parsed recipe: mapping entries and list items, sections too."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        yield (*path, key), value
        if isinstance(value, (dict, list)):
            yield from _entries(value, (*path, key))


def _dotted(path) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def _set(data, path, value):
    """Set (or delete) the entry at ``path``; nothing where an earlier edit removed it."""
    node = data
    with contextlib.suppress(KeyError, IndexError, TypeError):
        for p in path[:-1]:
            node = node[p]
        if value is _DELETE:
            del node[path[-1]]
        else:
            node[path[-1]] = value


_DELETE = object()


def _tree(root: Path, skip: tuple[Path, ...]) -> dict:
    """Files under ``root`` (outside ``skip`` and caches) and their modification times."""
    caches = {".git", "__pycache__", ".pytest_cache", ".ruff_cache", ".hypothesis"}
    return {
        p: p.stat().st_mtime_ns
        for p in root.rglob("*")
        if p.is_file()
        and not caches & set(p.relative_to(root).parts)
        and not any(p.is_relative_to(s) for s in skip)
    }


def _cli(args: list[str]) -> tuple[int, str, str]:
    from trep_pin.cli import main

    out, err = io.StringIO(), io.StringIO()
    with (
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
        warnings.catch_warnings(),
    ):
        warnings.simplefilter("ignore")
        rc = main(args)
    return rc, out.getvalue(), err.getvalue()


@settings(
    max_examples=EXAMPLES,
    deadline=None,  # the first example of a recipe builds its robot: no time limit per example
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(data=st.data())
def test_mutated_shipped_recipes_run_or_are_refused_with_file_and_key(data):
    """Any edit of a shipped recipe runs, or is refused: exit 2, ``<file>: <key>: ...``.

    Edits: a value replaced (types, nan and inf, huge and tiny numbers,
    strings with commas and line ends), a key added, removed or written
    twice, a name changed, the file saved as Latin-1 or UTF-16.  Mostly
    ``check``; a recipe that passes is run now and then, capped at 0.05 s
    of simulation, and must write nothing outside ``--out``.
    """
    source = data.draw(st.sampled_from(LOCAL if data.draw(st.integers(0, 9)) else SHIPPED))
    recipe = _absolute(yaml.load(source.read_text(), Loader=RecipeLoader), source)
    recipe["simulation"]["duration"] = min(recipe["simulation"]["duration"], 0.05)
    twice = data.draw(st.integers(0, 3)) == 0  # two edits: then any key may be named
    if twice:
        path, _ = data.draw(
            st.sampled_from([(p, v) for p, v in _entries(recipe) if p != ("name",)])
        )
        _set(recipe, path, data.draw(st.sampled_from(ODD)))
    kind = data.draw(st.sampled_from(["value", "value", "default", "unknown", "delete", "twice",
                                      "name", "encoding"]))  # fmt: skip
    # the name is the run folder's: names as paths are the outputs' business, not the recipe's
    entries = [(p, v) for p, v in _entries(recipe) if p != ("name",)]
    expect_key = None  # the key the message must name, where it is certain
    encoding, text = "utf-8", None
    if kind == "value":
        path, _ = data.draw(st.sampled_from(entries))
        value = data.draw(st.one_of(st.sampled_from(ODD), st.floats(), st.integers(),
                                    st.text(max_size=12)))  # fmt: skip
        _set(recipe, path, value)
        if isinstance(value, float) and math.isnan(value):
            expect_key = _dotted(path)
    elif kind == "default":  # a key the recipes leave at its default, or any other one
        path = data.draw(st.sampled_from(SCHEMA_KEYS))
        node, created = recipe, False
        for p in path[:-1]:
            created = created or not isinstance(node, dict) or p not in node
            node = node.setdefault(p, {}) if isinstance(node, dict) else {}
        value = data.draw(st.sampled_from(ODD))
        if isinstance(node, dict):
            node[path[-1]] = value
            # in a new section, its required keys are missed first
            if isinstance(value, float) and math.isnan(value) and not created:
                expect_key = _dotted(path)
    elif kind == "unknown":
        sections = [(p, v) for p, v in [((), recipe), *entries] if isinstance(v, dict)]
        path, node = data.draw(st.sampled_from(sections))
        node["bogus_key"] = 1.0
        if _dotted(path) in {"", "robot", "path", "gains", "simulation", "initial", "output"}:
            expect_key = _dotted((*path, "bogus_key"))
    elif kind == "delete":
        path, _ = data.draw(st.sampled_from(entries))
        _set(recipe, path, _DELETE)
    elif kind == "name":
        where = data.draw(st.sampled_from([("robot", "task", "frame"), ("resolver", "name"),
                                           ("description",)]))  # fmt: skip
        _set(recipe, where, data.draw(st.sampled_from(NAMES)))
    text = yaml.safe_dump(recipe, sort_keys=False, allow_unicode=True, width=10**6)
    if kind == "twice":
        lines = text.splitlines()
        scalars = [i for i, line in enumerate(lines) if re.match(r"^\s*\w+: \S", line)]
        i = data.draw(st.sampled_from(scalars))
        lines.insert(i + 1, lines[i])
        text = "\n".join(lines) + "\n"
        expect_key = "given twice"
    elif kind == "encoding":
        encoding = data.draw(st.sampled_from(["latin-1", "utf-16"]))
        text = "# réglage: ±5 %\n" + text
    if twice:
        expect_key = None
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        path = work / "recipes" / "mutated.yaml"
        path.parent.mkdir()
        path.write_bytes(text.encode(encoding))
        rc, out, err = _cli(["check", str(path)])
        assert "Traceback" not in err
        if encoding != "utf-8":
            assert rc == 2 and f"{path}: recipe: not UTF-8 text" in err, err
            return
        if rc == 2:
            prefix = f"trep-pin: error: {path}: "
            assert err.startswith(prefix), err
            key = err[len(prefix) :].split(": ", 1)[0]
            if expect_key == "given twice":
                assert "given twice, on lines" in err, err
            elif expect_key is not None:
                assert key == expect_key, err
            else:
                assert key.split(".")[0].split("[")[0] in {*SCHEMA, "recipe", "bogus_key"}, err
            return
        assert rc == 0 and out.startswith(f"{path}: ok - "), (out, err)
        assert expect_key is None, f"accepted, expected a refusal naming {expect_key}: {out}"
        if not data.draw(st.integers(0, 3)) == 0:
            return
        before = _tree(ROOT, ()) | _tree(work, ())
        rc, out, err = _cli(["run", str(path), "--out", str(work / "out"), "--no-recording"])
        assert "Traceback" not in err
        assert rc in (0, 2), err
        if rc == 2:
            assert err.startswith(f"trep-pin: error: {path}: "), err
        after = _tree(ROOT, ()) | _tree(work, (work / "out",))
        assert after == before


#: Lists and mappings of numbers with an item that is no number (each was read as one: a
#: stiffness of [true] ran at 1 N/m, q_deg ['139', ...] at 139 deg).
NOT_NUMBERS = {
    "bool in stiffness": ({"robot__base__stiffness": [True]}, "robot.base.stiffness[0]"),
    "bool in q_deg": ({"initial__q_deg": [True, -53, -60]}, "initial.q_deg[0]"),
    "strings in q_deg": ({"initial__q_deg": ["139", "-53", "-60"]}, "initial.q_deg[0]"),
    "bool in K": ({"gains__K": [True, 10]}, "gains.K[0]"),
    "string in xi": ({"initial__xi": ["0.0"]}, "initial.xi[0]"),
    "q_deg by name": ({"initial__q_deg": {"joint1": 139, "joint2": "-53", "joint3": -60}},
                      "initial.q_deg.joint2"),
    "bool lock": ({"robot__locked_joints": {"joint4": True}}, "robot.locked_joints.joint4"),
    "string mass": ({"robot__masses": {"link1": "0.2"}}, "robot.masses.link1"),
    "bool in a joint limit": ({"robot__joint_limits": {"joint1": [True, 2.0]}},
                              r"robot.joint_limits.joint1[0]"),
}  # fmt: skip


@pytest.mark.parametrize("changes,key", NOT_NUMBERS.values(), ids=NOT_NUMBERS.keys())
def test_an_item_of_a_list_of_numbers_that_is_no_number_is_refused_at_its_key(
    tmp_path, changes, key
):
    path = write(tmp_path, edited(**changes))
    with pytest.raises(RecipeError) as info:
        load_recipe(path)
    assert info.value.source == str(path)
    assert info.value.key == key, str(info.value)
    assert "expected a number, got" in str(info.value)


def test_a_nested_start_is_refused_for_its_shape(tmp_path):
    """[[139], [-53], [-60]] said 'expected 3 values ..., got 3'."""
    path = write(tmp_path, edited(initial__q_deg=[[139], [-53], [-60]]))
    with pytest.raises(RecipeError, match=r"expected a list of 3 numbers .* got \[\[139\]"):
        build_experiment(load_recipe(path))


def test_an_end_rotation_about_an_axis_the_task_does_not_control_is_refused():
    """The planar 4R controls rz only: end_rpy_deg [90, 0, 0] ran as [0, 0, 0] (the task's
    error drops the turn about x), its figures those of another path; refused."""
    recipe = load_recipe(ROOT / "recipes" / "planar_4r_pinv_sc.yaml").with_overrides(
        {"robot.task.axes": ["x", "y", "rz"]}
    )
    turn = {"path.orientation": {"type": "interpolate", "end_rpy_deg": [90, 0, 0]}}
    with pytest.raises(RecipeError, match=r"turns the tip 89\.\d deg about the world's x axis"):
        build_experiment(recipe.with_overrides(turn))
    level = {"path.orientation": {"type": "interpolate", "end_rpy_deg": [0, 0, 30]}}
    assert build_experiment(recipe.with_overrides(level)).path is not None  # about z: kept


def test_a_mass_of_a_mount_link_is_refused_where_the_mount_gives_it():
    """robot.mount.mass 0.5 and robot.masses.base 1.0: check said ok and the second won
    (H_b from 1.15 to 1.65 kg). A link of the mount (base, its axes' links, world) takes
    its mass from robot.mount, once; the arm's own links still take robot.masses."""
    recipe = load_recipe(ROOT / "recipes" / "planar_4r_pinv_sc.yaml")
    for link in ("base", "base_x_link", "world"):
        with pytest.raises(RecipeError, match="is a link of the mount") as info:
            recipe.with_overrides({"robot.masses": {link: 1.0}})  # validated as a file is
        assert info.value.key == f"robot.masses.{link}"
    assert recipe.with_overrides({"robot.masses": {"link2": 0.2}}).data["robot"]["masses"]
