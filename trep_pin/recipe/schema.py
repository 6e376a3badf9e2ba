"""The recipe schema: the YAML loader, every key with its type and default.

:data:`SCHEMA` maps each key to ``(expected types, default)``; a nested
mapping is a sub-section.  :func:`_validate` checks a parsed recipe against
it (unknown keys, missing keys, wrong types) and fills in the defaults.
"""

from __future__ import annotations

import copy
import re

import numpy as np
import yaml

from ..convergence import ConvergenceTolerances
from ..exceptions import RecipeError
from ..run import Limits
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
