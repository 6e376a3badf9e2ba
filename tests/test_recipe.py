"""Recipes: the shipped ones load, and bad input fails with file, key and expectation."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from trep_pin import RecipeError, build_experiment, load_recipe, parse_recipe
from trep_pin.resolvers import Exact, PinvSC

ROOT = Path(__file__).resolve().parents[1]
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


def test_overrides_revalidate():
    recipe = load_recipe(BASE).with_overrides({"gains.g_b": 5.0, "simulation.substeps": 8})
    exp = build_experiment(recipe)
    assert exp.G_b[0, 0] == 5.0 and exp.simulator.substeps == 8
    with pytest.raises(RecipeError, match=r"gains\.gb: unknown key"):
        load_recipe(BASE).with_overrides({"gains.gb": 5.0})


def test_initial_q_by_joint_name(tmp_path):
    data = edited(initial__q_deg={"joint1": 139, "joint2": -53, "joint3": -60})
    exp = build_experiment(load_recipe(write(tmp_path, data)))
    np.testing.assert_allclose(exp.q0, np.radians([139, -53, -60]))
    data = edited(initial__q_deg=None, initial__q=[math.radians(a) for a in (139, -53, -60)])
    exp2 = build_experiment(load_recipe(write(tmp_path, data, "rad.yaml")))
    np.testing.assert_allclose(exp2.q0, exp.q0)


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
    "joint does not exist": ({"robot__base__joints": ["base_y"]}, r"robot\.base\.joints", "base_y"),
    "frame does not exist": ({"robot__task__frame": "gripper"}, r"robot\.task\.frame", "gripper"),
    "bad axis": ({"robot__task__axes": ["x", "w"]}, r"robot\.task\.axes", "'x', 'y', 'z'"),
    "unknown resolver": ({"resolver__name": "magic"}, r"resolver\.name", "pinv_sc"),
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
    "path type": ({"path__type": "spiral"}, r"path\.type", "'arc', 'line' or 'hold'"),
    "key of another path type": (
        {"path__end": [0.1, 0.2]},
        r"path\.end",
        "not used by a 'arc' path",
    ),
    "negative radius": ({"path__radius": -0.08}, r"path\.radius", "positive"),
    "bad direction": ({"path__direction": "up"}, r"path\.direction", "'ccw' or 'cw'"),
    "q wrong length": ({"initial__q_deg": [139, -53]}, r"initial\.q_deg", "3 values"),
    "q unknown joint": (
        {"initial__q_deg": {"joint1": 1, "joint9": 2, "joint3": 3}},
        r"initial\.q_deg",
        "joint9",
    ),
    "q and q_deg": ({"initial__q": [1, 2, 3]}, r"initial\.q_deg", "not both"),
    "start outside limits": ({"initial__q_deg": [139, -53, -175]}, r"initial", "unreachable start"),
    "path away from the tip": ({"path__centre": [0.5, 0.5]}, "path", "unreachable start"),
    "K wrong shape": ({"gains__K": [1, 2, 3]}, r"gains\.K", "2x2"),
    "g_b wrong shape": ({"gains__g_b": [[1, 0], [0, 1]]}, r"gains\.g_b", "1x1"),
    "integrator": ({"simulation__integrator": "euler"}, r"simulation\.integrator", "rk4"),
    "equilibrium": ({"simulation__equilibrium": "moving"}, r"simulation\.equilibrium", "track"),
    "zero substeps": ({"simulation__substeps": 0}, r"simulation\.substeps", ">= 1"),
    "negative stiffness": ({"robot__base__stiffness": -1.0}, r"robot\.base\.stiffness", "negative"),
}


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
        "    def solve(self, kin, v_ref, dxi, G_b):\n"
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
        "    def solve(self, kin, v_ref, dxi, G_b):\n"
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
