"""The recipe schema: every key with its type and default.

:data:`SCHEMA` maps each key to ``(expected types, default)``; a nested
mapping is a sub-section.  A key without a default has :data:`REQUIRED`; a
section may be left out if it is in :data:`OPTIONAL_SECTIONS` (its keys take
their defaults), or in :data:`ABSENT_SECTIONS` (it stays ``None``).
:func:`~.validation.validate` checks a parsed recipe against the schema and
fills in the defaults; :func:`schema_entry` looks a dotted key up.
"""

from __future__ import annotations

from ..convergence import ConvergenceTolerances
from ..experiment import Limits
from ..servo import EndStops, Servo
from ..validity import ValidityCriteria

_NUMBER = (int, float)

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
#: The default of a key that must be given.
REQUIRED = object()
SCHEMA = {
    "name": (str, None),
    "description": (str, ""),
    # metrics of one's own for the summary: import paths or registered names (trep_pin.metrics)
    "metrics": (list, []),
    "robot": {
        "urdf": (str, REQUIRED),
        # the URDF's own compliant joints; or, instead, robot.mount (trep_pin.mount)
        "base": {
            "joints": (list, None),
            "stiffness": ((int, float, list), None),
            "damping": ((int, float, list), None),
        },
        "mount": {
            "axes": (list, REQUIRED),
            "stiffness": ((int, float, list), REQUIRED),
            "damping": ((int, float, list), 0.0),
            "mass": (_NUMBER, REQUIRED),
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
            "frame": (str, REQUIRED),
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
        "type": (str, REQUIRED),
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
        "duration": (_NUMBER, REQUIRED),
        "timing": (str, None),
        # tasks with orientation axes: {type: hold} or
        # {type: interpolate, end_rpy_deg: [r, p, y], timing: smooth, duration: ..}
        "orientation": (dict, None),
    },
    "gains": {
        "K": ((int, float, list), REQUIRED),
        "g_b": ((int, float, list), 0.0),
        "b_b": (_NUMBER, None),
    },
    "resolver": {
        "name": (str, REQUIRED),
        "params": (dict, None),
        # the joint-limit guard on every resolver's command (trep_pin.limits.LimitGuard):
        # true, false, or {horizon: [s], velocity_scale: (0, 1]}
        "joint_limits": ((bool, dict), True),
    },
    "simulation": {
        "duration": (_NUMBER, REQUIRED),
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
            "rms_e_track": (_NUMBER, ConvergenceTolerances.rms_e_track),
            "rms_e_rot": (_NUMBER, ConvergenceTolerances.rms_e_rot),
            "rms_xi_last_2s": (_NUMBER, ConvergenceTolerances.rms_xi_last_2s),
            "max_abs_dq_cmd": (_NUMBER, ConvergenceTolerances.max_abs_dq_cmd),
            "det_Jvs_sign_changes": (_NUMBER, ConvergenceTolerances.det_Jvs_sign_changes),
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
#: Keys whose values are numbers throughout: a list of them (nested for a matrix), or a
#: mapping of joints or links to them; ``true`` or ``'10'`` in one is refused, as alone.
NUMERIC_KEYS = frozenset(
    {
        *(f"robot.base.{k}" for k in ("stiffness", "damping")),
        *(f"robot.mount.{k}" for k in ("stiffness", "damping", "inertia", "com", "max_deflection",
                                        "plate", "pose.xyz", "pose.rpy")),
        "robot.masses",
        "robot.locked_joints",
        "robot.joint_limits",
        *(f"initial.{k}" for k in ("q", "q_deg", "xi", "xi_offset", "xi_rate")),
        *(f"path.{k}" for k in ("centre", "start", "end", "position")),
        "gains.K",
        "gains.g_b",
    }
)  # fmt: skip
#: Sections that may be left out: their keys take their defaults.
OPTIONAL_SECTIONS = {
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
ABSENT_SECTIONS = {"robot.mount"}


#: Recipe keys that were renamed, with their new names.
RENAMED_KEYS = {"initial.dxi": "initial.xi_rate"}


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
