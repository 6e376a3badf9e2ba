"""One recipe -> one run folder: build, simulate, write the outputs.

Whatever happens in the loop (completion, divergence, Ctrl-C or SIGTERM, an
error in a resolver), the files are written with what was recorded, and
``summary.json`` says how the run ended; an error is raised again after.

The folder is written whole (:class:`~trep_pin.folders.OutputFolder`):
locked while it is written, its files go to ``<name>.incomplete`` and
replace an earlier run in one rename once complete, with SIGINT and SIGTERM
held back meanwhile (:func:`~trep_pin.signals.deferred`).  An earlier run
is therefore kept until the new one is complete: a recipe that fails to
build, a write error or a kill leaves it as it was.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .convergence import (
    ConvergenceReport,
    ConvergenceTolerances,
    compare_summaries,
    reference_simulator,
)
from .experiment import Experiment
from .folders import OutputFolder
from .metrics import summarize
from .outputs import run_folder, write_csv, write_summary
from .recipe import Recipe, build_experiment
from .run import simulate
from .signals import deferred, interrupted_by
from .trajectory import Trajectory
from .validity import assess, criteria_dict


@dataclass(frozen=True)
class JobResult:
    """Where a run's files went and how it ended.

    Attributes:
        stop_signal: The signal (SIGINT, SIGTERM) that interrupted the run or
            arrived while its files were written, or None: no further run
            should start.
    """

    out_dir: Path
    summary: dict
    trajectory: Trajectory
    experiment: Experiment
    replaced: bool
    stop_signal: int | None = None


def run_recipe(
    recipe: Recipe,
    out_root: Path | str = "runs",
    progress: Callable[[int, int], None] | None = None,
    recording: bool | None = None,
    deflection_scale: float | None = None,
    check_convergence: bool | None = None,
    reference_progress: Callable[[int, int], None] | None = None,
) -> JobResult:
    """Run a validated recipe and write ``<out_root>/<name>/``.

    Args:
        recipe: The recipe.
        out_root: Parent folder of the run folder.
        progress: Called as ``progress(step, steps)`` during the run.
        recording: Write ``recording.rrd``; default from the recipe's
            ``output.recording``.
        deflection_scale: Factor on the base deflection in the recording's 3D
            view (default: automatic, see :func:`trep_pin.recording.write_recording`).
        check_convergence: Run the recipe again with the reference integration
            and compare the figures (:mod:`trep_pin.convergence`); default from
            the recipe's ``validity.convergence.check``.  Skipped for a run
            that was interrupted or failed.
        reference_progress: ``progress`` of the reference run.

    Raises:
        FolderInUse: Another process is writing the run folder.
        WriteError: A file could not be written (the earlier run is kept).
        TrepPinError: The folder exists and no run wrote it, or the recipe
            does not build.
    """
    t_start = time.perf_counter()
    out_dir = Path(out_root) / recipe.name
    with run_folder(out_dir) as folder:
        exp = build_experiment(recipe)
        with folder.writing("recipe.yaml") as path:
            path.write_text(recipe.text)
        try:
            tr = simulate(exp, progress=progress)
        except Exception as exc:
            tr = getattr(exc, "trajectory", None)
            if tr is None:
                raise
            with deferred("the files of the run"):
                _write(recipe, exp, tr, folder, recording, t_start, deflection_scale)
                folder.commit()
            if hasattr(exc, "add_note"):  # Python >= 3.11
                exc.add_note(f"trep-pin: what the run recorded is in {out_dir}/")
            raise
        stop = interrupted_by(tr)
        if check_convergence is None:
            check_convergence = recipe.data["validity"]["convergence"]["check"]
        report = None
        if check_convergence and tr.status in ("completed", "diverged") and stop is None:
            report = convergence_of(recipe, exp, tr, reference_progress)
        try:
            with deferred("the files of the run"):
                summary = _write(
                    recipe, exp, tr, folder, recording, t_start, deflection_scale, report
                )
                replaced = folder.commit()
        except KeyboardInterrupt as exc:  # held back until the folder was complete
            stop = stop or getattr(exc, "signum", signal.SIGINT)
    return JobResult(out_dir, summary, tr, exp, replaced, stop)


def convergence_of(
    recipe: Recipe,
    exp: Experiment,
    tr: Trajectory,
    progress: Callable[[int, int], None] | None = None,
) -> ConvergenceReport | None:
    """The run's figures against the recipe run again with the reference integration.

    None when the reference run was interrupted (Ctrl-C during the check:
    the run itself is kept, unchecked).
    """
    ref = build_experiment(recipe)  # a fresh resolver and simulator: nothing shared
    ref.simulator.reset(ref.xi0, ref.q0, ref.xi_rate0)
    ref.simulator = reference_simulator(ref.simulator)
    ref_tr = simulate(ref, progress=progress)
    if ref_tr.status not in ("completed", "diverged"):
        return None
    run = {"status": tr.status, **summarize(tr).as_dict()}
    reference = {"status": ref_tr.status, **summarize(ref_tr).as_dict()}
    tolerances = ConvergenceTolerances(
        **{k: v for k, v in recipe.data["validity"]["convergence"].items() if k != "check"}
    )
    return compare_summaries(run, reference, tolerances, repr(ref.simulator))


def run_summary(
    recipe: Recipe, exp: Experiment, tr: Trajectory, convergence: ConvergenceReport | None = None
) -> dict:
    """What ``summary.json`` says of a run: recipe, resolver, how it ended, its warnings
    (:func:`trep_pin.validity.assess` with the experiment's thresholds, and
    ``not_converged`` from a convergence check), the check itself, metrics."""
    warnings = assess(tr, exp.validity)
    not_converged = convergence.warning() if convergence is not None else None
    if not_converged is not None:
        warnings.append(not_converged)
    return {
        "recipe": recipe.name,
        "recipe_file": recipe.source,
        "resolver": repr(exp.resolver),
        "status": tr.status,
        "warnings": [w.to_dict() for w in warnings],
        "validity": criteria_dict(exp.validity),
        "convergence": None if convergence is None else convergence.to_dict(),
        "completed": tr.completed,
        "diverged": tr.diverged,
        "interrupted": tr.interrupted,
        "failed": tr.failed,
        "reason": tr.reason or "completed",
        **summarize(tr).as_dict(),
        "sim_wall_time_s": tr.wall_time_s,
        "deflection_unit": exp.robot.deflection_unit,
    }


def _write(
    recipe: Recipe,
    exp: Experiment,
    tr: Trajectory,
    folder: OutputFolder,
    recording,
    t_start,
    deflection_scale=None,
    convergence: ConvergenceReport | None = None,
):
    """The files of a run into ``folder``, whatever way it ended; returns the summary."""
    summary = run_summary(recipe, exp, tr, convergence)
    out = recipe.data["output"]
    if out["csv"]:
        with folder.writing("timeseries.csv") as path:
            write_csv(path, tr)
    if out["recording"] if recording is None else recording:
        from .recording import write_recording

        # Rerun's file writer reports a failed write (a full disk) as a RuntimeError
        with folder.writing("recording.rrd", (RuntimeError,), hold_log=True) as path:
            write_recording(
                path,
                tr,
                exp,
                recipe.text,
                deflection_scale=deflection_scale,
                warnings=summary["warnings"],
            )
    summary["wall_time_s"] = time.perf_counter() - t_start
    summary["realtime_factor"] = (
        summary["t_end"] / summary["wall_time_s"] if summary["wall_time_s"] else None
    )
    with folder.writing("summary.json") as path:
        write_summary(path, summary)
    return summary
