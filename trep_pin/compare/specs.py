"""The resolvers of a comparison: ``--resolvers`` entries and a recipe's ``compare.resolvers``.

Each entry is ``NAME`` or ``NAME:KEY=VALUE;KEY=VALUE``, entries separated by
commas; values are read like YAML in a recipe.  :func:`with_resolver` gives
the recipe run with one of them (see :mod:`trep_pin.compare`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from ..exceptions import RecipeError, TrepPinError
from ..experiment import Experiment
from ..recipe import Recipe, build_experiment, load_yaml
from ..resolvers import available_resolvers, resolver_class


@dataclass(frozen=True)
class ResolverSpec:
    """One entry of ``--resolvers``: a resolver name and, if given, its parameters."""

    name: str
    params: dict | None = None


def _split(text: str, sep: str) -> list[str]:
    """Split at ``sep`` outside brackets, so that list values keep their commas."""
    parts, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch == sep and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return parts


def _parse_entry(item: str) -> ResolverSpec:
    usage = "expected NAME or NAME:KEY=VALUE;KEY=VALUE, e.g. 'pinv_sc:mode=damped;lam=3e-5'"
    eq = item.find("=")
    params = None
    if eq < 0:
        name = item.rstrip(":")
        head, colon, rest = name.partition(":")
        if colon and head.strip() in available_resolvers():  # 'pinv_sc:lam', no '=': no import
            raise TrepPinError(
                f"--resolvers: {item!r}: parameter {rest.strip()!r} has no value; {usage}"
            )
    else:
        colon = item.rfind(":", 0, eq)
        if colon < 0:
            raise TrepPinError(f"--resolvers: {item!r}: {usage}")
        name, params = item[:colon].strip(), {}
        for pair in _split(item[colon + 1 :], ";"):
            if not pair.strip():
                continue
            key, sep, value = (s.strip() for s in pair.partition("="))
            if not sep or not key or not value:
                raise TrepPinError(f"--resolvers: {item!r}: parameter {pair.strip()!r}: {usage}")
            if key in params:  # as a recipe refuses a key given twice
                raise TrepPinError(f"--resolvers: {item!r}: parameter {key} given twice; keep one")
            try:
                params[key] = load_yaml(value)
            except yaml.YAMLError:
                raise TrepPinError(
                    f"--resolvers: {item!r}: parameter {key}: {value!r} is not a value"
                ) from None
    if not name:
        raise TrepPinError(f"--resolvers: {item!r}: no resolver name; {usage}")
    target, colon, attr = name.rpartition(":")
    if colon and target.endswith(".py") and not Path(target).is_absolute():
        name = f"{Path(target).resolve()}:{attr}"  # relative to where the command runs
    return ResolverSpec(name, params)


def parse_resolvers(text: str) -> list[ResolverSpec]:
    """Parse ``NAME[:KEY=VALUE;...],NAME...``; checks that every resolver exists.

    Raises:
        TrepPinError: Bad syntax, an unknown resolver or one that cannot be
            imported.
    """
    specs = []
    for item in _split(text, ","):
        if not item.strip():
            raise TrepPinError(f"--resolvers {text!r}: empty entry between commas")
        spec = _parse_entry(item.strip())
        try:
            resolver_class(spec.name)
        except TrepPinError as exc:
            raise TrepPinError(f"--resolvers: {exc}") from None
        specs.append(spec)
    return specs


def recipe_resolvers(recipe: Recipe) -> list[ResolverSpec]:
    """The resolvers of the recipe's ``compare.resolvers`` section (checked at load), or [].

    Each entry is a name (the recipe's own resolver keeps its parameters) or
    ``{name: NAME, params: {...}}``; a ``file.py:Class`` is relative to the
    recipe, as ``resolver.name`` is.
    """
    entries = recipe.data["compare"]["resolvers"] or []
    out = []
    for entry in entries:
        if isinstance(entry, str):
            out.append(ResolverSpec(entry))
        else:
            out.append(ResolverSpec(entry["name"], dict(entry.get("params") or {})))
    return out


def with_resolver(recipe: Recipe, spec: ResolverSpec) -> Recipe:
    """The recipe run with another resolver (see the module docstring for the parameters)."""
    if spec.name == recipe.data["resolver"]["name"] and spec.params is None:
        return recipe
    overrides: dict[str, object] = {"resolver.name": spec.name, "resolver.params": spec.params}
    if "b_b" in (recipe.raw.get("gains") or {}):
        overrides["gains.b_b"] = None
    return recipe.with_overrides(overrides)


def build_compared(
    recipe: Recipe, origin: str | None = None, import_code: bool = True
) -> Experiment:
    """:func:`~trep_pin.recipe.build_experiment` of a recipe run with another resolver
    (:func:`with_resolver`), an error of its resolver section named by ``origin``, where
    the entry came from (``compare.resolvers[1]``, with ``.params`` where the error is
    in them; ``--resolvers 'NAME'``), not by the ``resolver`` key it stands in for."""
    try:
        return build_experiment(recipe, import_code=import_code)
    except RecipeError as exc:
        entry = exc.key in ("resolver", "resolver.name") or exc.key.startswith("resolver.params")
        if origin is None or not entry:  # not what the entry gives (joint_limits, ...)
            raise
        text = str(exc).removeprefix(f"{exc.source}: {exc.key}: ")
        key = origin + exc.key.removeprefix("resolver") if origin.startswith("compare.") else origin
        raise RecipeError(exc.source, key, text) from None
