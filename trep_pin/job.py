"""One recipe -> one run: build, simulate, judge; and its run folder.

:func:`simulate_recipe` is the one way a recipe is run: it builds the experiment (or
takes one built already), simulates it, checks the convergence if asked, and returns a
:class:`RecipeRun` (trajectory, the ``summary.json`` dict, warnings, convergence check)
without writing any file.  ``trep-pin compare`` and the sweep's worker use it as it is (a
lockstep batch's runs are judged by its second half, :func:`judge_run`);
:func:`run_recipe` writes the run folder of it (:func:`write_run_files`).

Whatever happens in the loop (completion, divergence, Ctrl-C or SIGTERM, an error in a
resolver), the files are written with what was recorded, and ``summary.json`` says how
the run ended (an error's traceback too); the error is raised again after.

The folder is written whole (:class:`~trep_pin.folders.OutputFolder`, locked, into
``<name>.incomplete``, swapped into place once complete), the stop signals held back but
in the control loop (:func:`~trep_pin.signals.deferred`): an earlier run is kept until
the new one is complete.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from .convergence import (
    CHECKED_STATUSES,
    ConvergenceReport,
    ConvergenceTolerances,
    compare_summaries,
    reference_simulator,
)
from .exceptions import TrepPinError, add_note, error_record
from .experiment import Experiment
from .folders import OutputFolder
from .metrics import resolve_metrics, summarize
from .outputs import run_folder, write_csv, write_summary
from .recipe import Recipe, build_experiment, load_recipe
from .recording_process import RecordingProcess, forked_writer
from .run import simulate
from .signals import Stop, deferred, interrupted_by, last_signal, received
from .trajectory import Status, Trajectory
from .validity import RunWarning, criteria_dict


@dataclass(frozen=True)
class JobResult:
    """Where a run's files went and how it ended.

    Attributes:
        stop_signal: The signal (SIGINT, SIGTERM) that interrupted the run or arrived
            while its files were written, or None: no further run should start.
    """

    out_dir: Path
    summary: dict
    trajectory: Trajectory
    experiment: Experiment
    replaced: bool
    stop_signal: int | None = None


@dataclass(frozen=True)
class RecipeRun:
    """One run of a recipe, in memory: what its files are written from.

    Attributes:
        summary: What ``summary.json`` says (:func:`run_summary`), without the times of
            the whole job (``wall_time_s``, ``realtime_factor``).
        warnings: The run's warnings, ``not_converged`` included.
        convergence: The convergence check, or None when none was made.
        stop_signal: The signal that stopped the run (:func:`~.signals.interrupted_by`), or None.
        error: The error of its code that stopped a ``failed`` run (raised in the loop, the
            trajectory as ``error.trajectory``), or None.
    """

    recipe: Recipe
    experiment: Experiment
    trajectory: Trajectory
    summary: dict
    warnings: list[RunWarning]
    convergence: ConvergenceReport | None = None
    stop_signal: int | None = None
    error: Exception | None = None

    @classmethod
    def of(
        cls,
        recipe: Recipe,
        exp: Experiment,
        tr: Trajectory,
        convergence: ConvergenceReport | None = None,
        stop_signal: int | None = None,
        error: Exception | None = None,
    ) -> RecipeRun:
        """The run judged: its warnings and summary."""
        warnings = run_warnings(exp, tr, convergence)
        summary = run_summary(recipe, exp, tr, convergence, warnings, error)
        return cls(recipe, exp, tr, summary, warnings, convergence, stop_signal, error)


def build_recipes(paths: Sequence[Path | str]) -> list[tuple[Recipe, Experiment]]:
    """Every recipe loaded and built, before any runs: what is validated is what is run.

    Raises:
        TrepPinError: A recipe does not load or build, or two have one name (their
            folders would clash).
        Stop: A stop signal came while they were built (one a library swallowed).
    """
    built, signals_before = [], len(received())
    for recipe in map(load_recipe, paths):
        built.append((recipe, build_experiment(recipe)))
    if len(received()) > signals_before:  # a stop signal a library's code swallowed
        raise Stop(received()[signals_before])
    names = [recipe.name for recipe, _ in built]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        files = [recipe.source for recipe, _ in built if recipe.name == dup[0]]
        raise TrepPinError(
            f"two recipes have the same name {dup[0]!r} ({', '.join(files)}): their run "
            "folders would clash; give one another name"
        )
    return built


def simulate_recipe(
    recipe: Recipe,
    experiment: Experiment | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    check_convergence: bool | None = None,
    reference_progress: Callable[[int, int], None] | None = None,
    keep_failed: bool = False,
) -> RecipeRun:
    """Build (unless ``experiment`` is given), simulate and judge a recipe; writes nothing.

    Args:
        recipe: A validated recipe.
        experiment: The recipe's experiment, built already
            (:func:`~trep_pin.recipe.build_experiment`); default: built here.
        progress: Called as ``progress(step, steps)`` during the run.
        check_convergence: Run the recipe again with the reference integration
            and compare the figures (:func:`convergence_of`); default from the
            recipe's ``validity.convergence.check``.  Skipped for a run that was
            interrupted or failed; a Ctrl-C (SIGTERM) in the reference run
            leaves the check unmade and is the run's ``stop_signal``.
        reference_progress: ``progress`` of the reference run.
        keep_failed: An error in the loop makes the run as it ended (``failed``,
            the error its :attr:`RecipeRun.error`) instead of being raised.

    Raises:
        TrepPinError: The recipe does not build, or a metric's name is taken.
        Exception: An error in the loop (a resolver's bug), with what was recorded
            as ``exc.trajectory`` (:func:`~trep_pin.run.simulate`), unless ``keep_failed``.
    """
    exp = build_experiment(recipe) if experiment is None else experiment
    resolve_metrics(exp.metrics)  # a name the summary cannot hold: refused before the run
    try:
        tr = simulate(exp, progress=progress)
    except Exception as exc:
        failed = getattr(exc, "trajectory", None)
        if failed is None or not keep_failed:  # not raised in the loop: nothing recorded
            raise
        return RecipeRun.of(recipe, exp, failed, error=exc)
    return judge_run(recipe, exp, tr, check_convergence, reference_progress)


def judge_run(
    recipe: Recipe,
    exp: Experiment,
    tr: Trajectory,
    check_convergence: bool | None = None,
    reference_progress: Callable[[int, int], None] | None = None,
) -> RecipeRun:
    """A run simulated (by :func:`~trep_pin.run.simulate` or in a lockstep batch) judged as
    :func:`simulate_recipe` judges it: its convergence check, warnings and summary."""
    stop = interrupted_by(tr)
    if check_convergence is None:
        check_convergence = recipe.data["validity"]["convergence"]["check"]
    report = None
    if check_convergence and tr.status in CHECKED_STATUSES and stop is None:
        report = convergence_of(recipe, exp, tr, reference_progress)
        if report.status[1] == Status.INTERRUPTED:  # no further run should start
            stop = last_signal() or signal.SIGINT
    return RecipeRun.of(recipe, exp, tr, report, stop)


def run_recipe(
    recipe: Recipe,
    out_root: Path | str = "runs",
    progress: Callable[[int, int], None] | None = None,
    recording: bool | None = None,
    deflection_scale: float | None = None,
    check_convergence: bool | None = None,
    reference_progress: Callable[[int, int], None] | None = None,
    experiment: Experiment | None = None,
    recording_process: bool = False,
) -> JobResult:
    """Run a validated recipe (:func:`simulate_recipe`) and write ``<out_root>/<name>/``.

    Args:
        out_root: Parent folder of the run folder.
        recording: Write ``recording.rrd``; default from the recipe's
            ``output.recording``.
        deflection_scale: Factor on the base deflection in the recording's 3D
            view (default: automatic, see :func:`trep_pin.recording.write_recording`).
        experiment, progress, check_convergence, reference_progress: As
            :func:`simulate_recipe` takes them.
        recording_process: Write ``recording.rrd`` in a process forked before
            the run, which imports Rerun while the run simulates
            (:class:`~trep_pin.recording_process.RecordingProcess`; ``trep-pin
            run`` does); the same file, the parent writing it where the child
            cannot.

    Raises:
        FolderInUse: Another process is writing the run folder.
        WriteError: A file could not be written (the earlier run is kept).
        TrepPinError: The folder exists and no run wrote it, or the recipe
            does not build.
        Exception: What the run's code raised (a resolver's error), once the run
            folder, with what the run recorded, is written (``trajectory`` on it).
    """
    t_start = time.perf_counter()
    out_dir = Path(out_root) / recipe.name
    files = {"recording": recording, "t_start": t_start, "deflection_scale": deflection_scale}
    with run_folder(out_dir) as folder:
        exp = build_experiment(recipe) if experiment is None else experiment
        with folder.writing("recipe.yaml") as path:
            path.write_text(recipe.text)
        wanted = recipe.data["output"]["recording"] if recording is None else recording
        with forked_writer(exp, wanted and recording_process) as files["worker"]:
            run, summary, replaced, stop = _run_and_write(
                folder, recipe, exp, files, progress, check_convergence, reference_progress
            )
    return JobResult(out_dir, summary, run.trajectory, exp, replaced, stop)


def _run_and_write(folder, recipe, exp, files, progress, check, reference) -> tuple:
    """:func:`simulate_recipe`, the run's files, the folder swapped into place: the run, its
    summary, whether an earlier run was replaced, the stop signal.  The stop signals are
    held throughout but in the control loops (:func:`~trep_pin.signals.interruptible`): one
    as a loop ended once lost the run.  A run its code stopped: its error raised once its
    files are written (a signal held meanwhile raised instead: the command stops)."""
    stop, summary, replaced, run = None, None, False, None
    try:
        with deferred("the files of the run"):
            run = simulate_recipe(
                recipe,
                exp,
                progress=progress,
                check_convergence=check,
                reference_progress=reference,
                keep_failed=True,
            )
            stop = run.stop_signal
            summary = write_run_files(folder, run, **files)
            replaced = folder.commit()
    except KeyboardInterrupt as exc:  # held back until the folder was complete
        if run is None or run.error is not None or summary is None:
            raise
        stop = stop or getattr(exc, "signum", signal.SIGINT)
    if run.error is not None:  # its files written, then its error raised
        add_note(run.error, f"trep-pin: what the run recorded is in {folder.given}/")
        raise run.error
    return run, summary, replaced, stop


def convergence_of(
    recipe: Recipe,
    exp: Experiment,
    tr: Trajectory,
    progress: Callable[[int, int], None] | None = None,
) -> ConvergenceReport:
    """The run's figures and warnings against the recipe run again with the reference
    integration.  A reference run that does not run to its end (interrupted, failed)
    makes a report that is no check (``converged`` None) and says why."""
    ref = build_experiment(recipe)  # a fresh resolver and simulator: nothing shared
    ref.simulator.reset(ref.xi0, ref.q0, ref.xi_rate0)
    ref.simulator = reference_simulator(ref.simulator)
    name = repr(ref.simulator)
    try:
        ref_tr = simulate(ref, progress=progress)
    except Exception as exc:  # noqa: BLE001 - the run is kept; the check says why it is none
        why = getattr(getattr(exc, "trajectory", None), "reason", "") or f"{exc!r}"
        return ConvergenceReport(
            name, {}, (tr.status, "failed"), f"the reference run failed: {why}"
        )
    if ref_tr.status not in CHECKED_STATUSES:
        interrupted_by(ref_tr)  # its reason names SIGTERM where that stopped it
        return ConvergenceReport(
            name, {}, (tr.status, ref_tr.status), f"the reference run was {ref_tr.reason}"
        )
    codes = [w.code for w in exp.warnings_of(tr)]
    ref_codes = [w.code for w in ref.warnings_of(ref_tr)]
    run = {"status": tr.status, "warnings": codes, **summarize(tr).as_dict()}
    reference = {"status": ref_tr.status, "warnings": ref_codes, **summarize(ref_tr).as_dict()}
    tolerances = ConvergenceTolerances(
        **{k: v for k, v in recipe.data["validity"]["convergence"].items() if k != "check"}
    )
    return compare_summaries(run, reference, tolerances, name)


def run_warnings(
    exp: Experiment, tr: Trajectory, convergence: ConvergenceReport | None = None
) -> list[RunWarning]:
    """:func:`trep_pin.validity.assess` with the experiment's thresholds, and
    ``not_converged`` from a convergence check."""
    warnings = exp.warnings_of(tr)
    not_converged = convergence.warning() if convergence is not None else None
    if not_converged is not None:
        warnings.append(not_converged)
    return warnings


def run_summary(
    recipe: Recipe,
    exp: Experiment,
    tr: Trajectory,
    convergence: ConvergenceReport | None = None,
    warnings: list[RunWarning] | None = None,
    error: BaseException | None = None,
) -> dict:
    """What ``summary.json`` says of a run: recipe, resolver, how it ended, its warnings
    (default :func:`run_warnings`), the convergence check, the ``error`` of its code that
    stopped it (:func:`~trep_pin.exceptions.error_record`), metrics."""
    if warnings is None:
        warnings = run_warnings(exp, tr, convergence)
    return {
        "recipe": recipe.name,
        "recipe_file": recipe.source,
        "resolver": repr(exp.resolver),
        "resolved_params": exp.resolver.resolved(),
        "status": tr.status,
        "warnings": [w.to_dict() for w in warnings],
        "validity": criteria_dict(exp.validity),
        "convergence": None if convergence is None else convergence.to_dict(),
        "completed": tr.completed,
        "diverged": tr.diverged,
        "interrupted": tr.interrupted,
        "failed": tr.failed,
        "reason": tr.reason or "completed",
        "error": error_record(error),
        **summarize(tr, exp.metrics).as_dict(),
        "sim_wall_time_s": tr.wall_time_s,
        "deflection_unit": exp.robot.deflection_unit,
    }


def write_run_files(
    folder: OutputFolder,
    run: RecipeRun,
    t_start: float,
    recording: bool | None = None,
    deflection_scale: float | None = None,
    worker: RecordingProcess | None = None,
) -> dict:
    """The files of a run into ``folder``, whatever way it ended; returns the summary written.

    ``timeseries.csv`` and ``recording.rrd`` as the recipe's ``output`` says
    (``recording`` given: that instead), then ``summary.json``: the run's
    summary with ``wall_time_s`` (since ``t_start``, a
    :func:`time.perf_counter` time) and ``realtime_factor``.  With a
    ``worker`` forked before the run, it writes the recording while the CSV
    is written here (where it cannot, it is written here after the CSV).
    """
    recipe, exp, tr = run.recipe, run.experiment, run.trajectory
    summary = dict(run.summary)
    out = recipe.data["output"]
    options = {
        "deflection_scale": deflection_scale,
        "warnings": summary["warnings"],
        "convergence": summary["convergence"],
    }
    wanted = out["recording"] if recording is None else recording
    name = "recording.rrd"
    sent = (
        wanted and worker is not None and worker.send(folder.tmp / name, tr, recipe.text, **options)
    )
    if out["csv"]:
        with folder.writing("timeseries.csv") as path:
            write_csv(path, tr)
    if wanted:
        # Rerun's file writer reports a failed write (a full disk) as a RuntimeError
        with folder.writing(name, (RuntimeError,), hold_log=True) as path:
            log = worker.result() if sent else None
            if log is None:  # no child, or it did not write it: written here
                from .recording import write_recording

                write_recording(path, tr, exp, recipe.text, **options)
            elif log:  # what Rerun printed in the child, held as it would be here
                os.write(2, log.encode("utf-8", "replace"))
    wall = summary["wall_time_s"] = time.perf_counter() - t_start
    summary["realtime_factor"] = summary["t_end"] / wall if wall else None
    with folder.writing("summary.json") as path:
        write_summary(path, summary)
    return summary
