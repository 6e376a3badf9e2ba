"""YAML recipes: what one run is, checked strictly before it starts.

A recipe names the robot (URDF, compliant base, task), the initial state, the
reference path, the gains, the resolver, the simulation settings and the
outputs.  Every key is checked: an unknown key, a wrong type, a missing file,
a joint or frame that does not exist or an unknown resolver raises a
:class:`~trep_pin.exceptions.RecipeError` whose message starts with
``<file>: <key>:`` and says what was expected.  The full schema, with units,
is in ``README.md`` ("Recipes").
"""

from __future__ import annotations

import copy
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .exceptions import RecipeError, TrepPinError
from .mount import Mount, MountError, from_recipe_section, joint_name
from .mount import mount as mount_robot
from .paths import TIMINGS, Arc, Hold, Line, OrientationHold, Slerp, TaskPath, rotation_from_rpy
from .resolvers.resolver import make_resolver
from .robot import ORIENTATION_AXES, POSITION_AXES, TASK_AXES, Robot, Task
from .run import Experiment, Limits, SensorNoise
from .simulation import INTEGRATORS, Servo, Simulator

_NUMBER = (int, float)


class _Loader(yaml.SafeLoader):
    """YAML loader that reads ``1e4`` and ``3.0e-5`` as numbers (YAML 1.2 style).

    PyYAML follows YAML 1.1, where a float needs a dot and a signed exponent
    (``3.0e+4``); ``3.0e4`` would silently become a string.
    """


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def _load_yaml(text: str):
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass


# key -> (expected types, default); a nested dict is a sub-section.
_REQUIRED = object()
SCHEMA = {
    "name": (str, None),
    "description": (str, ""),
    "robot": {
        "urdf": (str, _REQUIRED),
        # the URDF's own compliant joints; or, instead, robot.mount (trep_pin.mount)
        "base": {
            "joints": (list, None),
            "stiffness": ((int, float, list), None),
            "damping": ((int, float, list), None),
        },
        "mount": {
            "axes": (list, _REQUIRED),
            "stiffness": ((int, float, list), _REQUIRED),
            "damping": ((int, float, list), 0.0),
            "mass": (_NUMBER, _REQUIRED),
            "inertia": ((int, float, list), 0.0),
            "com": (list, [0.0, 0.0, 0.0]),
            "pose": {
                "xyz": (list, [0.0, 0.0, 0.0]),
                "rpy": (list, [0.0, 0.0, 0.0]),
            },
            "max_deflection": ((int, float, list), None),
        },
        "task": {
            "frame": (str, _REQUIRED),
            "axes": (list, ["x", "y"]),
        },
        "masses": (dict, None),
    },
    "initial": {
        "q": ((list, dict), None),
        "q_deg": ((list, dict), None),
        # base start: absolute coordinates (from the spring's unloaded rest), or a
        # perturbation from the static equilibrium under gravity; default: the equilibrium
        "xi": (list, None),
        "xi_offset": (list, None),
        "dxi": (list, None),
    },
    "path": {
        "type": (str, _REQUIRED),
        # arc
        "centre": (list, None),
        "radius": (_NUMBER, None),
        "start_angle_deg": (_NUMBER, 0.0),
        "sweep_deg": (_NUMBER, 360.0),
        "direction": (str, "ccw"),
        "plane": (list, None),
        # line
        "start": (list, None),
        "end": (list, None),
        # hold
        "position": (list, None),
        # all
        "duration": (_NUMBER, _REQUIRED),
        "timing": (str, None),
        # tasks with orientation axes: {type: hold} or
        # {type: interpolate, end_rpy_deg: [r, p, y], timing: smooth, duration: ..}
        "orientation": (dict, None),
    },
    "gains": {
        "K": ((int, float, list), _REQUIRED),
        "g_b": ((int, float, list), 0.0),
        "b_b": (_NUMBER, None),
    },
    "resolver": {
        "name": (str, _REQUIRED),
        "params": (dict, None),
    },
    "simulation": {
        "duration": (_NUMBER, _REQUIRED),
        "control_period": (_NUMBER, 1e-3),
        "substeps": (int, 4),
        "integrator": (str, "semi_implicit_euler"),
        "servo": {
            "bandwidth": (_NUMBER, Servo.bandwidth),
            "damping_ratio": (_NUMBER, Servo.damping_ratio),
            "saturate_torque": (bool, Servo.saturate_torque),
        },
        "limits": {
            "max_deflection": (_NUMBER, None),
            "max_velocity_factor": (_NUMBER, Limits.max_velocity_factor),
        },
        "start_tolerance": (_NUMBER, 1e-3),
        "sensor_noise": {
            "deflection": (_NUMBER, 0.0),
            "seed": (int, 0),
        },
    },
    "output": {
        "recording": (bool, True),
        "csv": (bool, True),
    },
    # read by ``trep-pin sweep`` only (trep_pin.sweep); ``trep-pin run`` ignores it
    "sweep": {
        "mode": (str, "grid"),
        "samples": (int, None),
        "seed": (int, 0),
        "metric": (str, "rms_xi_last_2s"),
        "colour_scale": (str, "auto"),
        "parameters": (dict, None),
    },
}
_OPTIONAL_SECTIONS = {
    "robot.base",
    "robot.mount.pose",
    "initial",
    "gains",
    "simulation.servo",
    "simulation.limits",
    "simulation.sensor_noise",
    "output",
    "sweep",
}
#: Optional sections that stay ``None`` when not given (rather than defaults).
_ABSENT_SECTIONS = {"robot.mount"}


