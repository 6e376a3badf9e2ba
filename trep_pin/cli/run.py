"""``trep-pin run RECIPE... [--out DIR]``: each recipe into its run folder."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from ..exceptions import TrepPinError, first_of_failures
from ..signals import exit_status, received, signal_name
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
    from ..experiment import Experiment
    from ..job import JobResult
    from ..recipe import Recipe


def add_subcommand(subparsers) -> None:
    """Add ``run`` to an argparse sub-parsers object (``func=cmd_run``)."""
    r = subparsers.add_parser("run", help="run recipes; each writes <out>/<recipe name>/")
    add_recipes(r)
    add_out(r, "parent folder of the run folders (default: runs)", default=Path("runs"))
    r.add_argument("--no-recording", action="store_true", help="skip recording.rrd")
    add_check_convergence(
        r,
        "run each recipe again with a reference integration (RK4, finer) and warn "
        "(not_converged) where a summary figure moves beyond its tolerance "
        "(recipe: validity.convergence)",
    )
    add_deflection_scale(r)
    r.set_defaults(func=cmd_run)


def build_all(paths: list[Path]) -> list[tuple[Recipe, Experiment]]:
    """:func:`trep_pin.job.build_recipes`, imported when the command runs."""
    from ..job import build_recipes

    return build_recipes(paths)


def check_folders(out: Path, recipes: list[Recipe]) -> None:
    """Every run folder the recipes will write, checked before the first run: one that may
    not be replaced (another command's, not empty, a file) once stopped the command after
    the runs before it were written, its exit status saying that nothing was."""
    from ..outputs import run_folder

    for recipe in recipes:
        run_folder(Path(out) / recipe.name).check()


def run_one(recipe: Recipe, exp: Experiment, args: argparse.Namespace) -> JobResult:
    """One built recipe into its run folder, with a progress bar (and one for the reference)."""
    from ..job import run_recipe

    prog = Progress(recipe.name)
    ref = Progress(f"{recipe.name} (reference)")
    bars = [prog]

    def reference(step, steps):
        if len(bars) == 1:  # the run is over: its bar is done, the reference's starts
            prog.done()
            bars.append(ref)
        ref(step, steps)

    try:
        return run_recipe(
            recipe,
            args.out,
            prog,
            recording=False if args.no_recording else None,
            deflection_scale=args.deflection_scale,
            check_convergence=convergence_flag(args),
            reference_progress=reference,
            experiment=exp,
            recording_process=True,  # Rerun imported by a child while the run simulates
        )
    finally:
        bars[-1].done()


def print_run(res: JobResult) -> None:
    """How the run ended, its warnings, its convergence check."""
    s = res.summary
    if res.replaced:
        print(f"  (replaced the earlier run in {res.out_dir})")
    state = s["status"] if s["status"] == "completed" else s["status"].upper()
    why = "" if s["completed"] else f" - {s['reason']}"
    warned = f", {len(s['warnings'])} warning(s)" if s["warnings"] else ""
    print(f"  {s['recipe']}: {state}{why}{warned}; files in {res.out_dir}/")
    for w in s["warnings"]:
        print(f"    warning {w['code']}: {w['message']}")
    for line in (converged(s), unchecked(s)):
        if line:
            print(line)


def cmd_run(args: argparse.Namespace) -> int:
    """``trep-pin run``: exit status 0, or 130 after Ctrl-C (143 after SIGTERM)."""
    from ..outputs import summary_table

    if args.no_recording and args.deflection_scale is not None:
        raise TrepPinError(
            "--deflection-scale: it scales the recording's 3D view, which --no-recording "
            "leaves out; give one of them"
        )
    rows, errors = [], []
    status = 0
    built = build_all(args.recipes)
    check_folders(args.out, [recipe for recipe, _ in built])
    for recipe, exp in built:
        seen = len(received())
        try:
            res = run_one(recipe, exp, args)
        except Exception as exc:  # a run stopped by its code's error: kept, the next runs
            if getattr(exc, "trajectory", None) is None:
                raise
            errors.append(exc)
            rows.append(_failed(recipe, Path(args.out)))
            continue
        print_run(res)
        s = res.summary
        rows.append(s)
        if len(received()) > seen and not (s["interrupted"] or res.stop_signal):
            signum = received()[seen]  # raised where Python dropped it: the run went on
            print(f"  ({signal_name(signum)} came where it could not stop the run, which "
                  "ran to its end; no further run started)")  # fmt: skip
            status = exit_status(signum)
            break
        if s["interrupted"] or res.stop_signal:
            if not s["interrupted"]:
                when = (
                    "during its convergence check"
                    if check_interrupted(s)
                    else "while its files were written: they are complete"
                )
                print(f"  ({signal_name(res.stop_signal)} came {when}; no further run started)")
            status = exit_status(res.stop_signal)
            break
    print()
    print(summary_table(rows))
    wall = sum(s["wall_time_s"] for s in rows)
    simulated = sum(s["t_end"] for s in rows)
    print(f"\n{len(rows)} run(s), {simulated:.1f} s simulated in {wall:.1f} s of wall time")
    for note in (short_window(rows), none_checked(rows)):
        if note:
            print(note)
    if errors and not status:  # shown as one run's error is: raised, the files written
        raise first_of_failures(errors)
    return status


def _failed(recipe: Recipe, out_root: Path) -> dict:
    """The summary a run stopped by its code's error wrote, its line printed."""
    import json

    folder = out_root / recipe.name
    summary = json.loads((folder / "summary.json").read_text())
    print(f"  {recipe.name}: FAILED - {summary['reason']}; files in {folder}/")
    return summary
