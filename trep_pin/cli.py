"""Command line: ``trep-pin run RECIPE... [--out DIR]`` and friends."""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

from .exceptions import TrepPinError
from .outputs import summary_table
from .recipe import build_experiment, load_recipe
from .resolvers import available_resolvers


class Progress:
    """One status line per run, redrawn in place on a terminal."""

    def __init__(self, name: str, stream=None):
        self.name = name
        self.stream = sys.stderr if stream is None else stream  # the one of now, not of import
        self.tty = self.stream.isatty()
        self.t0 = time.perf_counter()
        self._last = 0

    def __call__(self, step: int, steps: int) -> None:
        pct = int(100 * step / steps) if steps else 100
        if self.tty:
            bar = "#" * (pct // 5) + "-" * (20 - pct // 5)
            el = time.perf_counter() - self.t0
            self.stream.write(f"\r  {self.name:<28} [{bar}] {pct:3d}%  {el:5.1f} s")
            self.stream.flush()
        elif pct // 25 != self._last // 25:
            self.stream.write(f"  {self.name}: {pct}%\n")
        self._last = pct

    def done(self):
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _scale(text: str) -> float:
    """A deflection scale factor: a finite number >= 1."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (math.isfinite(value) and value >= 1.0):
        raise argparse.ArgumentTypeError(f"expected a finite factor >= 1, got {text!r}")
    return value


def add_deflection_scale(parser: argparse.ArgumentParser) -> None:
    """The ``--deflection-scale S`` option of the commands that write recordings."""
    parser.add_argument(
        "--deflection-scale",
        type=_scale,
        default=None,
        metavar="S",
        help="draw the base deflection S times larger in the recording's 3D view "
        "(default: automatic, a round factor stated in the view)",
    )


def cmd_run(args) -> int:
    from .job import run_recipe

    recipes = []
    for path in args.recipes:  # validate all before running any
        recipe = load_recipe(path)
        build_experiment(recipe)
        recipes.append(recipe)
    names = [r.name for r in recipes]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise TrepPinError(
            f"two recipes have the same name {sorted(dup)}: their run folders would clash"
        )
    rows = []
    status = 0
    for recipe in recipes:
        prog = Progress(recipe.name)
        try:
            res = run_recipe(
                recipe,
                args.out,
                prog,
                recording=False if args.no_recording else None,
                deflection_scale=args.deflection_scale,
            )
        finally:
            prog.done()
        s = res.summary
        if res.replaced:
            print(f"  (replaced the earlier run in {res.out_dir})")
        state = (
            "completed" if s["completed"] else ("INTERRUPTED" if s["interrupted"] else "DIVERGED")
        )
        why = "" if s["completed"] else f" - {s['reason']}"
        print(f"  {recipe.name}: {state}{why}; files in {res.out_dir}/")
        rows.append(s)
        if s["interrupted"]:
            status = 130
            break
    print()
    print(summary_table(rows))
    wall = sum(s["wall_time_s"] for s in rows)
    simulated = sum(s["t_end"] for s in rows)
    print(f"\n{len(rows)} run(s), {simulated:.1f} s simulated in {wall:.1f} s of wall time")
    return status


def cmd_check(args) -> int:
    for path in args.recipes:  # a resolver of user code is read, not run
        exp = build_experiment(load_recipe(path), import_code=False)
        print(f"{path}: ok - {exp.robot!r}, {exp.resolver!r}, {exp.path!r}")
    return 0


def cmd_resolvers(args) -> int:
    from .resolvers import resolver_class

    for name in available_resolvers():
        doc = (resolver_class(name).__doc__ or "").strip().splitlines()[0]
        print(f"{name:<10} {doc}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="trep-pin",
        description="Redundant manipulators on compliant bases: run vibration-suppression recipes.",
        epilog="A recipe whose resolver is a Python file (file.py:Class) or a module runs that "
        "code: run, compare and sweep import it; check and singularities read the file without "
        "running it.",
    )
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run recipes; each writes <out>/<recipe name>/")
    r.add_argument("recipes", nargs="+", type=Path, help="YAML recipe files")
    r.add_argument(
        "--out",
        type=Path,
        default=Path("runs"),
        help="parent folder of the run folders (default: runs)",
    )
    r.add_argument("--no-recording", action="store_true", help="skip recording.rrd")
    add_deflection_scale(r)
    r.set_defaults(func=cmd_run)
    c = sub.add_parser(
        "check",
        help="validate recipes without running them (a resolver file is read, not run)",
    )
    c.add_argument("recipes", nargs="+", type=Path)
    c.set_defaults(func=cmd_check)
    s = sub.add_parser("resolvers", help="list the registered resolvers")
    s.set_defaults(func=cmd_resolvers)
    from . import compare, report, singularities, sweep

    singularities.add_subcommand(sub)
    compare.add_subcommand(sub)
    sweep.add_subcommand(sub)
    report.add_subcommand(sub)
    return p


def _format_warning(message, category, filename, lineno, line=None) -> str:
    """Warnings as one line for the command line (no source line)."""
    return f"trep-pin: warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    formatwarning, warnings.formatwarning = warnings.formatwarning, _format_warning
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except TrepPinError as exc:
        print(f"trep-pin: error: {exc}", file=sys.stderr)
        for note in getattr(exc, "__notes__", ()):
            print(note, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("trep-pin: interrupted", file=sys.stderr)
        return 130
    finally:
        warnings.formatwarning = formatwarning


if __name__ == "__main__":
    sys.exit(main())