def _type_name(types) -> str:
    """'a number', 'a list or a mapping', ... for messages."""
    types = types if isinstance(types, tuple) else (types,)
    if float in types:
        types = tuple(t for t in types if t is not int)
    names = {
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "a list",
        dict: "a mapping",
        bool: "true or false",
    }
    return " or ".join(names.get(t, t.__name__) for t in types)


def _validate(data, schema: dict, source: str, prefix: str = "") -> dict:
    """Check ``data`` against ``schema``; return it with defaults filled in."""
    where = prefix.rstrip(".") or "recipe"
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise RecipeError(source, where, f"expected a mapping, got {type(data).__name__}")
    for key in data:
        if key not in schema:
            raise RecipeError(
                source, f"{prefix}{key}", f"unknown key; expected one of {sorted(schema)}"
            )
    out = {}
    for key, spec in schema.items():
        full = f"{prefix}{key}"
        if isinstance(spec, dict):
            if data.get(key) is None and full in _ABSENT_SECTIONS:
                out[key] = None
                continue
            if key not in data and full not in _OPTIONAL_SECTIONS:
                raise RecipeError(source, full, f"missing section; expected keys {sorted(spec)}")
            out[key] = _validate(data.get(key), spec, source, f"{full}.")
            continue
        types, default = spec
        if key not in data or data[key] is None:
            if default is _REQUIRED:
                raise RecipeError(source, full, f"missing; expected {_type_name(types)}")
            out[key] = copy.deepcopy(default)
            continue
        value = data[key]
        tt = types if isinstance(types, tuple) else (types,)
        if isinstance(value, bool) and bool not in tt:
            ok = False
        elif float in tt and isinstance(value, int) and not isinstance(value, bool):
            ok = True
        else:
            ok = isinstance(value, tt)
        if not ok:
            raise RecipeError(
                source,
                full,
                f"expected {_type_name(types)}, got {value!r} ({type(value).__name__})",
            )
        out[key] = value
    return out


def _numbers(value, source, key, length=None) -> np.ndarray:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return np.asarray(float(value))
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise RecipeError(source, key, f"expected numbers, got {value!r}") from None
    if not np.all(np.isfinite(a)):
        raise RecipeError(source, key, f"expected finite numbers, got {value!r}")
    if length is not None and a.shape != (length,):
        raise RecipeError(source, key, f"expected a list of {length} numbers, got {value!r}")
    return a


