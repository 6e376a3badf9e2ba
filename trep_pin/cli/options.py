"""Options that several commands share: recipes, ``--out``, ``--deflection-scale``,
``--check-convergence`` (and what ``run`` and ``compare`` say of a check not made)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..folders import folder_argument


def scale_factor(text: str) -> float:
    """A deflection scale factor: a finite number >= 1."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (math.isfinite(value) and value >= 1.0):
        raise argparse.ArgumentTypeError(f"expected a finite factor >= 1, got {text!r}")
    return value


def add_recipes(parser: argparse.ArgumentParser, help: str | None = "YAML recipe files") -> None:
    """The ``RECIPE...`` arguments."""
    parser.add_argument("recipes", nargs="+", type=Path, help=help)


def add_out(parser: argparse.ArgumentParser, help: str, default: Path | None = None) -> None:
    """The ``--out DIR`` option."""
    parser.add_argument("--out", type=folder_argument, default=default, help=help)


def add_deflection_scale(parser: argparse.ArgumentParser) -> None:
    """The ``--deflection-scale S`` option of the commands that write recordings."""
    parser.add_argument(
        "--deflection-scale",
        type=scale_factor,
        default=None,
        metavar="S",
        help="draw the base deflection S times larger in the recording's 3D view "
        "(default: automatic, a round factor stated in the view)",
    )


def add_check_convergence(parser: argparse.ArgumentParser, help: str) -> None:
    """The ``--check-convergence`` flag (:func:`trep_pin.job.convergence_of`)."""
    parser.add_argument("--check-convergence", action="store_true", help=help)


def convergence_flag(args: argparse.Namespace) -> bool | None:
    """``--check-convergence`` given: True; else None (the recipe's ``validity.convergence.check``)."""
    return True if args.check_convergence else None


def converged(summary: dict) -> str | None:
    """The line saying a run's convergence check found every figure within its tolerance,
    or None (no check, a figure beyond it, or a check not made)."""
    check = summary.get("convergence")
    if check is None or not check["converged"]:
        return None
    return (
        f"    converged: every figure within its tolerance of {check['reference']} "
        "(the same control period: it is the controller's, part of the recipe)"
    )


def unchecked(summary: dict) -> str | None:
    """The line saying a convergence check was asked for and not made (its reference run
    interrupted or failed), or None."""
    check = summary.get("convergence")
    if check is None or check["converged"] is not None:
        return None
    return f"    convergence not checked: {check['reason']}"


def none_checked(rows: list[dict]) -> str | None:
    """The footer line saying which runs' convergence was not checked, or None (every run
    that can be was).

    Only a run that completed or diverged is checked (:func:`trep_pin.job.judge_run`):
    where none did, the check was not missing, so the line does not ask for it; a check
    asked for whose reference run did not finish (interrupted, failed) checked nothing."""
    from ..convergence import CHECKED_STATUSES  # here: --help does not import it

    checkable = [row for row in rows if row["status"] in CHECKED_STATUSES]
    if not checkable:
        return "convergence not checked: no run completed or diverged (nothing to check)"
    unchecked_rows = [
        row for row in checkable if (row.get("convergence") or {}).get("converged") is None
    ]
    if not unchecked_rows:
        return None
    if any(row.get("convergence") is not None for row in rows):
        return (
            f"convergence not checked for {len(unchecked_rows)} of {len(checkable)} run(s): "
            "their reference runs did not finish (see above); their figures are unchecked"
        )
    return (
        "convergence not checked: --check-convergence runs each again with a reference "
        "integration (5-40x its time)"
    )


def short_window(rows: list[dict]) -> str | None:
    """The footer line naming the runs shorter than the window of ``rms Δξ last 2 s`` (its
    figure is then the whole run's, the start's transient in it), or None."""
    from ..metrics import LATE_WINDOW  # here: --help does not import it

    short = [
        r
        for r in rows
        if r.get("rms_xi_last_2s") is not None
        and math.isfinite(r["rms_xi_last_2s"])
        and r["t_end"] < LATE_WINDOW - 1e-9
    ]
    if not short:
        return None
    names = ", ".join(f"{r.get('run') or r['recipe']} ({r['t_end']:.3g} s)" for r in short[:3])
    more = f" and {len(short) - 3} more" if short[3:] else ""
    return (
        f"rms Δξ last {LATE_WINDOW:g} s of {names}{more}: over the whole run, shorter than "
        "the window (the start's transient in it)"
    )


def check_interrupted(summary: dict) -> bool:
    """Whether a Ctrl-C (SIGTERM) came during the run's convergence check."""
    check = summary.get("convergence") or {}
    return check.get("status", [None, None])[1] == "interrupted"
