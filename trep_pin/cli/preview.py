"""``trep-pin preview RECIPE... [--out DIR]``: what each recipe's path asks of the arm,
before any simulation (:mod:`trep_pin.preview`)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from .options import add_out, add_recipes

#: What a preview folder holds besides its marker.
FILES = frozenset({"preview.json", "preview.png", "recording.rrd"})


def add_subcommand(subparsers) -> None:
    """Add ``preview`` to an argparse sub-parsers object (``func=cmd_preview``)."""
    p = subparsers.add_parser(
        "preview",
        help="roll a recipe's resolver out along its path, kinematically, and warn on what "
        "will not work (joint limits, speeds, torques, singularities), before any simulation",
        description=(
            "A kinematic rollout of each recipe's path with its resolver: rigid base at its "
            "static equilibrium (zero deflection), an ideal servo saturating at the velocity "
            "limits, no joint-limit guard, no dynamics. Prints per joint the smallest margin "
            "to the position limits and the largest speed and torque against their limits, "
            "the closest approaches to the kinematic (sigma_min/sigma_max of J) and "
            "algorithmic (det J_vs) singularities, and plain warnings; writes "
            "<out>/preview-<name>/ with preview.json, preview.png and recording.rrd. "
            "The resolver's code runs (a file.py:Class resolver is imported)."
        ),
    )
    add_recipes(p)
    add_out(p, "parent folder of the preview folders (default: runs)", default=Path("runs"))
    p.add_argument("--no-recording", action="store_true", help="skip recording.rrd")
    p.set_defaults(func=cmd_preview)


def cmd_preview(args: argparse.Namespace) -> int:
    """Preview each recipe; exit status 0 (warnings are findings, not errors), 1 where a
    resolver's code stopped a rollout (the recipes after it previewed, as ``run`` runs
    them; the error shown at the end)."""
    # the command's modules are imported when it runs: --help stays quick
    from ..exceptions import DimensionError, ResolverError
    from ..folders import PREVIEW_MARKER, OutputFolder
    from ..preview import preview
    from ..preview.outputs import as_trajectory, preview_figure, preview_table, write_preview_json
    from ..recipe import build_experiment, load_recipe

    built = [(r, build_experiment(r)) for r in map(load_recipe, args.recipes)]
    failed = []
    for recipe, exp in built:
        t0 = time.perf_counter()
        try:
            pv = preview(exp)
        except (ResolverError, DimensionError) as exc:
            print(f"{recipe.name}: FAILED - {exc}; nothing written\n")
            failed.append((recipe, exc))
            continue
        elapsed = time.perf_counter() - t0
        folder = OutputFolder(
            Path(args.out) / f"preview-{recipe.name}", PREVIEW_MARKER, files=FILES
        )
        with folder:
            with folder.writing("preview.json") as path:
                write_preview_json(path, pv, recipe.source)
            with folder.writing("preview.png") as path:
                preview_figure(path, pv)
            if not args.no_recording:
                from ..recording import write_recording

                with folder.writing("recording.rrd", (RuntimeError,), hold_log=True) as path:
                    write_recording(
                        path,
                        as_trajectory(pv),
                        exp,
                        recipe.text,
                        status="preview: kinematic rollout, rigid base, no dynamics",
                        warnings=[w.to_dict() for w in pv.warnings],
                    )
            folder.commit()
        print(f"{recipe.name}: {exp.resolver!r}, {pv.path.t[-1]:.2f} s of path, "
              f"rolled out in {elapsed:.2f} s; files in {folder.given}/")  # fmt: skip
        print(preview_table(pv))
        if pv.warnings:
            for w in pv.warnings:
                print(f"  warning {w.code}: {w.message}")
        else:
            print("  no warnings: the path is within the joints' limits and away from both "
                  "singularities (on a rigid base; the vibration is not previewed)")  # fmt: skip
        print()
    return _failed(*failed[0]) if failed else 0


def _failed(recipe, exc: Exception) -> int:
    """A rollout the resolver's code stopped, as a run it stops is shown (exit status 1):
    what its ``solve()`` raised, raised again with its traceback and when; what it
    returned that is no command, in one line (returns the exit status)."""
    import sys

    from ..exceptions import TrepPinError, add_note

    said = f"{recipe.source}: in the rollout: {exc}"
    cause = exc.__cause__
    if isinstance(cause, Exception) and not isinstance(cause, TrepPinError):  # a bug in it
        add_note(cause, f"trep-pin: {said}; nothing was written")
        raise cause
    print(f"trep-pin: error: {said}; nothing was written", file=sys.stderr)
    return 1  # as a run stopped by an error in the code (cli.main.EXIT_FAILED)