@dataclass
class Recipe:
    """A validated recipe.

    Attributes:
        data: The recipe with defaults filled in.
        source: The file it came from (or ``"<string>"``).
        text: The YAML text as written.
    """

    data: dict
    source: str
    text: str
    raw: dict

    @property
    def name(self) -> str:
        return self.data["name"]

    @property
    def base_dir(self) -> Path:
        return Path(self.source).parent if self.source != "<string>" else Path.cwd()

    def with_overrides(self, overrides: dict[str, object]) -> Recipe:
        """A copy with dotted keys replaced, e.g. ``{"gains.g_b": 5.0}``; re-validated.

        Each part of a key names an entry of a mapping, or, where the recipe
        has a list, an index into it: ``initial.q_deg.1`` is the second joint
        of ``q_deg: [139, -53, -60]`` and ``resolver.params.lam`` an entry of
        ``params``.  A key the recipe did not set is created (the schema must
        still know it, e.g. ``gains.b_b``); an index must exist in the list.
        """
        raw = copy.deepcopy(self.raw)
        for dotted, value in overrides.items():
            if isinstance(value, np.generic):
                value = value.item()
            parts = dotted.split(".")
            node = raw
            for i, part in enumerate(parts):
                last = i == len(parts) - 1
                where = ".".join(parts[:i]) or "recipe"
                if isinstance(node, list):
                    if not re.fullmatch(r"\d+", part):
                        raise RecipeError(
                            self.source,
                            dotted,
                            f"{where} is a list; expected an index, got {part!r}",
                        )
                    if int(part) >= len(node):
                        raise RecipeError(
                            self.source,
                            dotted,
                            f"index {part} out of range: {where} has {len(node)} entries",
                        )
                    part = int(part)
                elif isinstance(node, dict):
                    if not last and node.get(part) is None:
                        node[part] = {}
                else:
                    raise RecipeError(
                        self.source, dotted, f"{where} is {node!r}, not a mapping or a list"
                    )
                if last:
                    node[part] = value
                else:
                    node = node[part]
        return parse_recipe(yaml.safe_dump(raw, sort_keys=False), self.source)


def parse_recipe(text: str, source: str = "<string>") -> Recipe:
    """Parse and validate recipe text (``source`` is used in messages)."""
    try:
        raw = _load_yaml(text)
    except yaml.YAMLError as exc:
        raise RecipeError(source, "recipe", f"not valid YAML: {exc}") from None
    data = _validate(raw, SCHEMA, source)
    if data["name"] is None:
        data["name"] = Path(source).stem if source != "<string>" else "run"
    recipe = Recipe(data, source, text, raw)
    _check_values(recipe)
    return recipe


