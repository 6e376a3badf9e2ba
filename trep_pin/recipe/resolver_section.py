"""The resolvers a recipe names beyond ``resolver.name``: the guard and ``compare``.

``resolver.joint_limits`` sets up the joint-limit guard on every resolver's
command (:class:`~trep_pin.limits.LimitGuard`); ``compare.resolvers`` lists
the resolvers ``trep-pin compare`` runs the recipe with.  ``resolver.name``
and ``resolver.params`` are checked when the resolver is built
(:func:`~.build.build_experiment`).
"""

from __future__ import annotations

import math
import traceback
from pathlib import Path
from typing import TYPE_CHECKING

from ..exceptions import RecipeError, ResolverError, TrepPinError
from ..limits import LimitGuard
from ..resolvers import (
    Gains,
    Resolution,
    Resolver,
    inspect_resolver,
    is_user_code,
    make_resolver,
)
from ..run import first_command
from .values import is_number, show

if TYPE_CHECKING:
    from ..experiment import Experiment
    from ..robot import Robot
    from .document import Recipe

_GUARD_KEYS = ("horizon", "velocity_scale", "margin")


def check_guard(recipe: Recipe) -> None:
    """``resolver.joint_limits``: true, false or ``{horizon, velocity_scale, margin}``."""
    d, src = recipe.data, recipe.source
    guard = d["resolver"]["joint_limits"]
    if not isinstance(guard, dict):
        return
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


def check_compare(recipe: Recipe) -> None:
    """``compare.resolvers``: registry names or import paths, or ``{name, params}``."""
    entries = recipe.data["compare"]["resolvers"]
    if entries is None:
        return
    if not entries:
        raise RecipeError(
            recipe.source, "compare.resolvers", "expected at least one resolver, got []"
        )
    for i, entry in enumerate(entries):
        _check_compared(recipe, f"compare.resolvers[{i}]", entry)


def _check_compared(recipe: Recipe, key: str, entry) -> None:
    """One entry of ``compare.resolvers`` (user code read, not run)."""
    from ..resolvers import inspect_resolver, is_user_code, make_resolver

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
    params = entry.get("params") if isinstance(entry, dict) else None
    try:  # user code is read, not run: only trep-pin compare runs these
        if is_user_code(name):
            inspect_resolver(name, params)
        else:  # a built-in: built, so its parameters are checked as compare checks them
            make_resolver(name, params)
    except TrepPinError as exc:
        where = f"{key}.params" if getattr(exc, "field", None) == "params" and params else key
        raise RecipeError(recipe.source, where, str(exc)) from None


def build_resolver(recipe: Recipe, robot: Robot, gains: Gains, import_code: bool) -> Resolver:
    """The recipe's resolver, set up for the robot, its control period and the gains (user
    code read, not run, without ``import_code``)."""
    d, src = recipe.data, recipe.source
    res = d["resolver"]
    params = dict(res["params"] or {})
    if d["gains"]["b_b"] is not None:
        if "b_b" in params:
            raise RecipeError(src, "gains.b_b", "given twice: also in resolver.params.b_b")
        params["b_b"] = d["gains"]["b_b"]
    try:
        if not import_code and is_user_code(res["name"]):
            note = inspect_resolver(res["name"], params, recipe.base_dir)
            return _UnimportedResolver(res["name"], note)
        resolver = make_resolver(res["name"], params, recipe.base_dir)
    except TrepPinError as exc:
        if (
            d["gains"]["b_b"] is not None
            and exc.field in ("params", "params.b_b")
            and "b_b" in str(exc)
        ):
            raise RecipeError(
                src,
                "gains.b_b",
                f"{exc} (gains.b_b is a parameter of pinv_sc's constant and proportional modes)",
            ) from None
        raise RecipeError(src, f"resolver.{exc.field or 'name'}", str(exc)) from None
    try:  # set up here, where its errors have a recipe key; the run does not redo it
        resolver.begin(robot, float(d["simulation"]["control_period"]), gains)
    except TrepPinError as exc:  # parameters that do not fit the robot, or a robot unfit
        raise RecipeError(src, _resolver_key(exc), str(exc)) from None
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - a user resolver's setup(): SystemExit too
        raise RecipeError(src, "resolver.name", _set_up_failed(resolver, exc)) from None
    return resolver


def _set_up_failed(resolver: Resolver, exc: BaseException) -> str:
    """What a resolver's ``setup()`` or ``reset()`` raised, the method named, and where in
    its code (the line a traceback would end on)."""
    method, tb = "setup", exc.__traceback__
    while tb is not None:
        frame = tb.tb_frame
        if frame.f_code.co_name in ("setup", "reset") and frame.f_locals.get("self") is resolver:
            method = frame.f_code.co_name
        tb = tb.tb_next
    last = traceback.extract_tb(exc.__traceback__)[-1]
    where = f" ({Path(last.filename).name}, line {last.lineno}, in {last.name})"
    return f"{resolver!r}: {method}() failed: {type(exc).__name__}: {exc}{where}"


def check_first_command(recipe: Recipe, exp: Experiment) -> None:
    """The built-in resolver's command at the start, tried (:func:`~trep_pin.run.first_command`):
    what its run would refuse at the first step (``lam_rel`` of a start at an algorithmic
    singularity, ``epsilon_rel`` where J is zero) refused here, with the recipe's key.  A
    resolver of user code is not run before its run."""
    if is_user_code(recipe.data["resolver"]["name"]):
        return
    try:
        first_command(exp)
    except ResolverError as exc:
        raise RecipeError(recipe.source, _resolver_key(exc), f"at the start: {exc}") from None


def _resolver_key(exc: TrepPinError) -> str:
    """The recipe key of an error the set-up or the start of a resolver raised."""
    return "resolver.params" if exc.field == "params" else "resolver.name"


class _UnimportedResolver(Resolver):
    """Stands for a resolver of user code that was checked without running it.

    :func:`build_experiment` with ``import_code=False`` (``trep-pin check``)
    puts it in the experiment instead of importing the file or module; it
    says so in its ``repr`` and cannot solve.
    """

    def __init__(self, spec: str, note: str):
        self.spec = spec
        self.note = note

    def solve(self, kin, v_ref, ref) -> Resolution:
        raise ResolverError(
            f"resolver {self.spec!r} was not imported ({self.note}); build the experiment "
            "with import_code=True to run it"
        )

    def __repr__(self) -> str:
        return f"{self.spec} ({self.note})"
