"""The recipe schema: the YAML loader, every key with its type and default.

:data:`SCHEMA` maps each key to ``(expected types, default)``; a nested
mapping is a sub-section.  :func:`_validate` checks a parsed recipe against
it (unknown keys, missing keys, wrong types) and fills in the defaults.

The loader (:func:`_load_yaml`) is bounded: a recipe has at most
:data:`MAX_RECIPE_CHARS` characters and, aliases expanded each time they are
used, :data:`MAX_RECIPE_VALUES` YAML values, nested at most
:data:`MAX_RECIPE_DEPTH` deep; a key given twice in one mapping is refused
with both lines.  :func:`_check_finite` refuses nan and inf anywhere in a
recipe, except ``.inf`` for the keys of :data:`NO_LIMIT_KEYS`.  Values shown
in messages go through :func:`_show`, which truncates them.
"""

from __future__ import annotations

import copy
import math
import re
import reprlib
import sys

import numpy as np
import yaml

from ..convergence import ConvergenceTolerances
from ..exceptions import RecipeError
from ..experiment import Limits
from ..servo import EndStops, Servo
from ..validity import ValidityCriteria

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


#: Largest recipe text [characters].
MAX_RECIPE_CHARS = 1_000_000
#: Largest parsed recipe: YAML values (scalars, lists, mappings), an alias counted
#: each time it is used.
MAX_RECIPE_VALUES = 100_000
#: Deepest nesting of lists and mappings in a recipe.
MAX_RECIPE_DEPTH = 50
_MERGE_TAG = "tag:yaml.org,2002:merge"


def _load_yaml(text: str, source: str = "<string>"):
    """Parse recipe YAML (YAML 1.2 numbers), bounded in size, without duplicate keys.

    Raises:
        yaml.YAMLError: Text that is not YAML.
        RecipeError: A document over the bounds of this module (the text's
            length, its values with aliases expanded, its depth) or a key
            given twice in one mapping (``key`` names it, the message gives
            both lines).
    """
    if len(text) > MAX_RECIPE_CHARS:
        raise RecipeError(
            source,
            "recipe",
            f"{len(text)} characters; a recipe has at most {MAX_RECIPE_CHARS}",
        )
    loader = _Loader(text)
    try:
        try:
            node = loader.get_single_node()
        except RecursionError:
            raise RecipeError(
                source, "recipe", f"nested too deeply; expected at most {MAX_RECIPE_DEPTH} levels"
            ) from None
        if node is None:
            return None
        _check_nodes(node, source)
        try:
            return loader.construct_document(node)
        except (ValueError, OverflowError) as exc:  # e.g. an integer of over 4300 digits
            raise yaml.YAMLError(f"cannot read a value: {exc}") from None
    finally:
        loader.dispose()


def _join(where: str, key) -> str:
    """The dotted key of ``key`` inside ``where`` (``""`` at the top)."""
    return f"{where}.{key}" if where else str(key)


def _check_nodes(root: yaml.Node, source: str) -> None:
    """Bound a composed YAML document and refuse duplicate keys (see :func:`_load_yaml`).

    An alias is the node it names, so the size is counted over the node
    graph once per node (memoised): the cost is that of the text, whatever
    the aliases expand to.
    """
    sizes: dict[int, int] = {}
    active: set[int] = set()

    def size(node: yaml.Node, where: str, depth: int) -> int:
        ident = id(node)
        if ident in sizes:
            return sizes[ident]
        key = where or "recipe"
        if ident in active:
            raise RecipeError(source, key, "an alias inside the value it names; expected a tree")
        if depth > MAX_RECIPE_DEPTH:
            raise RecipeError(
                source, key, f"nested too deeply; expected at most {MAX_RECIPE_DEPTH} levels"
            )
        active.add(ident)
        total = 1
        if isinstance(node, yaml.SequenceNode):
            for i, child in enumerate(node.value):
                total += size(child, f"{key}[{i}]", depth + 1)
        elif isinstance(node, yaml.MappingNode):
            lines: dict[tuple[str, str], int] = {}  # (tag, text) of a key -> its line
            for k, v in node.value:
                name = _show_key(k.value) if isinstance(k, yaml.ScalarNode) else "?"
                if isinstance(k, yaml.ScalarNode) and k.tag != _MERGE_TAG:
                    line = k.start_mark.line + 1
                    first = lines.get((k.tag, k.value))
                    if first is not None:
                        at = f"lines {first} and {line}" if first != line else f"line {line}"
                        raise RecipeError(
                            source, _join(where, name), f"given twice, on {at}; keep one"
                        )
                    lines[(k.tag, k.value)] = line
                total += size(k, _join(where, name), depth + 1)
                total += size(v, _join(where, name), depth + 1)
        active.discard(ident)
        sizes[ident] = total
        if total > MAX_RECIPE_VALUES:
            raise RecipeError(
                source,
                key,
                f"holds more than {MAX_RECIPE_VALUES} YAML values (an alias counted each time "
                "it is used); a recipe is limited to that",
            )
        return total

    size(root, "", 0)


