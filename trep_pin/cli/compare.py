"""``trep-pin compare RECIPE... [--resolvers ...] [--out DIR]``: see :mod:`trep_pin.compare`."""

from __future__ import annotations

import argparse
import time
from typing import TYPE_CHECKING

from ..exceptions import add_note, first_of_failures
from ..signals import exit_status
from .options import (
    add_check_convergence,
    add_deflection_scale,
    add_out,
    add_recipes,
    check_interrupted,
    converged,
    convergence_flag,
    none_checked,
    short_window,
    unchecked,
)
from .progress import Progress

if TYPE_CHECKING:  # the command's modules are imported when it runs: --help stays quick
    from ..compare import CompareResult

_RESOLVERS_HELP = (
    "run every recipe once per resolver: NAME or NAME:KEY=VALUE;KEY=VALUE, entries separated "
    "by commas (quote ';' in the shell), e.g. 'pinv,pinv_sc:mode=damped;lam=3e-5'; may be "
    "repeated. The recipe's own resolver without parameters keeps the recipe's parameters; "
    "others replace them"
)


def add_subcommand(subparsers) -> None:
    """Add ``compare`` to an argparse sub-parsers object (``func=cmd_compare``)."""
    p = subparsers.add_parser(
        "compare",
        help="run recipes one after the other and compare them in one figure, table and recording",
        description=(
            "Run recipes (or one recipe with several resolvers) in-process and write "
            "compare.png, comparison.md, comparison.csv and comparison.rrd into one folder."
        ),
    )
    add_recipes(p)
    p.add_argument("--resolvers", action="append", metavar="SPEC", help=_RESOLVERS_HELP)
    add_out(p, "output folder (default: runs/compare, or runs/compare-<recipe> for one recipe)")
    add_deflection_scale(p)
    add_check_convergence(
        p,
        "check every run against a reference integration (RK4, finer): a not_converged "
        "warning where a summary figure moves beyond its tolerance",
    )
    p.set_defaults(func=cmd_compare)


def progress_bars():
    """A ``progress(label, step, steps)`` that draws one bar per label, and its bars."""
    bars: dict[str, Progress] = {}

    def progress(label: str, step: int, steps: int) -> None:
        if label not in bars:
            for bar in bars.values():
                bar.done()
            bars.clear()
            bars[label] = Progress(label)
        bars[label](step, steps)

    return progress, bars


def print_comparison(res: CompareResult, wall: float | None = None) -> None:
    """How each run ended, its warnings, its convergence check, the table, where the files
    are; ``wall``: the command's wall time [s] (default: the runs' simulations')."""
    from ..compare import comparison_table

    if res.replaced:
        print(f"  (replaced the earlier comparison in {res.out_dir})")
    for row in res.rows:
        state = row["status"] if row["completed"] else f"{row['status'].upper()} - {row['reason']}"
        warned = f", {len(row['warnings'])} warning(s)" if row["warnings"] else ""
        print(f"  {row['run']}: {state}{warned}")
        for w in row["warnings"]:
            print(f"    warning {w['code']}: {w['message']}")
        for line in (converged(row), unchecked(row)):
            if line:
                print(line)
    print()
    print(comparison_table(res.rows))
    simulated = sum(row["t_end"] for row in res.rows)
    if wall is None:
        wall = sum(row["sim_wall_time_s"] for row in res.rows)
    print(
        f"\n{len(res.rows)} run(s), {simulated:.1f} s simulated in {wall:.1f} s of wall time; "
        f"files in {res.out_dir}/"
    )
    for note in (short_window(res.rows), none_checked(res.rows)):
        if note:
            print(note)
    if res.not_run:
        print(f"  not run (stopped before them): {', '.join(res.not_run)}")
    if res.stop_signal and not res.interrupted:
        if check_interrupted(res.rows[-1]):
            print("  (stopped during the last run's convergence check: no further run started)")
        else:
            print("  (stopped while the files were written: they are complete)")


def cmd_compare(args: argparse.Namespace) -> int:
    """``trep-pin compare``: exit status 0, or 130 after Ctrl-C (143 after SIGTERM).

    Raises:
        Exception: The error that stopped the first failed run, once the comparison is
            written and shown (exit status 1, as ``trep-pin run``'s).
    """
    from ..compare import compare, default_out_dir, parse_resolvers, recipe_resolvers, with_resolver
    from ..recipe import load_recipe

    t0 = time.perf_counter()
    specs = [spec for text in args.resolvers or [] for spec in parse_resolvers(text)]
    recipes = [load_recipe(path) for path in args.recipes]
    runs, origins = [], []
    for recipe in recipes:  # --resolvers, else the recipe's compare.resolvers, else itself
        own = specs or recipe_resolvers(recipe)
        runs += [_with(recipe, s, bool(specs), with_resolver) for s in own] if own else [recipe]
        origins += (
            [f"--resolvers '{s.name}'" for s in own]
            if specs
            else [f"compare.resolvers[{i}]" for i in range(len(own))] or [None]
        )
    out_dir = args.out if args.out is not None else default_out_dir(recipes)
    progress, bars = progress_bars()
    try:
        res = compare(
            runs,
            out_dir,
            progress,
            deflection_scale=args.deflection_scale,
            check_convergence=convergence_flag(args),
            origins=origins,
        )
    finally:
        for bar in bars.values():
            bar.done()
    print_comparison(res, time.perf_counter() - t0)  # with the convergence checks' runs
    if res.interrupted or res.stop_signal:
        return exit_status(res.stop_signal)
    if res.errors:  # shown as trep-pin run shows it: raised, the files written
        exc = first_of_failures(list(res.errors))
        add_note(exc, f"trep-pin: the comparison, with what the run recorded, is in {res.out_dir}/")
        raise exc
    return 0


def _with(recipe, spec, given: bool, with_resolver):
    """The recipe with the resolver of ``spec``; a value of ``--resolvers`` (``given``) that
    the recipe refuses is that option's error, not the recipe file's."""
    from ..exceptions import RecipeError, TrepPinError

    try:
        return with_resolver(recipe, spec)
    except RecipeError as exc:
        if not given:
            raise
        why = str(exc).removeprefix(f"{exc.source}: {exc.key}: ")
        raise TrepPinError(
            f"--resolvers {spec.name!r}: {exc.key}: {why} (with {exc.source})"
        ) from None
