"""The plan of a sweep: the recipe's ``sweep`` section expanded into checked points.

A point is the recipe with some dotted keys replaced; its id is a hash of
those overrides.  :func:`plan_sweep` checks every value before anything runs
and records the hashes that tell one sweep's folder from another's.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import packages
from ..exceptions import RecipeError
from ..recipe import Recipe, build_experiment, schema_entry

if TYPE_CHECKING:
    from ..robot import Robot


@dataclass(frozen=True)
class Point:
    """One run of a sweep: the recipe keys it replaces, and a stable id."""

    id: str
    overrides: dict


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep: its points and what to report.

    Attributes:
        recipe: The base recipe.
        parameters: The swept dotted keys, in the recipe's order.
        points: Distinct points (grid: the first parameter varies slowest).
        metric: Summary metric of the figure.
        definition: Hashes of the recipe, the sweep section and the files.
        files: The files the recipe names, shipped with each task.
        units: Unit of each metric, for labels.
    """

    recipe: Recipe
    parameters: tuple[str, ...]
    points: tuple[Point, ...]
    metric: str
    definition: dict
    files: tuple[dict, ...] = ()
    units: dict = field(default_factory=dict)

    @property
    def sweep(self) -> dict:
        return self.recipe.data["sweep"]

    def batch_task(self, points: list[Point]) -> dict:
        """The worker's input for several points, run in lockstep batches
        (:func:`~trep_pin.sweep.worker.run_batch`)."""
        return {"batch": [self.task(p) for p in points]}

    def task(self, point: Point) -> dict:
        """The worker's input for one point: plain, picklable data."""
        return {
            "id": point.id,
            "recipe_text": self.recipe.text,
            "source": str(Path(self.recipe.source).resolve()),
            "overrides": point.overrides,
            "files": self.files,
        }


def _digest(obj) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def value_key(value) -> str:
    """A hashable key of a parameter value (values may be lists)."""
    return json.dumps(value, sort_keys=True, default=str)


def is_number(value) -> bool:
    """A parameter value that is a number (an int or a float, not a bool)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def sort_key(value):
    """Order of parameter values: numbers by value, then the rest by their JSON text."""
    return (0, float(value), "") if is_number(value) else (1, 0.0, value_key(value))


def format_value(value) -> str:
    """A parameter value as labels show it: numbers to 4 significant digits."""
    return f"{value:.4g}" if is_number(value) else str(value)


def format_parameters(parameters: dict) -> str:
    """``key = value, ...`` of a row's parameters, for messages and labels."""
    return ", ".join(f"{k} = {format_value(v)}" for k, v in parameters.items())


def point_id(overrides: dict) -> str:
    """Stable id of a point: a hash of its overrides (12 hex digits)."""
    return _digest(overrides)[:12]


def _cast(key: str, x) -> int | float:
    """A generated number as the key wants it: an int for integer keys, else a float."""
    types = schema_entry(key)[0]
    types = types if isinstance(types, tuple) else (types,)
    if int in types and float not in types:
        return int(round(float(x)))
    return float(x)


def _grid_values(key: str, spec: dict) -> list:
    if "values" in spec:
        return list(spec["values"])
    lo, hi = spec["range"]
    make = np.geomspace if spec.get("scale") == "log" else np.linspace
    return [_cast(key, x) for x in make(lo, hi, spec["num"])]


def _random_values(key: str, spec: dict, n: int, rng: np.random.Generator) -> list:
    if "values" in spec:
        return [spec["values"][i] for i in rng.integers(len(spec["values"]), size=n)]
    lo, hi = spec["range"]
    if spec.get("scale") == "log":
        return [_cast(key, x) for x in np.exp(rng.uniform(math.log(lo), math.log(hi), n))]
    return [_cast(key, x) for x in rng.uniform(lo, hi, n)]


def expand(recipe: Recipe) -> list[dict]:
    """The overrides of every point of a recipe's sweep (duplicates kept).

    ``grid``: the product of the parameters' values, the first parameter
    varying slowest; a ``range`` gives ``num`` values from ``numpy.linspace``
    (``geomspace`` for ``scale: log``; ``num: 1`` gives the low end).
    ``random``: ``samples`` points drawn with ``numpy.random.default_rng(seed)``,
    parameter after parameter: a ``range`` uniformly (log-uniformly for
    ``scale: log``), ``values`` one of them with equal chances.  Integer keys
    get rounded values.
    """
    sw = recipe.data["sweep"]
    params = sw["parameters"] or {}
    if sw["mode"] == "grid":
        axes = [_grid_values(k, spec) for k, spec in params.items()]
        return [dict(zip(params, combo)) for combo in itertools.product(*axes)]
    rng = np.random.default_rng(sw["seed"])
    columns = [_random_values(k, spec, sw["samples"], rng) for k, spec in params.items()]
    return [dict(zip(params, row)) for row in zip(*columns)]


