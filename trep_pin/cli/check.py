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
    """Build each recipe; a resolver of user code is read, not run."""
    from ..recipe import build_experiment, load_recipe

    for path in args.recipes:
        exp = build_experiment(load_recipe(path), import_code=False)
        print(f"{path}: ok - {exp.robot!r}, {exp.resolver!r}, {exp.path!r}")
    return 0
