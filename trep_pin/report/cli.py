"""``trep-pin report``: the command."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..folders import folder_argument
from ..signals import exit_status

__all__ = ["add_subcommand", "cmd_report"]


def add_subcommand(subparsers) -> None:
    p = subparsers.add_parser(
        "report", help="reproduce the paper: runs, Figs. 2/6/7, report.md with verdicts"
    )
    p.add_argument("--out", type=folder_argument, default=Path("runs/report"), help="output folder")
    p.add_argument("--recipes", type=Path, default=None, help="folder of the TREP-R recipes")
    p.add_argument(
        "--check-convergence",
        action="store_true",
        help="check every run against a reference integration (RK4, finer; about ten "
        "times the time): runs whose figures move are marked not_converged",
    )
    p.set_defaults(func=cmd_report)


def cmd_report(args: argparse.Namespace) -> int:
    from .make import make_report  # imported here: --help stays quick

    print(f"trep-pin report -> {args.out}/")
    try:
        path = make_report(args.out, args.recipes, check_convergence=args.check_convergence)
    except KeyboardInterrupt as exc:
        print(f"trep-pin: report stopped; {args.out} is as it was", file=sys.stderr)
        return exit_status(getattr(exc, "signum", None))
    text = path.read_text()
    verdict = next(line for line in text.splitlines() if line.startswith("**"))
    print(f"{verdict.replace('**', '')}  See {path}")
    return 0
