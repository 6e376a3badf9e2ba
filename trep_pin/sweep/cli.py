"""``trep-pin sweep``: the subcommand and its report."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from ..exceptions import TrepPinError
from ..folders import folder_argument, name_problem
from ..signals import exit_status, signal_name


def add_subcommand(subparsers) -> argparse.ArgumentParser:
    """Add ``sweep RECIPE [--out DIR] [--workers N] [--backend local|ray] ...``."""
    p = subparsers.add_parser(
        "sweep",
        help="run a recipe's parameter sweep in parallel; writes results.csv and sweep.png",
        description="Run the points of a recipe's sweep section that the folder does not "
        "hold yet, then write results.csv, results.parquet and sweep.png.",
    )
    p.add_argument("recipe", type=Path, help="YAML recipe with a sweep section")
    p.add_argument(
        "--out",
        type=folder_argument,
        default=None,
        help="sweep folder (default: runs/sweep-<recipe name>)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="runs at a time: local processes (default: all cores) or Ray tasks",
    )
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local processes, or Ray (pip install 'trep-pin[ray]')",
    )
    p.add_argument(
        "--ray-address",
        default=None,
        help="Ray cluster address, e.g. auto or ray://head:10001 (default: start a local Ray)",
    )
    p.add_argument(
        "--restart",
        action="store_true",
        help="discard the folder's earlier results and run every point again",
    )
    p.add_argument(
        "--batch",
        type=int,
        default=None,
        metavar="N",
        help="points run together in lockstep by one worker (each run's figures are those "
        "of the run alone; 1: each point on its own; default: the points spread over two "
        "tasks per worker, at most 64 a task)",
    )
    p.set_defaults(func=cmd_sweep)
    return p


def default_folder_name(name: str) -> str:
    """``sweep-<recipe name>``, checked as a folder name (:func:`~trep_pin.folders.name_problem`).

    Raises:
        TrepPinError: The name is not a folder name (a recipe's name is
            checked at load, so only a name set by other means can fail).
    """
    folder = f"sweep-{name}"
    problem = name_problem(folder)
    if problem is not None:
        raise TrepPinError(
            f"sweep {name!r}: the default folder name {folder!r} {problem}; give one with --out"
        )
    return folder


def run_sweep(*args, **kwargs):
    """:func:`trep_pin.sweep.run_sweep`, imported when the command runs."""
    from .driver import run_sweep

    return run_sweep(*args, **kwargs)


def print_outcome(recipe, plan, rows: list[dict]) -> None:
    """The sweep's counts by status, its best point, and whether its points' convergence
    was checked."""
    from ..recipe.sweep_section import excluded_warnings
    from .plan import format_parameters
    from .store import idle_parameters, lowest_row, not_clean, status_counts, warned_text

    exclude = excluded_warnings(plan.sweep)
    n = status_counts(rows, exclude)
    bad = f", {n['failed']} failed" if n["failed"] else ""
    bad += f", {n['invalid']} could not start" if n["invalid"] else ""
    print(f"  {n['completed']} completed{warned_text(n)}, {n['diverged']} diverged{bad}")
    for key in idle_parameters(rows, plan):
        print(
            f"trep-pin: warning: {key} changed no run: the points that differ in it alone have "
            "the same figures (does the resolver, in its mode, use it?)",
            file=sys.stderr,
        )
    best = lowest_row(rows, plan.metric, exclude)
    if best is not None:
        where = format_parameters(best["parameters"])
        from ..metrics import LATE_WINDOW

        short = ""
        if plan.metric == "rms_xi_last_2s" and best.get("t_end", LATE_WINDOW) < LATE_WINDOW - 1e-9:
            short = f" (over its whole run of {best['t_end']:.3g} s, shorter than the window)"
        print(f"  lowest {plan.metric}: {best[plan.metric]:.4g} at {where}{not_clean(best)}{short}")
        if not recipe.data["validity"]["convergence"]["check"]:
            print(
                "  convergence not checked: validity.convergence.check: true in the recipe "
                "checks each point (5-40x its time)"
            )


def _print_runs(out, folder: Path, total: int) -> None:
    """What this call ran, found finished, or left, and its times."""
    if out.note:
        print(f"  {out.note}")
    left = total - len(out.rows)
    now = (
        f"{out.ran} run on the {out.backend}"
        if out.ran or out.crashed
        else f"none run, {left} left (stopped)"
        if out.interrupted and left
        else "nothing left to run"
    )
    print(f"  {out.resumed} found finished in {folder}/results.jsonl; {now}")
    if out.ran:
        print(
            f"  wall time {out.wall_time_s:.1f} s; the runs took {out.busy_time_s:.1f} s and "
            f"{out.cpu_time_s:.1f} s of CPU in all ({out.busy_time_s / out.wall_time_s:.2f} "
            "at a time on average)"
        )


def cmd_sweep(args) -> int:
    """``trep-pin sweep``: 0 when every point ran, 1 if some worker failed or some point's
    code stopped its run (``failed``), 130 after Ctrl-C (143 after SIGTERM)."""
    from ..recipe import load_recipe  # imported here: --help stays quick
    from .plan import plan_sweep

    recipe = load_recipe(args.recipe)
    plan = plan_sweep(recipe)
    folder = args.out if args.out is not None else Path("runs") / default_folder_name(recipe.name)
    total = len(plan.points)
    print(f"sweep {recipe.name}: {total} points over {' x '.join(plan.parameters)}")
    batch = {} if getattr(args, "batch", None) is None else {"batch": args.batch}
    out = run_sweep(
        plan, folder, args.backend, args.workers, args.ray_address, args.restart, **batch
    )
    _print_runs(out, folder, total)
    print_outcome(recipe, plan, out.rows)
    print(f"  files in {folder}/: {', '.join(p.name for p in out.files)}")
    for pid, err in out.crashed[:3]:
        print(f"trep-pin: point {pid} failed: {err}", file=sys.stderr)
    if out.interrupted:
        again = f"trep-pin sweep {args.recipe}" + (f" --out {args.out}" if args.out else "")
        how = (
            "interrupted"
            if out.stop_signal in (None, signal.SIGINT)
            else f"stopped by {signal_name(out.stop_signal)}"
        )
        left = total - len(out.rows)
        print(
            f"trep-pin: {how} with {left} of {total} points left; the finished ones are kept "
            f"in {folder}/results.jsonl. Resume with: {again}"
            if left
            else f"trep-pin: {how} once every point had run: the {total} are saved in {folder}/",
            file=sys.stderr,
        )
        return exit_status(out.stop_signal)
    if out.crashed:
        print(
            f"trep-pin: {len(out.crashed)} point(s) failed and were not saved; "
            "a rerun retries them",
            file=sys.stderr,
        )
        return 1
    failed = [r for r in out.rows if r["status"] == "failed"]
    for r in failed[:3]:  # its code raised: an error, as trep-pin run's exit status says
        print(f"trep-pin: point {r['id']} failed: {r['reason']}", file=sys.stderr)
    if failed:
        print(
            f"trep-pin: {len(failed)} point(s) stopped by an error of their code; their rows "
            f"(what they ran) are in {folder}/results.csv",
            file=sys.stderr,
        )
        return 1
    return 0
