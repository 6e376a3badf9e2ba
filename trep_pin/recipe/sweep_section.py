"""The ``sweep`` section, read by ``trep-pin sweep`` only (:mod:`trep_pin.sweep`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ..exceptions import RecipeError
from .metrics_section import metric_names
from .schema import schema_entry
from .values import is_number, show

if TYPE_CHECKING:
    from .document import Recipe

#: Sweep modes: every combination of the parameters' values, or random samples.
SWEEP_MODES = ("grid", "random")
_SWEEP_SPEC_KEYS = {"values", "range", "num", "scale"}


def summary_metrics() -> tuple[str, ...]:
    """Names a sweep can report: the figures of :class:`trep_pin.metrics.Summary`.

    Plus ``sim_wall_time_s``, the simulation's wall time [s].
    """
    from ..metrics import Summary

    return (*Summary.names(), "sim_wall_time_s")


def excluded_warnings(sw: dict, source: str = "<sweep>") -> frozenset[str]:
    """The warning codes of ``sweep.exclude_warnings``: ``all`` (default), ``none`` or a list.

    A completed run with one of these warnings is not shown as a clean result
    in the sweep's figure, nor chosen as its best point.
    """
    from ..validity import WARNING_CODES

    value = sw.get("exclude_warnings", "all")
    if value == "all":
        return frozenset(WARNING_CODES)
    if value == "none":
        return frozenset()
    if isinstance(value, list) and all(isinstance(v, str) for v in value):
        unknown = [v for v in value if v not in WARNING_CODES]
        if not unknown:
            return frozenset(value)
        what = f"unknown warning code {show(unknown[0])}"
    else:
        what = f"got {show(value)}"
    raise RecipeError(
        source,
        "sweep.exclude_warnings",
        f"{what}; expected 'all', 'none' or a list of codes among {list(WARNING_CODES)}",
    )


def check_sweep(recipe: Recipe) -> None:
    """The ``sweep`` section: mode, metric, the parameters' keys and values, the size."""
    sw, src = recipe.data["sweep"], recipe.source
    if sw["max_points"] < 1:
        raise RecipeError(
            src, "sweep.max_points", f"expected an integer >= 1, got {sw['max_points']}"
        )
    if sw["mode"] not in SWEEP_MODES:
        raise RecipeError(src, "sweep.mode", f"expected 'grid' or 'random', got {show(sw['mode'])}")
    if sw["mode"] == "random" and (sw["samples"] is None or sw["samples"] < 1):
        raise RecipeError(
            src, "sweep.samples", f"expected the number of random samples >= 1, got {sw['samples']}"
        )
    metrics = (*summary_metrics(), *metric_names(recipe))
    if sw["metric"] not in metrics:
        raise RecipeError(
            src,
            "sweep.metric",
            f"unknown metric {show(sw['metric'])}; expected one of {list(metrics)}",
        )
    if sw["colour_scale"] not in ("auto", "linear", "log"):
        raise RecipeError(
            src,
            "sweep.colour_scale",
            f"expected 'auto', 'linear' or 'log', got {show(sw['colour_scale'])}",
        )
    excluded_warnings(sw, src)  # checks the key
    params = sw["parameters"]
    if not params:
        raise RecipeError(
            src,
            "sweep.parameters",
            "missing; expected dotted recipe keys, each with {values: [...]} or "
            "{range: [low, high], num: n}",
        )
    for key, spec in params.items():
        _check_parameter(key, spec, sw["mode"], src)
    _check_size(recipe)


def _check_parameter(key, spec, mode: str, src: str) -> None:
    """``sweep.parameters.<key>``: a recipe key outside ``sweep``, with values or a range."""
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
            f"expected {{values: [...]}} or {{range: [low, high], num: n}}, got {show(spec)}",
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
                src,
                f"{full}.values",
                f"expected a non-empty list of values, got {show(values)}",
            )
        for extra in ("num", "scale"):
            if extra in spec:
                raise RecipeError(src, f"{full}.{extra}", "only used with range, not values")
        return
    _check_range(full, spec, mode, src)


def _check_range(full: str, spec: dict, mode: str, src: str) -> None:
    """A swept ``range: [low, high]``, its ``num`` of values and its ``scale``."""
    rng = spec["range"]
    if (
        not isinstance(rng, list)
        or len(rng) != 2
        or not all(is_number(v) and math.isfinite(v) for v in rng)
    ):
        raise RecipeError(
            src, f"{full}.range", f"expected two finite numbers [low, high], got {show(rng)}"
        )
    num = spec.get("num")
    if mode == "grid" and num is None:
        raise RecipeError(src, f"{full}.num", "missing; expected the number of grid values >= 1")
    if num is not None and (not isinstance(num, int) or isinstance(num, bool) or num < 1):
        raise RecipeError(src, f"{full}.num", f"expected an integer >= 1, got {show(num)}")
    scale = spec.get("scale", "linear")
    if scale not in ("linear", "log"):
        raise RecipeError(src, f"{full}.scale", f"expected 'linear' or 'log', got {show(scale)}")
    if scale == "log" and not (rng[0] > 0 and rng[1] > 0):
        raise RecipeError(
            src, f"{full}.range", f"a log scale needs a positive range, got {show(rng)}"
        )


def sweep_size(sweep: dict) -> int:
    """Points of a checked ``sweep`` section before duplicates are merged.

    ``grid``: the product of the parameters' numbers of values; ``random``:
    ``samples``.  Computed without expanding anything.
    """
    if sweep["mode"] == "random":
        return int(sweep["samples"])
    counts = [
        len(spec["values"]) if "values" in spec else int(spec["num"])
        for spec in sweep["parameters"].values()
    ]
    return math.prod(counts)


def _check_size(recipe: Recipe) -> None:
    """A sweep of at most ``sweep.max_points`` points (each is a run)."""
    sw, src = recipe.data["sweep"], recipe.source
    size = sweep_size(sw)
    if size > sw["max_points"]:
        if sw["mode"] == "random":
            key, what = "sweep.samples", f"{size} samples"
        else:
            counts = " x ".join(
                str(len(spec["values"]) if "values" in spec else spec["num"])
                for spec in sw["parameters"].values()
            )
            key, what = "sweep.parameters", f"{counts} = {size:.3g} points"
        raise RecipeError(
            src,
            key,
            f"{what}, more than sweep.max_points = {sw['max_points']} (each point is a run); "
            "sweep fewer values or raise sweep.max_points",
        )
