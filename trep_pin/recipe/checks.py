"""Value checks that need no robot model (the types were checked already).

:func:`check_values` runs them section by section, in a fixed order (the
first problem found is the one reported): the name, the path, the initial
state, the simulation, the robot, the resolver's guard, the validity
criteria, the metrics of one's own, the sweep and the compared resolvers.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ..equilibrium import EQUILIBRIUM_MODES
from ..exceptions import RecipeError
from ..folders import name_problem
from ..paths import TIMINGS
from ..simulation import INTEGRATORS
from .metrics_section import check_metrics
from .resolver_section import check_compare, check_guard
from .robot_section import check_base, check_joint_limits, check_masses, check_task
from .schema import SCHEMA
from .sweep_section import check_sweep
from .values import is_number, show

if TYPE_CHECKING:
    from .document import Recipe


def check_values(recipe: Recipe) -> None:
    """Value checks that need no model (types were checked already)."""
    _check_name(recipe)
    _check_path(recipe)
    _check_initial(recipe)
    _check_times(recipe)
    _check_steps(recipe)
    _check_path_steps(recipe)
    _check_simulation(recipe)
    check_base(recipe)
    check_task(recipe)
    check_guard(recipe)
    check_joint_limits(recipe)
    check_masses(recipe)
    _check_seeds(recipe)
    _check_noise(recipe)
    _check_validity(recipe)
    check_metrics(recipe)
    if "sweep" in recipe.raw:
        check_sweep(recipe)
    check_compare(recipe)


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


_PATH_KEYS = {
    "arc": {"centre", "radius", "start_angle_deg", "sweep_deg", "direction", "plane"},
    "line": {"start", "end"},
    "hold": {"position"},
}


def _check_path(recipe: Recipe) -> None:
    """``path``: its type, the keys that type uses, its direction, timing and duration."""
    p, src = recipe.data["path"], recipe.source
    if p["type"] not in ("arc", "line", "hold"):
        raise RecipeError(
            src, "path.type", f"expected 'arc', 'line' or 'hold', got {show(p['type'])}"
        )
    allowed = _PATH_KEYS[p["type"]] | {"type", "duration", "timing", "orientation"}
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


def _check_initial(recipe: Recipe) -> None:
    """``initial``: the arm in radians or degrees, the base absolute or as an offset."""
    ini, src = recipe.data["initial"], recipe.source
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


def _check_times(recipe: Recipe) -> None:
    """``simulation.duration`` and ``control_period`` positive, ``substeps`` >= 1 or auto."""
    s, src = recipe.data["simulation"], recipe.source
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


def _check_steps(recipe: Recipe) -> None:
    """The number of control and physics steps: at least one, at most the recipe's limits.

    A run takes ``round(duration / control_period)`` control steps, each of
    ``substeps`` physics steps, and keeps a row per control step.
    ``simulation.max_steps`` and ``simulation.max_physics_steps`` bound them
    (see :mod:`.schema`).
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


def _check_path_steps(recipe: Recipe) -> None:
    """The path, sampled at the control period, within ``simulation.max_steps`` too."""
    s, src = recipe.data["simulation"], recipe.source
    period, max_steps = float(s["control_period"]), s["max_steps"]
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


def _check_simulation(recipe: Recipe) -> None:
    """``simulation``: the equilibrium, the integrator, the servo and end stops, the limits."""
    s, src = recipe.data["simulation"], recipe.source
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
    _check_servo(recipe)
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


def _check_servo(recipe: Recipe) -> None:
    """``simulation.servo`` and ``simulation.end_stops``: finite, positive bandwidths."""
    s, src = recipe.data["simulation"], recipe.source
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


def _check_seeds(recipe: Recipe) -> None:
    """``simulation.sensor_noise.seed`` and ``sweep.seed``: integers >= 0."""
    d = recipe.data
    for key, seed in (
        ("simulation.sensor_noise.seed", d["simulation"]["sensor_noise"]["seed"]),
        ("sweep.seed", d["sweep"]["seed"]),
    ):
        if seed < 0:
            raise RecipeError(recipe.source, key, f"expected a seed: an integer >= 0, got {seed}")


def _check_noise(recipe: Recipe) -> None:
    """``simulation.sensor_noise.deflection``: a standard deviation >= 0."""
    noise = recipe.data["simulation"]["sensor_noise"]["deflection"]
    if not (noise >= 0 and math.isfinite(noise)):
        raise RecipeError(
            recipe.source,
            "simulation.sensor_noise.deflection",
            f"expected a standard deviation >= 0 [m or rad], got {noise}",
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