def load_recipe(path: str | Path) -> Recipe:
    """Read and validate a recipe file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise RecipeError(str(path), "recipe", f"cannot read the file: {exc.strerror}") from None
    return parse_recipe(text, str(path))


def _check_values(recipe: Recipe) -> None:
    """Value checks that need no model (types were checked already)."""
    d, src = recipe.data, recipe.source
    p = d["path"]
    if p["type"] not in ("arc", "line", "hold"):
        raise RecipeError(src, "path.type", f"expected 'arc', 'line' or 'hold', got {p['type']!r}")
    allowed = {
        "arc": {"centre", "radius", "start_angle_deg", "sweep_deg", "direction", "plane"},
        "line": {"start", "end"},
        "hold": {"position"},
    }[p["type"]] | {"type", "duration", "timing", "orientation"}
    for key in recipe.raw["path"]:
        if key not in allowed:
            raise RecipeError(
                src, f"path.{key}", f"not used by a {p['type']!r} path; expected {sorted(allowed)}"
            )
    if p["type"] == "arc" and p["radius"] is None:
        raise RecipeError(src, "path.radius", "missing; expected the arc radius in metres")
    if p["type"] == "arc" and not p["radius"] > 0:
        raise RecipeError(src, "path.radius", f"expected a positive radius [m], got {p['radius']}")
    if p["type"] == "line" and p["end"] is None:
        raise RecipeError(src, "path.end", "missing; expected the end point of the line [m]")
    if p["direction"] not in ("ccw", "cw"):
        raise RecipeError(src, "path.direction", f"expected 'ccw' or 'cw', got {p['direction']!r}")
    if p["timing"] is not None and p["timing"] not in TIMINGS:
        raise RecipeError(
            src, "path.timing", f"expected one of {list(TIMINGS)}, got {p['timing']!r}"
        )
    if not p["duration"] > 0:
        raise RecipeError(
            src, "path.duration", f"expected a positive time [s], got {p['duration']}"
        )
    ini = d["initial"]
    if ini["q"] is not None and ini["q_deg"] is not None:
        raise RecipeError(
            src, "initial.q_deg", "give either initial.q [rad] or initial.q_deg, not both"
        )
    if ini["xi"] is not None and ini["xi_offset"] is not None:
        raise RecipeError(
            src,
            "initial.xi_offset",
            "give either initial.xi (absolute base coordinates) or initial.xi_offset "
            "(a perturbation from the static equilibrium), not both",
        )
    s = d["simulation"]
    if not s["duration"] > 0:
        raise RecipeError(
            src, "simulation.duration", f"expected a positive time [s], got {s['duration']}"
        )
    if not s["control_period"] > 0:
        raise RecipeError(
            src,
            "simulation.control_period",
            f"expected a positive time [s], got {s['control_period']}",
        )
    if s["substeps"] < 1:
        raise RecipeError(
            src, "simulation.substeps", f"expected an integer >= 1, got {s['substeps']}"
        )
    if s["integrator"] not in INTEGRATORS:
        raise RecipeError(
            src,
            "simulation.integrator",
            f"expected one of {list(INTEGRATORS)}, got {s['integrator']!r}",
        )
    for key in ("bandwidth", "damping_ratio"):
        if not s["servo"][key] > 0:
            raise RecipeError(
                src, f"simulation.servo.{key}", f"expected > 0, got {s['servo'][key]}"
            )
    for key in ("max_deflection", "max_velocity_factor"):
        v = s["limits"][key]
        if v is not None and not v > 0:
            raise RecipeError(src, f"simulation.limits.{key}", f"expected > 0, got {v}")
    _check_base(recipe)
    _check_task(recipe)
    for link, mass in (d["robot"]["masses"] or {}).items():
        if not _is_number(mass) or not mass > 0 or not math.isfinite(mass):
            raise RecipeError(
                src, f"robot.masses.{link}", f"expected a positive mass [kg], got {mass!r}"
            )
    noise = s["sensor_noise"]["deflection"]
    if not (noise >= 0 and math.isfinite(noise)):
        raise RecipeError(
            src,
            "simulation.sensor_noise.deflection",
            f"expected a standard deviation >= 0 [m or rad], got {noise}",
        )
    if "sweep" in recipe.raw:
        _check_sweep(recipe)


_ORIENTATION_KEYS = {
    "hold": {"type"},
    "interpolate": {"type", "end_rpy_deg", "timing", "duration"},
}


def _check_task(recipe: Recipe) -> None:
    """``robot.task.axes`` and how the path fits them (``path.orientation``)."""
    d, src = recipe.data, recipe.source
    axes = d["robot"]["task"]["axes"]
    if not axes:
        raise RecipeError(src, "robot.task.axes", f"expected at least one of {list(TASK_AXES)}")
    for a in axes:
        if a not in TASK_AXES:
            raise RecipeError(
                src, "robot.task.axes", f"unknown axis {a!r}; expected axes among {list(TASK_AXES)}"
            )
    if len(set(axes)) != len(axes):
        twice = next(a for a in axes if axes.count(a) > 1)
        raise RecipeError(src, "robot.task.axes", f"axis {twice!r} given twice in {axes!r}")
    p = d["path"]
    positions = [a for a in axes if a in POSITION_AXES]
    if not positions and p["type"] != "hold":
        raise RecipeError(
            src,
            "path.type",
            f"a {p['type']!r} path moves the position, but the task axes {axes} have no "
            "position axis (x, y, z); use a 'hold' path with path.orientation",
        )
    if not positions and p["position"] is not None:
        raise RecipeError(
            src, "path.position", f"the task axes {axes} have no position axis (x, y, z)"
        )
    o = p["orientation"]
    if o is None:
        return
    if not any(a in ORIENTATION_AXES for a in axes):
        raise RecipeError(
            src,
            "path.orientation",
            f"the task axes {axes} have no orientation axis (rx, ry, rz); add them to "
            "robot.task.axes or remove path.orientation",
        )
    kind = o.get("type")
    if kind not in _ORIENTATION_KEYS:
        raise RecipeError(
            src, "path.orientation.type", f"expected 'hold' or 'interpolate', got {kind!r}"
        )
    for key in o:
        if key not in _ORIENTATION_KEYS[kind]:
            raise RecipeError(
                src,
                f"path.orientation.{key}",
                f"not used by a {kind!r} orientation; expected {sorted(_ORIENTATION_KEYS[kind])}",
            )
    if kind == "interpolate":
        if o.get("end_rpy_deg") is None:
            raise RecipeError(
                src,
                "path.orientation.end_rpy_deg",
                "missing; expected the end orientation as roll, pitch, yaw [deg] (world axes)",
            )
        _numbers(o["end_rpy_deg"], src, "path.orientation.end_rpy_deg", 3)
        timing = o.get("timing", "smooth")
        if timing not in TIMINGS:
            raise RecipeError(
                src, "path.orientation.timing", f"expected one of {list(TIMINGS)}, got {timing!r}"
            )
        duration = o.get("duration", p["duration"])
        if not _is_number(duration) or not duration > 0:
            raise RecipeError(
                src, "path.orientation.duration", f"expected a positive time [s], got {duration!r}"
            )


def _check_base(recipe: Recipe) -> None:
    """``robot.base`` (the URDF's compliant joints) or ``robot.mount``, not both."""
    rb, src = recipe.data["robot"], recipe.source
    if rb["mount"] is not None:
        if (recipe.raw.get("robot") or {}).get("base") is not None:
            raise RecipeError(
                src,
                "robot.base",
                "not used with robot.mount: the mount generates the compliant joints "
                f"({', '.join(joint_name(a) for a in rb['mount']['axes'] if isinstance(a, str))}) "
                "and takes their stiffness and damping from robot.mount",
            )
        mount_of(recipe)
        return
    joints = rb["base"]["joints"]
    if joints is None:
        raise RecipeError(
            src,
            "robot.base.joints",
            "missing; expected the compliant joints of the URDF, or a robot.mount section "
            "that puts the arm on a compliant base",
        )
    if not joints or not all(isinstance(j, str) for j in joints):
        raise RecipeError(
            src, "robot.base.joints", f"expected a list of joint names, got {joints!r}"
        )


def mount_of(recipe: Recipe) -> Mount | None:
    """The recipe's compliant base (:class:`~trep_pin.mount.Mount`), or None without one."""
    section = recipe.data["robot"]["mount"]
    if section is None:
        return None
    try:
        return from_recipe_section(section)
    except MountError as exc:
        key = {"xyz": "pose.xyz", "rpy": "pose.rpy"}.get(exc.key, exc.key)
        raise RecipeError(recipe.source, f"robot.mount.{key}", str(exc)) from None


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


#: Sweep modes: every combination of the parameters' values, or random samples.
SWEEP_MODES = ("grid", "random")
_SWEEP_SPEC_KEYS = {"values", "range", "num", "scale"}


def summary_metrics() -> tuple[str, ...]:
    """Names a sweep can report: the keys of :func:`trep_pin.metrics.summarize`.

    Plus ``sim_wall_time_s``, the simulation's wall time [s].
    """
    from types import SimpleNamespace

    from .metrics import summarize

    # the summary of an empty trajectory has every key and needs no model
    return (*summarize(SimpleNamespace(count=0)), "sim_wall_time_s")


def schema_entry(dotted: str):
    """The schema entry of a dotted key (``(types, default)``), for sweeps.

    A key may go past a leaf that holds a list or a mapping, into its entries
    (see :meth:`Recipe.with_overrides`); then the entry is ``(None, None)``
    (any type).  Raises ``KeyError`` with the reason for keys the schema does
    not have, and for sections.
    """
    node, parts = SCHEMA, dotted.split(".")
    for i, part in enumerate(parts):
        where = ".".join(parts[:i])
        if part not in node:
            known = sorted(node)
            raise KeyError(
                f"unknown key {part!r}{' in ' + where if where else ''}; expected one of {known}"
            )
        node = node[part]
        if isinstance(node, dict):
            continue
        types = node[0] if isinstance(node[0], tuple) else (node[0],)
        if i == len(parts) - 1:
            return node
        if list in types or dict in types:
            return (None, None)
        raise KeyError(f"{'.'.join(parts[: i + 1])} holds a single value, it has no entries")
    raise KeyError(f"{dotted} is a section; expected one of its keys {sorted(node)}")


def _check_sweep(recipe: Recipe) -> None:
    """The ``sweep`` section: mode, metric and the parameters' keys and values."""
    sw, src = recipe.data["sweep"], recipe.source
    if sw["mode"] not in SWEEP_MODES:
        raise RecipeError(src, "sweep.mode", f"expected 'grid' or 'random', got {sw['mode']!r}")
    if sw["mode"] == "random" and (sw["samples"] is None or sw["samples"] < 1):
        raise RecipeError(
            src, "sweep.samples", f"expected the number of random samples >= 1, got {sw['samples']}"
        )
    metrics = summary_metrics()
    if sw["metric"] not in metrics:
        raise RecipeError(
            src, "sweep.metric", f"unknown metric {sw['metric']!r}; expected one of {list(metrics)}"
        )
    if sw["colour_scale"] not in ("auto", "linear", "log"):
        raise RecipeError(
            src,
            "sweep.colour_scale",
            f"expected 'auto', 'linear' or 'log', got {sw['colour_scale']!r}",
        )
    params = sw["parameters"]
    if not params:
        raise RecipeError(
            src,
            "sweep.parameters",
            "missing; expected dotted recipe keys, each with {values: [...]} or "
            "{range: [low, high], num: n}",
        )
    for key, spec in params.items():
        full = f"sweep.parameters.{key}"
        if not isinstance(key, str) or key.split(".")[0] == "sweep":
            raise RecipeError(src, full, "expected a dotted key of the recipe outside 'sweep'")
        try:
            schema_entry(key)
        except KeyError as exc:
            raise RecipeError(src, full, f"not a recipe key: {exc.args[0]}") from None
        if not isinstance(spec, dict):
            raise RecipeError(
                src,
                full,
                f"expected {{values: [...]}} or {{range: [low, high], num: n}}, got {spec!r}",
            )
        unknown = sorted(set(spec) - _SWEEP_SPEC_KEYS)
        if unknown:
            raise RecipeError(
                src,
                f"{full}.{unknown[0]}",
                f"unknown key; expected one of {sorted(_SWEEP_SPEC_KEYS)}",
            )
        if ("values" in spec) == ("range" in spec):
            raise RecipeError(src, full, "expected either values: [...] or range: [low, high]")
        if "values" in spec:
            values = spec["values"]
            if not isinstance(values, list) or not values:
                raise RecipeError(
                    src, f"{full}.values", f"expected a non-empty list of values, got {values!r}"
                )
            for extra in ("num", "scale"):
                if extra in spec:
                    raise RecipeError(src, f"{full}.{extra}", "only used with range, not values")
            continue
        rng = spec["range"]
        if (
            not isinstance(rng, list)
            or len(rng) != 2
            or not all(_is_number(v) and math.isfinite(v) for v in rng)
        ):
            raise RecipeError(
                src, f"{full}.range", f"expected two finite numbers [low, high], got {rng!r}"
            )
        num = spec.get("num")
        if sw["mode"] == "grid" and num is None:
            raise RecipeError(
                src, f"{full}.num", "missing; expected the number of grid values >= 1"
            )
        if num is not None and (not isinstance(num, int) or isinstance(num, bool) or num < 1):
            raise RecipeError(src, f"{full}.num", f"expected an integer >= 1, got {num!r}")
        scale = spec.get("scale", "linear")
        if scale not in ("linear", "log"):
            raise RecipeError(src, f"{full}.scale", f"expected 'linear' or 'log', got {scale!r}")
        if scale == "log" and not (rng[0] > 0 and rng[1] > 0):
            raise RecipeError(
                src, f"{full}.range", f"a log scale needs a positive range, got {rng!r}"
            )


def _arm_values(value, robot: Robot, src: str, key: str, scale: float) -> np.ndarray:
    if isinstance(value, dict):
        unknown = [j for j in value if j not in robot.arm_joints]
        if unknown:
            raise RecipeError(
                src, key, f"unknown joint {unknown[0]!r}; arm joints are {list(robot.arm_joints)}"
            )
        missing = [j for j in robot.arm_joints if j not in value]
        if missing:
            raise RecipeError(src, key, f"missing arm joints {missing}")
        value = [value[j] for j in robot.arm_joints]
    a = _numbers(value, src, key)
    if a.shape != (robot.n,):
        raise RecipeError(
            src,
            key,
            f"expected {robot.n} values for arm joints {list(robot.arm_joints)}, got {len(value)}",
        )
    return a * scale


def build_robot(recipe: Recipe) -> Robot:
    """The robot a recipe names (URDF path relative to the recipe file).

    With ``robot.mount`` the URDF is the arm alone: it is put on the
    compliant base the section describes (:func:`trep_pin.mount.mount`), and
    the robot's ``source`` is the composed URDF (in the cache folder).
    Without it, the URDF has its compliant joints already, named in
    ``robot.base.joints``.
    """
    d, src = recipe.data, recipe.source
    rb = d["robot"]
    urdf = Path(rb["urdf"])
    if not urdf.is_absolute():
        urdf = recipe.base_dir / urdf
    if not urdf.is_file():
        raise RecipeError(src, "robot.urdf", f"URDF file {urdf} not found")
    base = rb["base"]
    try:
        task = Task(rb["task"]["frame"], tuple(rb["task"]["axes"]))
        mount = mount_of(recipe)
        if mount is not None:
            return mount_robot(urdf, mount, task, rb["masses"])
        return Robot.from_urdf(
            urdf, base["joints"], task, base["stiffness"], base["damping"], rb["masses"]
        )
    except RecipeError:
        raise
    except MountError as exc:
        key = "robot.urdf" if exc.key == "urdf" else f"robot.mount.{exc.key}"
        raise RecipeError(src, key, str(exc)) from None
    except TrepPinError as exc:
        msg = str(exc)
        key = "robot"
        if ": masses: " in msg:
            key = "robot.masses"
        elif "task frame" in msg:
            key = "robot.task.frame"
        elif "base joint" in msg or "compliance" in msg:
            key = "robot.base.joints"
        elif "stiffness" in msg:
            key = "robot.base.stiffness"
        elif "damping" in msg:
            key = "robot.base.damping"
        elif "cannot" in msg:
            key = "robot.urdf"
        raise RecipeError(src, key, msg) from None


def build_path(recipe: Recipe, start: np.ndarray, rotation: np.ndarray | None = None):
    r"""The reference path.

    Args:
        recipe: A validated recipe.
        start: Initial task coordinates of the end tip (``Robot.tip_position``).
        rotation: Initial world rotation of the task frame
            (``Robot.tip_rotation``); needed when the task has orientation
            axes.

    For a task with orientation axes, the ``arc``, ``line`` or ``hold``
    section describes the position part (over the task's position axes, in
    their order) and ``path.orientation`` the orientation: ``hold`` (the
    default) keeps the start rotation, ``interpolate`` rotates to
    ``end_rpy_deg`` (world roll, pitch, yaw) about one fixed axis
    (:class:`~trep_pin.paths.Slerp`).
    """
    d, src = recipe.data, recipe.source
    p = d["path"]
    axes = d["robot"]["task"]["axes"]
    task = Task(d["robot"]["task"]["frame"], tuple(axes))
    oriented = bool(task.orientation_axes)
    pos_axes = list(task.position_axes)
    if oriented:
        start = np.asarray(start, dtype=float)[task.position_index]
    m = start.shape[0]

    def point(key, default=None):
        if p[key] is None:
            return default
        return _numbers(p[key], src, f"path.{key}", m)

    try:
        if not oriented:
            return _position_path(p, start, point, axes, src)
        position = _position_path(p, start, point, pos_axes, src) if pos_axes else None
        if rotation is None:
            raise RecipeError(src, "path.orientation", "the start rotation of the tip is missing")
        o = p["orientation"] or {"type": "hold"}
        if o["type"] == "hold":
            orientation = OrientationHold(rotation, float(p["duration"]))
        else:
            end = rotation_from_rpy(np.radians(_numbers(o["end_rpy_deg"], src, "", 3)))
            duration = float(o.get("duration", p["duration"]))
            orientation = Slerp(rotation, end, duration, o.get("timing", "smooth"))
        return TaskPath(task, position, orientation)
    except RecipeError:
        raise
    except TrepPinError as exc:
        raise RecipeError(src, "path", str(exc)) from None


def _position_path(p: dict, start: np.ndarray, point, axes: list[str], src: str):
    """The ``arc``, ``line`` or ``hold`` path over the position coordinates ``axes``."""
    if p["type"] == "arc":
        kw = dict(
            sweep=math.radians(p["sweep_deg"]),
            direction=p["direction"],
            duration=float(p["duration"]),
            timing=p["timing"] or "linear",
        )
        if p["plane"] is not None:
            plane = tuple(p["plane"])
            if len(plane) != 2 or len(set(plane)) != 2 or not all(a in axes for a in plane):
                raise RecipeError(
                    src,
                    "path.plane",
                    f"expected two distinct position axes of the task among {axes}, "
                    f"got {p['plane']!r}",
                )
            kw["plane"] = tuple(axes.index(a) for a in plane)
        a0 = math.radians(p["start_angle_deg"])
        if p["centre"] is None:
            return Arc.through(start, float(p["radius"]), a0, **kw)
        return Arc(point("centre"), float(p["radius"]), a0, **kw)
    if p["type"] == "line":
        return Line(
            point("start", start), point("end"), float(p["duration"]), p["timing"] or "smooth"
        )
    return Hold(point("position", start), float(p["duration"]))


def build_experiment(recipe: Recipe) -> Experiment:
    """Everything a run needs, from a validated recipe."""
    d, src = recipe.data, recipe.source
    robot = build_robot(recipe)
    ini = d["initial"]
    if ini["q_deg"] is not None:
        q0 = _arm_values(ini["q_deg"], robot, src, "initial.q_deg", math.pi / 180.0)
    elif ini["q"] is not None:
        q0 = _arm_values(ini["q"], robot, src, "initial.q", 1.0)
    else:
        raise RecipeError(src, "initial.q_deg", "missing; expected the initial arm configuration")
    xi0 = None if ini["xi"] is None else _numbers(ini["xi"], src, "initial.xi", robot.k)
    dxi0 = None if ini["dxi"] is None else _numbers(ini["dxi"], src, "initial.dxi", robot.k)
    if xi0 is None:  # the static equilibrium under gravity at q0, perturbed if asked
        try:
            xi0 = robot.equilibrium(q0)
        except TrepPinError as exc:
            raise RecipeError(src, "initial", str(exc)) from None
        if ini["xi_offset"] is not None:
            xi0 = xi0 + _numbers(ini["xi_offset"], src, "initial.xi_offset", robot.k)
    xi_start = xi0
    start = robot.tip_position(xi_start, q0)
    path = build_path(recipe, start, robot.tip_rotation(xi_start, q0))

    res = d["resolver"]
    params = dict(res["params"] or {})
    if d["gains"]["b_b"] is not None:
        if "b_b" in params:
            raise RecipeError(src, "gains.b_b", "given twice: also in resolver.params.b_b")
        params["b_b"] = d["gains"]["b_b"]
    try:
        resolver = make_resolver(res["name"], params, recipe.base_dir)
    except TrepPinError as exc:
        key = "resolver.params" if "parameter" in str(exc) else "resolver.name"
        raise RecipeError(src, key, str(exc)) from None
    try:
        resolver.setup(robot, float(d["simulation"]["control_period"]))
    except TrepPinError as exc:
        raise RecipeError(src, "resolver.name", str(exc)) from None

    s = d["simulation"]
    sv = s["servo"]
    sim = Simulator(
        robot,
        float(s["control_period"]),
        int(s["substeps"]),
        s["integrator"],
        Servo(float(sv["bandwidth"]), float(sv["damping_ratio"]), bool(sv["saturate_torque"])),
    )
    max_defl = s["limits"]["max_deflection"]
    if max_defl is None:
        span = np.minimum(np.abs(robot.xi_min), np.abs(robot.xi_max))
        finite = span[np.isfinite(span) & (span > 0)]
        max_defl = float(finite.min()) if finite.size else 0.1
    limits = Limits(float(max_defl), float(s["limits"]["max_velocity_factor"]))
    g = d["gains"]
    K = _numbers(g["K"], src, "gains.K")
    G_b = _numbers(g["g_b"], src, "gains.g_b")
    try:
        return Experiment(
            robot, path, resolver, K, G_b, q0, float(s["duration"]), sim,
            xi0=xi0, dxi0=dxi0, limits=limits, name=recipe.name,
            start_tolerance=float(s["start_tolerance"]),
            sensor_noise=SensorNoise(float(s["sensor_noise"]["deflection"]),
                                     int(s["sensor_noise"]["seed"])),
        )  # fmt: skip
    except TrepPinError as exc:
        msg = str(exc)
        key = {"gains K": "gains.K", "gains g_b": "gains.g_b", "initial q": "initial.q_deg"}
        k = next((v for kk, v in key.items() if msg.startswith(kk)), None)
        if k is None:
            k = "path" if "path" in msg else "initial"
        raise RecipeError(src, k, msg) from None