_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 8
_REPR.maxstring = _REPR.maxother = 80
_REPR.maxlong = 40


def _show(value) -> str:
    """``repr(value)`` for a message, truncated (``...``) past a few dozen characters or entries."""
    return _REPR.repr(value)


def _show_key(key) -> str:
    """A key for a message: as written, truncated when long."""
    text = str(key) if isinstance(key, str) else _show(key)
    return text if len(text) <= 80 else text[:77] + "..."


#: Default ``simulation.max_steps``: control steps of a run (its trajectory keeps a row
#: per step; 200 000 steps of the Panda peak at 0.9 GB with the CSV, and take 40 s).
MAX_STEPS = 200_000
#: Default ``simulation.max_physics_steps``: control steps times sub-steps (the Panda takes
#: about 0.1 ms for each, its control included: 2 000 000 are about 3 minutes).
MAX_PHYSICS_STEPS = 2_000_000
#: Default ``sweep.max_points``: points of a sweep.
MAX_SWEEP_POINTS = 100_000
#: Keys that take ``.inf``, meaning "no limit"; every other number must be finite.
NO_LIMIT_KEYS = ("simulation.limits.max_deflection", "simulation.limits.max_velocity_factor")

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
            "plate": (list, None),  # [m] a box drawn for the base (visual only)
        },
        "task": {
            "frame": (str, _REQUIRED),
            "axes": (list, ["x", "y"]),
        },
        "masses": (dict, None),
        # joints held fixed at a value [rad or m], e.g. gripper fingers
        "locked_joints": (dict, None),
        # arm joints' position limits {joint: [lower, upper]} [rad or m], replacing the URDF's
        "joint_limits": (dict, None),
    },
    "initial": {
        "q": ((list, dict), None),
        "q_deg": ((list, dict), None),
        # base start: absolute coordinates (from the spring's unloaded rest), or a
        # perturbation from the static equilibrium under gravity; default: the equilibrium
        "xi": (list, None),
        "xi_offset": (list, None),
        # base velocity at the start [m/s or rad/s]; default zero
        "xi_rate": (list, None),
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
        # the joint-limit guard on every resolver's command (trep_pin.limits.LimitGuard):
        # true, false, or {horizon: [s], velocity_scale: (0, 1]}
        "joint_limits": ((bool, dict), True),
    },
    "simulation": {
        "duration": (_NUMBER, _REQUIRED),
        "control_period": (_NUMBER, 1e-3),
        "substeps": ((int, str), "auto"),  # an integer >= 1, or auto (trep_pin.simulation)
        "integrator": (str, "verlet"),
        "servo": {
            "bandwidth": (_NUMBER, Servo.bandwidth),
            "damping_ratio": (_NUMBER, Servo.damping_ratio),
            "saturate_torque": (bool, Servo.saturate_torque),
        },
        # the arm joints' mechanical stops at their position limits (trep_pin.servo.EndStops)
        "end_stops": {
            "bandwidth": (_NUMBER, EndStops.bandwidth),
            "damping_ratio": (_NUMBER, EndStops.damping_ratio),
        },
        "limits": {
            "max_deflection": (_NUMBER, None),
            "max_velocity_factor": (_NUMBER, Limits.max_velocity_factor),
        },
        "start_tolerance": (_NUMBER, 1e-3),
        # the equilibrium the deflection is measured from under gravity: "track" (follows
        # the arm, quasi-static) or "start" (the one at the initial configuration)
        "equilibrium": (str, "track"),
        "sensor_noise": {
            "deflection": (_NUMBER, 0.0),
            "seed": (int, 0),
        },
        # refused above these, so that a run fits in memory and time (raise them at will)
        "max_steps": (int, MAX_STEPS),
        "max_physics_steps": (int, MAX_PHYSICS_STEPS),
    },
    # when a run's figures are not a clean result (trep_pin.validity, trep_pin.convergence)
    "validity": {
        "tracking_error": (_NUMBER, ValidityCriteria.tracking_error),
        "orientation_error": (_NUMBER, ValidityCriteria.orientation_error),
        "tracking_time": (_NUMBER, ValidityCriteria.tracking_time),
        "limit_band": (_NUMBER, ValidityCriteria.limit_band),
        "saturation_fraction": (_NUMBER, ValidityCriteria.saturation_fraction),
        "convergence": {
            "check": (bool, False),
            "max_abs_xi": (_NUMBER, ConvergenceTolerances.max_abs_xi),
            "max_e_track": (_NUMBER, ConvergenceTolerances.max_e_track),
            "max_e_rot": (_NUMBER, ConvergenceTolerances.max_e_rot),
            "rms_xi_last_2s": (_NUMBER, ConvergenceTolerances.rms_xi_last_2s),
            "t_end": (_NUMBER, ConvergenceTolerances.t_end),
            "floor": (_NUMBER, ConvergenceTolerances.floor),
        },
    },
    "output": {
        "recording": (bool, True),
        "csv": (bool, True),
    },
    # read by ``trep-pin compare`` only (trep_pin.compare) when --resolvers is not given:
    # the resolvers to run this recipe with, each a name or {name: .., params: {..}}
    "compare": {
        "resolvers": (list, None),
    },
    # read by ``trep-pin sweep`` only (trep_pin.sweep); ``trep-pin run`` ignores it
    "sweep": {
        "mode": (str, "grid"),
        "samples": (int, None),
        "seed": (int, 0),
        "metric": (str, "rms_xi_last_2s"),
        "colour_scale": (str, "auto"),
        "parameters": (dict, None),
        "max_points": (int, MAX_SWEEP_POINTS),
        # completed runs with these warnings are not shown as clean results: 'all' (default),
        # 'none' or a list of codes (trep_pin.validity.WARNING_CODES)
        "exclude_warnings": ((str, list), "all"),
    },
}
_OPTIONAL_SECTIONS = {
    "robot.base",
    "robot.mount.pose",
    "initial",
    "gains",
    "simulation.servo",
    "simulation.end_stops",
    "validity",
    "validity.convergence",
    "simulation.limits",
    "simulation.sensor_noise",
    "output",
    "compare",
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


#: Recipe keys that were renamed, with their new names.
RENAMED_KEYS = {"initial.dxi": "initial.xi_rate"}


def _validate(data, schema: dict, source: str, prefix: str = "") -> dict:
    """Check ``data`` against ``schema``; return it with defaults filled in."""
    where = prefix.rstrip(".") or "recipe"
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise RecipeError(
            source, where, f"expected a mapping, got {_show(data)} ({type(data).__name__})"
        )
    for key in data:
        if f"{prefix}{key}" in RENAMED_KEYS:
            raise RecipeError(
                source,
                f"{prefix}{_show_key(key)}",
                f'renamed {RENAMED_KEYS[prefix + key]!r} (see the README, "Renamed")',
            )
        if key not in schema:
            raise RecipeError(
                source,
                f"{prefix}{_show_key(key)}",
                f"unknown key; expected one of {sorted(schema)}",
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
                f"expected {_type_name(types)}, got {_show(value)} ({type(value).__name__})",
            )
        out[key] = value
    return out


def _check_finite(value, source: str, where: str = "") -> None:
    """Refuse nan, inf and integers beyond the float range anywhere in ``value``.

    ``.inf`` is taken where the key is one of :data:`NO_LIMIT_KEYS` (also as
    a value swept over such a key, ``sweep.parameters.<key>.values``).
    """
    if isinstance(value, bool):
        return
    if isinstance(value, float):
        if math.isfinite(value):
            return
        key = where.split("[")[0]
        swept = key.removeprefix("sweep.parameters.").removesuffix(".values")
        if value == math.inf and (key in NO_LIMIT_KEYS or swept in NO_LIMIT_KEYS):
            return
        hint = "; .inf means no limit here" if key in NO_LIMIT_KEYS else ""
        raise RecipeError(source, where or "recipe", f"expected a finite number, got {value}{hint}")
    if isinstance(value, int):
        if abs(value) > sys.float_info.max:
            raise RecipeError(
                source,
                where or "recipe",
                f"expected a number below 1.8e308, got an integer of {value.bit_length()} bits",
            )
    elif isinstance(value, dict):
        for key, item in value.items():
            _check_finite(item, source, _join(where, _show_key(key)))
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            _check_finite(item, source, f"{where or 'recipe'}[{i}]")


def _numbers(value, source, key, length=None) -> np.ndarray:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return np.asarray(float(value))
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise RecipeError(source, key, f"expected numbers, got {_show(value)}") from None
    if not np.all(np.isfinite(a)):
        raise RecipeError(source, key, f"expected finite numbers, got {_show(value)}")
    if length is not None and a.shape != (length,):
        raise RecipeError(source, key, f"expected a list of {length} numbers, got {_show(value)}")
    return a


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def schema_entry(dotted: str):
    """The schema entry of a dotted key (``(types, default)``), for sweeps.

    A key may go past a leaf that holds a list or a mapping, into its entries
    (see :meth:`~trep_pin.recipe.Recipe.with_overrides`); then the entry is
    ``(None, None)`` (any type).  Raises ``KeyError`` with the reason for keys
    the schema does not have, and for sections.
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