def _file_entry(key: str, written: str, path: Path, suffix: str = "", swept=None) -> list[dict]:
    """The file a recipe key names, as the plan ships it (``[]`` for a swept value whose file
    is not there: its points are 'invalid' rows, saying so)."""
    if swept is not None and not path.is_file():
        return []
    data = path.read_bytes()
    return [
        {
            "key": key,  # the recipe key that names the file
            "written": written,  # as the recipe writes it
            "path": str(path.resolve()),
            "name": path.name,
            "sha": hashlib.sha256(data).hexdigest(),  # of the bytes: the worker checks them
            # the bytes as text (undecodable bytes kept as surrogates: they encode back the same)
            "text": data.decode("utf-8", "surrogateescape"),
            "suffix": suffix,  # ":Class" of a resolver file
            # the swept value it is the file of (None: the recipe's own)
            "value": None if swept is None else written + suffix,
        }
    ]


def _recipe_files(recipe: Recipe, points: tuple[Point, ...]) -> tuple[dict, ...]:
    """The URDF, the resolver file and the metric files a recipe names, and those its swept
    ``robot.urdf`` and ``resolver.name`` values name (each with the ``value`` it is the file
    of: the worker takes it for the points of that value), hashed and shipped alike."""
    d, out = recipe.data, []
    swept = points[0].overrides if points else {}
    urdfs = {p.overrides["robot.urdf"] for p in points} if "robot.urdf" in swept else None
    names = {p.overrides["resolver.name"] for p in points} if "resolver.name" in swept else None
    for urdf in sorted(urdfs, key=str) if urdfs is not None else [d["robot"]["urdf"]]:
        # a package:// URDF is found by each worker in its own environment (trep_pin.packages)
        if isinstance(urdf, str) and not packages.is_package_uri(urdf):
            entry = _file_entry("robot.urdf", urdf, recipe.base_dir / urdf, swept=urdfs)
            out.extend(entry)
    for name in sorted(names, key=str) if names is not None else [d["resolver"]["name"]]:
        target, _, cls = name.rpartition(":") if isinstance(name, str) else ("", "", "")
        if target.endswith(".py"):
            path = recipe.base_dir / target
            out.extend(_file_entry("resolver.name", target, path, ":" + cls, swept=names))
    for i, spec in enumerate(d["metrics"]):
        target, _, function = spec.rpartition(":")
        if target.endswith(".py"):
            out.extend(
                _file_entry(f"metrics.{i}", target, recipe.base_dir / target, ":" + function)
            )
    return tuple(out)


def _point_error(exc: RecipeError, recipe: Recipe, key: str, where: str) -> RecipeError:
    msg = str(exc).removeprefix(f"{exc.source}: ")
    return RecipeError(recipe.source, key, f"{where}: {msg}")


def plan_sweep(recipe: Recipe, import_code: bool = True) -> SweepPlan:
    """Expand and check a recipe's sweep, before anything runs.

    Every value of every parameter (the two ends of a ``range``) is applied
    alone to the recipe, which re-validates types and values, and built
    (model, path, resolver; user code read, not run): an error about the
    value's own key refuses the sweep.  The base recipe and the first point
    are built.  A point that fails only in combination (e.g. a start that
    another value puts beyond the path) runs as a row with status ``invalid``.

    ``import_code=False`` (``trep-pin check``) reads a resolver of user code
    without running it, as :func:`~trep_pin.recipe.build_experiment` does.

    Raises:
        RecipeError: No sweep section, or a value the recipe does not take.
    """
    if "sweep" not in recipe.raw:
        raise RecipeError(
            recipe.source, "sweep", "missing section; expected the parameters to sweep"
        )
    sw = recipe.data["sweep"]
    params = tuple(sw["parameters"])
    points = _points(recipe)
    _check_values(recipe, params, points)
    exp = build_experiment(recipe, import_code)
    try:
        build_experiment(recipe.with_overrides(points[0].overrides), import_code)
    except RecipeError as exc:
        raise _point_error(exc, recipe, "sweep.parameters", f"at {points[0].overrides}") from None

    files = _recipe_files(recipe, points)
    definition = _definition(recipe, files)
    units = _units(exp.robot)
    return SweepPlan(recipe, params, points, sw["metric"], definition, files, units)


