"""The recipe's ``metrics`` list: metrics of one's own, added to the run's summary.

Each entry is an import path (``file.py:function``, relative to the recipe,
or ``package.module:function``) or the name of a metric registered in the
process (:func:`trep_pin.metrics.register_metric`).  The summary, the
comparison table and the sweep's rows carry each under its name (the
function's name for an import path); a sweep may colour its figure by it
(``sweep.metric``).

:func:`check_metrics` reads the files without running them (``trep-pin
check``); :func:`build_metrics` loads the functions, which runs their code.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .. import loading
from ..exceptions import RecipeError, TrepPinError
from ..metrics import MetricError, available_metrics, metric_function, name_taken
from .values import show

if TYPE_CHECKING:
    from .document import Recipe


def metric_names(recipe: Recipe) -> tuple[str, ...]:
    """The names the recipe's metrics take in the summary, in order (entries that are
    not strings are skipped: :func:`check_metrics` refuses them)."""
    names = []
    for spec in recipe.data.get("metrics") or ():
        if isinstance(spec, str):
            parts = loading.split_spec(spec)
            names.append(parts[1] if parts is not None else spec)
    return tuple(names)


def check_metrics(recipe: Recipe) -> None:
    """``metrics``: strings; registered names or import paths whose file or module
    exists and defines the function (read, not run); no name of a built-in figure
    or of a key of the summary (:func:`~trep_pin.metrics.name_taken`), and no name twice."""
    src, seen = recipe.source, {}
    for i, spec in enumerate(recipe.data.get("metrics") or ()):
        key = f"metrics[{i}]"
        if not isinstance(spec, str):
            raise RecipeError(
                src, key, f"expected an import path 'file.py:function' or a name, got {show(spec)}"
            )
        parts = loading.split_spec(spec)
        name = parts[1] if parts is not None else spec
        if why := name_taken(name):
            raise RecipeError(src, key, why)
        if parts is None and spec not in available_metrics():
            raise RecipeError(
                src,
                key,
                f"unknown metric {spec!r}; expected an import path 'file.py:function' or "
                f"'package.module:function', or one of the registered {available_metrics()}",
            )
        if name in seen:
            raise RecipeError(src, key, f"metric {name!r} is already metrics[{seen[name]}]")
        seen[name] = i
        if parts is not None:
            try:
                loading.inspect_user_code(spec, None, recipe.base_dir, "metric", MetricError)
            except TrepPinError as exc:
                raise RecipeError(src, key, str(exc)) from None


def build_metrics(recipe: Recipe) -> tuple[tuple[str, object], ...]:
    """The recipe's metrics as ``(name, function)`` pairs (this imports their code)."""
    out = []
    for i, spec in enumerate(recipe.data.get("metrics") or ()):
        try:
            out.append(metric_function(spec, recipe.base_dir))
        except TrepPinError as exc:
            raise RecipeError(recipe.source, f"metrics[{i}]", str(exc)) from None
    return tuple(out)
