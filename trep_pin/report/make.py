"""The report, made: its runs, the free vibration, the figures and ``report.md``, into one
folder written whole (:class:`~trep_pin.folders.OutputFolder`, marker ``.trep-pin-report``)."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

from ..exceptions import TrepPinError, add_note, first_of_failures
from ..experiment import Experiment
from ..folders import REPORT_MARKER, OutputFolder, WriteError
from ..job import JobResult, build_recipes, run_recipe
from ..modal import damped_oscillation, free_response
from ..recipe import Recipe
from ..signals import Stop, deferred
from ..trajectory import Status
from .claims import RECIPES, paper_claims
from .markdown import markdown

__all__ = ["REPORT_FILES", "ROOT", "make_report"]

#: A recipe of the report, loaded, and its experiment, built.
Built = tuple[Recipe, Experiment]

#: The repository (its ``recipes/`` are the report's).
ROOT = Path(__file__).resolve().parents[2]
#: What a report folder holds (one written before it had a marker holds only these).
REPORT_FILES = frozenset(
    {
        "report.md",
        "fig2_singularities.png",
        "fig2_start.png",
        "fig2_singularities.csv",
        "fig6_pinv.png",
        "fig7_pinv_sc.png",
        "all_resolvers.png",
        "runs",
    }
)


def make_report(
    out_dir: Path, recipes_dir: Path | None = None, progress=print, check_convergence=False
) -> Path:
    """Run everything and write ``out_dir/report.md`` with its figures.

    Every recipe is loaded and built first (:func:`~trep_pin.job.build_recipes`): a bad
    one stops the report before any run.  ``check_convergence`` checks every run against
    its reference integration (:func:`~trep_pin.job.convergence_of`; otherwise as each
    recipe's ``validity.convergence.check`` says); ``report.md`` says which runs were not
    checked.

    Raises:
        TrepPinError: A recipe is missing, or does not load or build; nothing is run.
        Exception: What a run's code raised (a resolver's error), once the report, that
            run ``failed`` in it, is written; with several, the first (the others'
            tracebacks printed, :func:`~trep_pin.exceptions.first_of_failures`).
        KeyboardInterrupt: A run was interrupted (Ctrl-C, SIGTERM); the
            earlier report is kept.
        FolderInUse, WriteError: See :class:`~trep_pin.folders.OutputFolder`.
    """
    recipes_dir = Path(recipes_dir or ROOT / "recipes")
    paths = {role: recipes_dir / f"{name}.yaml" for role, name in RECIPES.items()}
    for path in paths.values():
        if not path.is_file():
            raise TrepPinError(f"{path}: recipe of the report not found")
    built = dict(zip(paths, build_recipes(list(paths.values()))))  # all, before any run
    folder = OutputFolder(out_dir, REPORT_MARKER, REPORT_FILES, REPORT_FILES | {"runs"})
    with folder:
        errors = _make_report(folder, built, progress, check_convergence)
        with deferred("the report's files"):
            folder.commit()
    if errors:  # the report written, with what the failed runs recorded: then their error
        exc = first_of_failures(errors)
        add_note(exc, f"trep-pin: the report, with what each run recorded, is in {out_dir}/")
        raise exc
    return Path(out_dir) / "report.md"


def _make_report(folder: OutputFolder, built: dict[str, Built], progress, check) -> list:
    """The report's runs, figures and ``report.md``, into ``folder``; the errors of their
    code that stopped runs."""
    from .plots import write_fig2, write_run_figures

    t0 = time.perf_counter()
    runs, errors = _run_all(folder, built, progress, check)
    try:
        e2 = runs["exp2"]
        progress("  free vibration of the base")
        omega, zeta = damped_oscillation(*free_response(e2.experiment.robot, e2.experiment.q0))
        progress("  singularity maps (Fig. 2)")
        write_fig2(folder, e2.experiment)
        progress("  figures")
        write_run_figures(folder, runs)
        claims = paper_claims(runs, omega, zeta)
        text = markdown(runs, claims, time.perf_counter() - t0, folder.given)
    except WriteError:
        raise
    except Exception as exc:  # noqa: BLE001 - the report's own error: its runs are kept
        text = (
            "# The report could not be made\n\nIts runs are in [`runs/`](runs/), each with "
            f"its files; making the report of them failed: {type(exc).__name__}: {exc}\n"
        )
        errors.append(exc)  # raised once the folder is written
    with folder.writing("report.md") as out:
        out.write_text(text)
    return errors


def _run_all(folder: OutputFolder, built: dict[str, Built], progress, check: bool):
    """The report's runs, by role, into ``folder/runs`` (each checked for convergence with
    ``check``), and the errors of their code that stopped some (each run kept ``failed``
    with what it recorded, as ``trep-pin run`` keeps it); a run stopped by a signal stops
    the report."""
    runs: dict[str, JobResult] = {}
    errors = []
    for role, (recipe, exp) in built.items():
        progress(f"  running {RECIPES[role]}")
        try:
            res = run_recipe(recipe, folder.path("runs"), experiment=exp,
                             check_convergence=True if check else None)  # fmt: skip
        except Exception as exc:
            if getattr(exc, "trajectory", None) is None:  # not raised in the run's loop
                raise
            res = _failed(folder.path("runs") / recipe.name, exc, exp)
            errors.append(exc)
        runs[role] = res
        if res.summary["status"] == Status.INTERRUPTED or res.stop_signal:
            raise Stop(res.stop_signal or signal.SIGINT)
    return runs, errors


def _failed(out_dir: Path, exc: Exception, exp: Experiment) -> JobResult:
    """The run its code's error stopped, as its folder (written) holds it; the error's
    note of where that folder is dropped (in the report folder while it is written)."""
    if getattr(exc, "__notes__", None):
        exc.__notes__ = [n for n in exc.__notes__ if "what the run recorded is in" not in n]
    summary = json.loads((out_dir / "summary.json").read_text())
    return JobResult(out_dir, summary, exc.trajectory, exp, replaced=False)