def _points(recipe: Recipe) -> tuple[Point, ...]:
    """The distinct points of the sweep, in the order :func:`expand` gives them first
    (``10``, ``10.0`` and ``1.0e+1`` of a number key are one point, its id the first's)."""
    unique: dict[str, tuple[str, dict]] = {}
    for overrides in expand(recipe):
        same = {k: _as_number_of(k, v) for k, v in overrides.items()}
        unique.setdefault(point_id(same), (point_id(overrides), overrides))
    return tuple(Point(i, o) for i, o in unique.values())


def _as_number_of(key: str, value):
    """A value as its key takes it, for telling points apart: an int of a key that takes
    floats is that float (in lists too)."""
    if isinstance(value, list):
        return [_as_number_of(key, v) for v in value]
    if not is_number(value) or isinstance(value, float):
        return value
    try:
        types = schema_entry(key)[0]
    except (KeyError, TypeError, ValueError):
        return value
    types = types if isinstance(types, tuple) else (types,)
    return float(value) if float in types or list in types else value


#: Points a value that failed alone is built at, to tell a combination from a bad value.
EVERYWHERE_TRIES = 64


def _check_values(recipe: Recipe, params: tuple[str, ...], points: tuple[Point, ...]) -> None:
    """Apply every value of every parameter alone (the ends of a ``range``) to the recipe."""
    sw = recipe.data["sweep"]
    for key in params:
        values = {value_key(p.overrides[key]): p.overrides[key] for p in points}
        if "range" in sw["parameters"][key]:  # numbers between two ends: check the ends
            values = {"lo": min(values.values()), "hi": max(values.values())}
        for value in values.values():
            try:  # the value's types and ranges, then what building it checks of the value
                build_experiment(recipe.with_overrides({key: value}), import_code=False)
            except RecipeError as exc:
                if exc.key == "sweep" or not _about(exc.key, key):
                    _fails_everywhere(recipe, key, value, points, exc)
                    continue  # an error of the value with the others: its point is invalid
                raise _point_error(
                    exc, recipe, f"sweep.parameters.{key}", f"value {value!r}"
                ) from None


def _fails_everywhere(recipe, key: str, value, points, exc: RecipeError) -> None:
    """Refuse ``value`` of ``key``, which failed alone at another key, where every point
    that has it fails too: a URDF that lacks the recipe's base joints is no combination, it
    is a value the recipe does not take.  Only where the value meets others (two points or
    more) and at most :data:`EVERYWHERE_TRIES` points have it; else its points run as
    rows ``invalid``."""
    mine = [p for p in points if value_key(p.overrides[key]) == value_key(value)]
    if not 2 <= len(mine) <= EVERYWHERE_TRIES:
        return
    for point in mine:
        try:
            build_experiment(recipe.with_overrides(point.overrides), import_code=False)
        except RecipeError:
            continue
        return  # a point where it works: the others are combinations, rows 'invalid'
    where = f"value {value!r}, in each of the {len(mine)} points that have it"
    raise _point_error(exc, recipe, f"sweep.parameters.{key}", where) from None


def _about(error_key: str, key: str) -> bool:
    """Whether an error at ``error_key`` is about the swept ``key`` (the same key, one
    within it, or the list or section it is an entry of: ``initial.q_deg`` for
    ``initial.q_deg.1``)."""
    return any(a == b or a.startswith(b + ".") for a, b in ((error_key, key), (key, error_key)))


def _definition(recipe: Recipe, files: tuple[dict, ...]) -> dict:
    """Hashes of what changes the runs: the recipe (without its name, description, outputs,
    sweep section and step limits), the sweep section (without what only the figure
    uses) and the files the recipe names."""
    sw = recipe.data["sweep"]
    data = copy.deepcopy(recipe.data)
    for key in ("name", "description", "output", "sweep"):
        data.pop(key, None)
    for key in ("max_steps", "max_physics_steps"):  # limits, which change no run
        data["simulation"].pop(key, None)
    unused = ("metric", "colour_scale", "max_points", "exclude_warnings")  # the figure's only
    unused += ("samples", "seed") if sw["mode"] == "grid" else ()
    return {
        "recipe": _digest(data),
        "sweep": _digest({k: v for k, v in sw.items() if k not in unused}),
        "files": {f["written"]: f["sha"] for f in files},
    }


def _units(robot: Robot) -> dict:
    """The unit of each metric the figure may show, for its labels."""
    prismatic = [robot.is_prismatic(b) for b in robot.base_joints]
    defl = "m" if all(prismatic) else ("rad" if not any(prismatic) else "m or rad")
    return {
        "t_end": "s",
        "max_abs_xi": defl,
        "rms_xi_last_2s": defl,
        "max_e_track": "m",
        "rms_e_track": "m",
        "max_abs_dq_cmd": "rad/s",
        "sim_wall_time_s": "s",
    }
