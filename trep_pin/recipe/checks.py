"""Value checks that need no robot model (the types were checked already)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

from ..equilibrium import EQUILIBRIUM_MODES
from ..exceptions import RecipeError, TrepPinError
from ..folders import name_problem
from ..limits import LimitGuard
from ..mount import Mount, MountError, from_recipe_section, joint_name
from ..paths import TIMINGS
from ..simulation import INTEGRATORS
from ..task import ORIENTATION_AXES, POSITION_AXES, TASK_AXES
from .schema import SCHEMA
from .sweep_section import check_sweep
from .values import is_number, show, to_numbers

if TYPE_CHECKING:
    from .document import Recipe


def check_values(recipe: Recipe) -> None:
    """Value checks that need no model (types were checked already)."""
    d, src = recipe.data, recipe.source
    _check_name(recipe)
    p = d["path"]
    if p["type"] not in ("arc", "line", "hold"):
        raise RecipeError(
            src, "path.type", f"expected 'arc', 'line' or 'hold', got {show(p['type'])}"
        )
    allowed = {
        "arc": {"centre", "radius", "start_angle_deg", "sweep_deg", "direction", "plane"},
        "line": {"start", "end"},
        "hold": {"position"},
    }[p["type"]] | {"type", "duration", "timing", "orientation"}
    for key in recipe.raw["path"]:
        if key not in allowed:
            raise RecipeError(
                src,
                f"path.{key}",
                f"not used by a {show(p['type'])} path; expected {sorted(allowed)}",
            )
    if p["type"] == "arc" and p["radius"] is None:
        raise RecipeError(src, "path.radius", "missing; expected the arc radius in metres")
    if p["type"] == "arc" and not p["radius"] > 0:
        raise RecipeError(src, "path.radius", f"expected a positive radius [m], got {p['radius']}")
    if p["type"] == "line" and p["end"] is None:
        raise RecipeError(src, "path.end", "missing; expected the end point of the line [m]")
    if p["direction"] not in ("ccw", "cw"):
        raise RecipeError(
            src, "path.direction", f"expected 'ccw' or 'cw', got {show(p['direction'])}"
        )
    if p["timing"] is not None and p["timing"] not in TIMINGS:
        raise RecipeError(
            src, "path.timing", f"expected one of {list(TIMINGS)}, got {show(p['timing'])}"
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
    if s["substeps"] != "auto" and (isinstance(s["substeps"], str) or s["substeps"] < 1):
        raise RecipeError(
            src,
            "simulation.substeps",
            f"expected an integer >= 1 or 'auto', got {s['substeps']!r}",
        )
    _check_steps(recipe)
    if s["equilibrium"] not in EQUILIBRIUM_MODES:
        raise RecipeError(
            src,
            "simulation.equilibrium",
            f"expected one of {list(EQUILIBRIUM_MODES)}, got {show(s['equilibrium'])}",
        )
    if s["integrator"] not in INTEGRATORS:
        raise RecipeError(
            src,
            "simulation.integrator",
            f"expected one of {list(INTEGRATORS)}, got {show(s['integrator'])}",
        )
    for key in ("bandwidth", "damping_ratio"):
        if not (s["servo"][key] > 0 and math.isfinite(s["servo"][key])):
            raise RecipeError(
                src,
                f"simulation.servo.{key}",
                f"expected a finite number > 0, got {s['servo'][key]}",
            )
    stops = s["end_stops"]
    if not (stops["bandwidth"] > 0 and math.isfinite(stops["bandwidth"])):
        raise RecipeError(
            src,
            "simulation.end_stops.bandwidth",
            f"expected a finite number > 0 [rad/s], got {stops['bandwidth']}",
        )
    if not (stops["damping_ratio"] >= 0 and math.isfinite(stops["damping_ratio"])):
        raise RecipeError(
            src,
            "simulation.end_stops.damping_ratio",
            f"expected a finite number >= 0, got {stops['damping_ratio']}",
        )
    for key in ("max_deflection", "max_velocity_factor"):
        v = s["limits"][key]
        if v is not None and not v > 0:
            raise RecipeError(src, f"simulation.limits.{key}", f"expected > 0, got {v}")
    if not s["start_tolerance"] >= 0:
        raise RecipeError(
            src,
            "simulation.start_tolerance",
            f"expected a distance >= 0 [m], got {s['start_tolerance']}",
        )
    _check_base(recipe)
    _check_task(recipe)
    _check_joint_limits(recipe)
    for link, mass in (d["robot"]["masses"] or {}).items():
        if not is_number(mass) or not mass > 0 or not math.isfinite(mass):
            raise RecipeError(
                src, f"robot.masses.{link}", f"expected a positive mass [kg], got {show(mass)}"
            )
    for key, seed in (
        ("simulation.sensor_noise.seed", s["sensor_noise"]["seed"]),
        ("sweep.seed", d["sweep"]["seed"]),
    ):
        if seed < 0:
            raise RecipeError(src, key, f"expected a seed: an integer >= 0, got {seed}")
    noise = s["sensor_noise"]["deflection"]
    if not (noise >= 0 and math.isfinite(noise)):
        raise RecipeError(
            src,
            "simulation.sensor_noise.deflection",
            f"expected a standard deviation >= 0 [m or rad], got {noise}",
        )
    _check_validity(recipe)
    if "sweep" in recipe.raw:
        check_sweep(recipe)
    _check_compare(recipe)


def _check_name(recipe: Recipe) -> None:
    """``name``: the run folder's name, so one plain path component (see
    :func:`~trep_pin.folders.name_problem`)."""
    problem = name_problem(recipe.name)
    if problem is None:
        return
    given = (recipe.raw or {}).get("name") is not None
    what = f"{recipe.name!r}" if given else f"not given, and the file name gives {recipe.name!r}"
    raise RecipeError(
        recipe.source,
        "name",
        f"{what}: it {problem}; expected a folder name (the run folder is <out>/<name>), "
        "e.g. 'trep_r_pinv'",
    )


def _check_validity(recipe: Recipe) -> None:
    """``validity``: positive finite thresholds, a saturation share in [0, 1)."""
    v, src = recipe.data["validity"], recipe.source
    for key in ("tracking_error", "orientation_error", "tracking_time", "limit_band"):
        if not (v[key] > 0 and math.isfinite(v[key])):
            raise RecipeError(src, f"validity.{key}", f"expected a finite number > 0, got {v[key]}")
    f = v["saturation_fraction"]
    if not 0 <= f < 1:
        raise RecipeError(
            src, "validity.saturation_fraction", f"expected a share of steps in [0, 1), got {f}"
        )
    for key, value in v["convergence"].items():
        if key != "check" and not (value > 0 and math.isfinite(value)):
            raise RecipeError(
                src,
                f"validity.convergence.{key}",
                f"expected a finite relative tolerance > 0, got {value}",
            )


def _check_steps(recipe: Recipe) -> None:
    """The number of control and physics steps: at least one, at most the recipe's limits.

    A run takes ``round(duration / control_period)`` control steps, each of
    ``substeps`` physics steps, and keeps a row per control step; the path is
    sampled at the control period too.  ``simulation.max_steps`` and
    ``simulation.max_physics_steps`` bound them (see :mod:`.schema`).
    """
    s, src = recipe.data["simulation"], recipe.source
    duration, period = float(s["duration"]), float(s["control_period"])
    max_steps, max_physics = s["max_steps"], s["max_physics_steps"]
    for key, value in (
        ("simulation.max_steps", max_steps),
        ("simulation.max_physics_steps", max_physics),
    ):
        if value < 1:
            raise RecipeError(src, key, f"expected an integer >= 1, got {value}")
    steps = duration / period  # finite positive numbers (checked), the ratio may be inf
    if steps > max_steps:
        # name the duration when it is too long even at the default period
        default = SCHEMA["simulation"]["control_period"][1]
        key = "duration" if duration / default > max_steps else "control_period"
        raise RecipeError(
            src,
            f"simulation.{key}",
            f"a run of {duration:g} s at a control period of {period:g} s takes {steps:.3g} "
            f"control steps, more than simulation.max_steps = {max_steps} (the trajectory keeps "
            "a row per step); shorten the run, lengthen the control period, or raise "
            "simulation.max_steps",
        )
    if period > duration:
        raise RecipeError(
            src,
            "simulation.control_period",
            f"{period:g} s is longer than the run (simulation.duration = {duration:g} s); "
            "expected a control period of at most the duration",
        )
    # 'auto' is chosen from the model at the start, at most AUTO_MAX_SUBSTEPS: checked there
    substeps = 1 if s["substeps"] == "auto" else s["substeps"]
    physics = round(steps) * substeps
    if physics > max_physics:
        raise RecipeError(
            src,
            "simulation.substeps",
            f"{s['substeps']} sub-steps per control step make {physics:.3g} physics steps over "
            f"the run, more than simulation.max_physics_steps = {max_physics}; lower the "
            "sub-steps or raise simulation.max_physics_steps",
        )
    p = recipe.data["path"]
    for key, value in (
        ("path.duration", p["duration"]),
        ("path.orientation.duration", (p["orientation"] or {}).get("duration")),
    ):
        if is_number(value) and value / period > max_steps:
            raise RecipeError(
                src,
                key,
                f"a path of {value:g} s is {value / period:.3g} control periods of {period:g} s, "
                f"more than simulation.max_steps = {max_steps}; shorten it or raise "
                "simulation.max_steps",
            )


def _check_compare(recipe: Recipe) -> None:
    """``compare.resolvers``: registry names or import paths, or ``{name, params}``."""
    from ..resolvers import inspect_resolver, is_user_code, resolver_class

    entries = recipe.data["compare"]["resolvers"]
    if entries is None:
        return
    if not entries:
        raise RecipeError(
            recipe.source, "compare.resolvers", "expected at least one resolver, got []"
        )
    for i, entry in enumerate(entries):
        key = f"compare.resolvers[{i}]"
        if isinstance(entry, dict):
            extra = set(entry) - {"name", "params"}
            if extra or not isinstance(entry.get("name"), str):
                raise RecipeError(
                    recipe.source,
                    key,
                    f"expected a resolver name or {{name: NAME, params: {{...}}}}, got {show(entry)}",
                )
            if not isinstance(entry.get("params") or {}, dict):
                raise RecipeError(
                    recipe.source,
                    f"{key}.params",
                    f"expected a mapping, got {show(entry['params'])}",
                )
            name = entry["name"]
        elif isinstance(entry, str):
            name = entry
        else:
            raise RecipeError(
                recipe.source,
                key,
                f"expected a resolver name or {{name, params}}, got {show(entry)}",
            )
        target, colon, cls = name.rpartition(":")
        if colon and target.endswith(".py") and not Path(target).is_absolute():
            name = f"{(recipe.base_dir / target).resolve()}:{cls}"
        try:  # user code is read, not run: only trep-pin compare runs these
            if is_user_code(name):
                params = entry.get("params") if isinstance(entry, dict) else None
                inspect_resolver(name, params)
            else:
                resolver_class(name)
        except TrepPinError as exc:
            raise RecipeError(recipe.source, key, str(exc)) from None


_GUARD_KEYS = ("horizon", "velocity_scale", "margin")


def _check_joint_limits(recipe: Recipe) -> None:
    """``resolver.joint_limits`` (the guard) and ``robot.joint_limits`` (position limits)."""
    d, src = recipe.data, recipe.source
    guard = d["resolver"]["joint_limits"]
    if isinstance(guard, dict):
        for key in guard:
            if key not in _GUARD_KEYS:
                raise RecipeError(
                    src,
                    f"resolver.joint_limits.{key}",
                    f"unknown key; expected {list(_GUARD_KEYS)}",
                )
        h = guard.get("horizon", LimitGuard.horizon)
        if not (is_number(h) and math.isfinite(h) and h > 0):
            raise RecipeError(
                src, "resolver.joint_limits.horizon", f"expected a positive time [s], got {h!r}"
            )
        dt = d["simulation"]["control_period"]
        if h < dt:
            raise RecipeError(
                src,
                "resolver.joint_limits.horizon",
                f"expected at least the control period ({dt} s), got {h} s: a shorter horizon "
                "lets a joint pass its limit within one period",
            )
        c = guard.get("velocity_scale", LimitGuard.velocity_scale)
        if not (is_number(c) and 0 < c <= 1):
            raise RecipeError(
                src,
                "resolver.joint_limits.velocity_scale",
                f"expected a number in (0, 1], got {c!r}",
            )
        m = guard.get("margin", LimitGuard.margin)
        if not (is_number(m) and math.isfinite(m) and m >= 0):
            raise RecipeError(
                src,
                "resolver.joint_limits.margin",
                f"expected a distance >= 0 [rad or m], got {m!r}",
            )
    for joint, value in (d["robot"]["joint_limits"] or {}).items():
        key = f"robot.joint_limits.{joint}"
        if not (isinstance(value, list) and len(value) == 2 and all(is_number(x) for x in value)):
            raise RecipeError(src, key, f"expected [lower, upper] [rad or m], got {value!r}")
        if not all(math.isfinite(x) for x in value):
            raise RecipeError(src, key, f"expected finite numbers, got {value!r}")
        if not value[0] < value[1]:
            raise RecipeError(src, key, f"expected lower < upper, got {value!r}")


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
                src,
                "robot.task.axes",
                f"unknown axis {show(a)}; expected axes among {list(TASK_AXES)}",
            )
    if len(set(axes)) != len(axes):
        twice = next(a for a in axes if axes.count(a) > 1)
        raise RecipeError(src, "robot.task.axes", f"axis {show(twice)} given twice in {show(axes)}")
    p = d["path"]
    positions = [a for a in axes if a in POSITION_AXES]
    if not positions and p["type"] != "hold":
        raise RecipeError(
            src,
            "path.type",
            f"a {show(p['type'])} path moves the position, but the task axes {axes} have no "
            "position axis (x, y, z); use a 'hold' path with path.orientation",
        )
    if p["type"] == "arc" and len(positions) < 2:
        raise RecipeError(
            src,
            "path.type",
            f"an 'arc' path lies in a plane of two position axes, but the task axes {axes} "
            f"have {len(positions)}; add one to robot.task.axes or use a 'line' path",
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
    if not isinstance(kind, str) or kind not in _ORIENTATION_KEYS:
        raise RecipeError(
            src, "path.orientation.type", f"expected 'hold' or 'interpolate', got {show(kind)}"
        )
    for key in o:
        if key not in _ORIENTATION_KEYS[kind]:
            raise RecipeError(
                src,
                f"path.orientation.{key}",
                f"not used by a {show(kind)} orientation; expected {sorted(_ORIENTATION_KEYS[kind])}",
            )
    if kind == "interpolate":
        if o.get("end_rpy_deg") is None:
            raise RecipeError(
                src,
                "path.orientation.end_rpy_deg",
                "missing; expected the end orientation as roll, pitch, yaw [deg] (world axes)",
            )
        to_numbers(o["end_rpy_deg"], src, "path.orientation.end_rpy_deg", 3)
        timing = o.get("timing", "smooth")
        if timing not in TIMINGS:
            raise RecipeError(
                src,
                "path.orientation.timing",
                f"expected one of {list(TIMINGS)}, got {show(timing)}",
            )
        duration = o.get("duration", p["duration"])
        if not is_number(duration) or not duration > 0:
            raise RecipeError(
                src,
                "path.orientation.duration",
                f"expected a positive time [s], got {show(duration)}",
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
            src, "robot.base.joints", f"expected a list of joint names, got {show(joints)}"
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
