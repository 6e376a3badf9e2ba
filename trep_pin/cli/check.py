"""``trep-pin check RECIPE...``: validate recipes without running them."""

from __future__ import annotations

import argparse

from .options import add_recipes


def add_subcommand(subparsers) -> None:
    """Add ``check`` to an argparse sub-parsers object (``func=cmd_check``)."""
    c = subparsers.add_parser(
        "check",
        help="validate recipes without running them (a resolver file is read, not run)",
    )
    add_recipes(c, help=None)
    c.set_defaults(func=cmd_check)


def cmd_check(args: argparse.Namespace) -> int:
    """Build each recipe (and check its sweep's values) and each of its ``compare.resolvers``
    with it; a resolver of user code is read, not run."""
    from ..compare import recipe_resolvers, with_resolver
    from ..compare.specs import build_compared
    from ..recipe import build_experiment, load_recipe

    for path in args.recipes:
        recipe = load_recipe(path)
        exp = build_experiment(recipe, import_code=False)
        compared = recipe_resolvers(recipe)
        for i, spec in enumerate(compared):  # as trep-pin compare builds them before a run
            build_compared(with_resolver(recipe, spec), f"compare.resolvers[{i}]", False)
        swept = f", {len(compared)} resolvers to compare" if compared else ""
        if "sweep" in recipe.raw:  # its values, as trep-pin sweep checks them before a run
            from ..sweep import plan_sweep

            swept += f", a sweep of {len(plan_sweep(recipe, import_code=False).points)} points"
        print(f"{path}: ok - {exp.robot!r}, {exp.resolver!r}, {exp.path!r}{swept}")
    return 0
