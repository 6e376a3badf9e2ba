"""Command line: ``trep-pin run RECIPE... [--out DIR]`` and friends.

Exit statuses (every command):

===  ====================================================================
0    done (diverged runs included: a divergence is a result)
1    a run stopped by an error in the code (a resolver's bug; shown with
     its traceback, the run's files are written), or sweep points whose
     worker failed
2    bad input or a refused output folder (a recipe error, a folder
     trep-pin did not write, one being written by another process):
     nothing was run or written
3    an output could not be written (read-only or full disk, a path that
     is not a folder): the earlier folder is kept
130  stopped by SIGINT (Ctrl-C), 143 by SIGTERM, 129 by SIGHUP: what was
     recorded is written, marked ``interrupted``
===  ====================================================================
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time
import warnings
from pathlib import Path

from .exceptions import TrepPinError
from .folders import WriteError
from .outputs import summary_table
from .recipe import build_experiment, load_recipe
from .resolvers import available_resolvers
from .signals import exit_status, signal_name, stop_signals

EXIT_FAILED = 1  # a run stopped by an error in the code; sweep points that failed
EXIT_BAD_INPUT = 2  # bad input, or a refused output folder: nothing done
EXIT_WRITE_ERROR = 3  # an output could not be written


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
        ref = Progress(f"{recipe.name} (reference)")
        bars = [prog]

        def reference(step, steps, ref=ref, prog=prog, bars=bars):
            if len(bars) == 1:  # the run is over: its bar is done, the reference's starts
                prog.done()
                bars.append(ref)
            ref(step, steps)

        try:
            res = run_recipe(
                recipe,
                args.out,
                prog,
                recording=False if args.no_recording else None,
                deflection_scale=args.deflection_scale,
                check_convergence=True if args.check_convergence else None,
                reference_progress=reference,
            )
        finally:
            bars[-1].done()
        s = res.summary
        if res.replaced:
            print(f"  (replaced the earlier run in {res.out_dir})")
        state = s["status"] if s["status"] == "completed" else s["status"].upper()
        why = "" if s["completed"] else f" - {s['reason']}"
        warned = f", {len(s['warnings'])} warning(s)" if s["warnings"] else ""
        print(f"  {recipe.name}: {state}{why}{warned}; files in {res.out_dir}/")
        for w in s["warnings"]:
            print(f"    warning {w['code']}: {w['message']}")
        if s["convergence"] is not None and s["convergence"]["converged"]:
            print(
                f"    converged: every figure within its tolerance of {s['convergence']['reference']}"
            )
        rows.append(s)
        if s["interrupted"] or res.stop_signal:
            if not s["interrupted"]:
                print(
                    f"  ({signal_name(res.stop_signal)} came while its files were written: "
                    "they are complete; no further run started)"
                )
            status = exit_status(res.stop_signal)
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
    r.add_argument(
        "--check-convergence",
        action="store_true",
        help="run each recipe again with a reference integration (RK4, finer) and warn "
        "(not_converged) where a summary figure moves beyond its tolerance "
        "(recipe: validity.convergence)",
    )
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


class _PipeGuard:
    """A text stream that drops what is written once it cannot be written.

    ``trep-pin run ... | head`` closes the pipe early: the runs go on and
    their folders are written; what they would print is dropped (the file
    descriptor is pointed at ``os.devnull``) instead of a ``BrokenPipeError``.
    The same for other errors of the stream (a terminal that went away).
    """

    def __init__(self, stream):
        self._stream = stream
        self.closed_early = False

    def write(self, text: str) -> int:
        if not self.closed_early:
            try:
                return self._stream.write(text)
            except OSError:
                self._drop()
        return len(text)

    def flush(self) -> None:
        if not self.closed_early:
            try:
                self._stream.flush()
            except OSError:
                self._drop()

    def _drop(self) -> None:
        self.closed_early = True
        try:  # what is left in the stream's buffer is flushed there at exit
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self._stream.fileno())
            os.close(devnull)
        except (OSError, ValueError, AttributeError):
            pass

    def __getattr__(self, name):
        return getattr(self._stream, name)


def main(argv: list[str] | None = None) -> int:
    """The ``trep-pin`` command; returns its exit status (see the module docstring)."""
    formatwarning, warnings.formatwarning = warnings.formatwarning, _format_warning
    stdout, stderr = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _PipeGuard(stdout), _PipeGuard(stderr)
    try:
        with stop_signals():  # SIGTERM and SIGHUP stop a run as Ctrl-C does
            args = build_parser().parse_args(argv)
            return args.func(args)
    except WriteError as exc:
        print(f"trep-pin: error: {exc}", file=sys.stderr)
        return EXIT_WRITE_ERROR
    except TrepPinError as exc:
        print(f"trep-pin: error: {exc}", file=sys.stderr)
        for note in getattr(exc, "__notes__", ()):
            print(note, file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:
        signum = getattr(exc, "signum", signal.SIGINT)
        how = "interrupted" if signum == signal.SIGINT else f"stopped by {signal_name(signum)}"
        print(f"trep-pin: {how}", file=sys.stderr)
        return exit_status(signum)
    finally:
        sys.stdout.flush()  # here, where a closed pipe is caught, not at exit
        sys.stdout, sys.stderr = stdout, stderr
        warnings.formatwarning = formatwarning


if __name__ == "__main__":
    sys.exit(main())
