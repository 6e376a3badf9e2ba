"""Running a comparison: the recipes one after the other, through :mod:`trep_pin.job`,
into one folder (see :mod:`trep_pin.compare`)."""

from __future__ import annotations

import signal
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..exceptions import TrepPinError, add_note
from ..experiment import Experiment
from ..folders import COMPARE_MARKER, OutputFolder
from ..job import RecipeRun, simulate_recipe
from ..recipe import Recipe
from ..signals import Deferred, deferred
from .labels import run_labels
from .specs import build_compared
from .writers import FILES, write_files

#: Marker file of a folder written by a compare.
MARKER = COMPARE_MARKER


@dataclass(frozen=True)
class CompareResult:
    """Where a comparison went and one summary row per run (in run order).

    Attributes:
        stop_signal: The signal (SIGINT, SIGTERM) that interrupted a run or
            arrived while the files were written, or None.
        errors: The errors that stopped runs (a resolver's bug, a ``solve()`` that
            returned no command), in run order, each with what its run recorded as
            ``exc.trajectory``; those runs are in the files, ``failed``.
    """

    out_dir: Path
    rows: list[dict]
    replaced: bool = False
    stop_signal: int | None = None
    errors: tuple[Exception, ...] = ()
    #: The labels of the runs a stop signal kept from starting, in run order.
    not_run: tuple[str, ...] = ()

    @property
    def interrupted(self) -> bool:
        return any(row["interrupted"] for row in self.rows)


def compare_folder(path: Path) -> OutputFolder:
    """The output folder of a comparison, to be written whole.

    A folder written by an earlier compare (it holds ``.trep-pin-compare``)
    is replaced once the new one is complete; any other non-empty folder, a
    run folder included, is refused (see :class:`~trep_pin.folders.OutputFolder`).
    """
    return OutputFolder(path, MARKER, files=FILES)


def default_out_dir(recipes: Sequence[Recipe]) -> Path:
    """``runs/compare-<recipe>`` when all runs come from one recipe, else ``runs/compare``."""
    names = {r.name for r in recipes}
    return Path("runs") / (f"compare-{names.pop()}" if len(names) == 1 else "compare")


def compare(
    recipes: list[Recipe],
    out_dir: Path,
    progress: Callable[[str, int, int], None] | None = None,
    *,
    labels: list[str] | None = None,
    title: str | None = None,
    deflection_scale: float | None = None,
    check_convergence: bool | None = None,
    origins: Sequence[str | None] | None = None,
) -> CompareResult:
    """Run the recipes one after the other and write the comparison into ``out_dir``.

    Every recipe is built first: a bad one stops everything before any run.  A run
    stopped by an error of its code is kept, ``failed`` with its reason, and the next
    runs run; the errors are in :attr:`CompareResult.errors`.

    Args:
        recipes: Validated recipes (e.g. from :func:`with_resolver`).
        out_dir: Output folder (see :func:`compare_folder`).
        progress: Called as ``progress(label, step, steps)`` during each run.
        labels: One distinct label per run (default: :func:`run_labels`).
        title: Figure title (default: the recipe name if there is one).
        deflection_scale: Factor on the base deflection in the recording's 3D
            view (default: automatic, see
            :func:`~trep_pin.recording.write_comparison_recording`).
        check_convergence: Check each run against the reference integration
            (:func:`trep_pin.job.convergence_of`; progress labels end in
            ``(reference)``); default from each recipe's
            ``validity.convergence.check``.
        origins: Where each recipe's resolver came from (``compare.resolvers[i]``,
            ``--resolvers 'NAME'``, None for the recipe's own): the key a build
            error of it names (:func:`~.specs.build_compared`).
    """
    if not recipes:
        raise TrepPinError("compare: no recipes given")
    labels = run_labels(recipes) if labels is None else list(labels)
    if len(labels) != len(recipes) or len(set(labels)) != len(labels):
        raise TrepPinError(f"compare: expected {len(recipes)} distinct labels, got {labels}")
    origins = [None] * len(recipes) if origins is None else list(origins)
    experiments = [build_compared(r, o) for r, o in zip(recipes, origins)]
    names = {r.name for r in recipes}
    if title is None:
        title = names.pop() if len(names) == 1 else ""
    out_dir = Path(out_dir)
    drawn = []  # what drawing the figure or the recording raised: raised once written
    with compare_folder(out_dir) as folder:
        runs, rows, replaced, stop = _run_and_write(
            folder, recipes, experiments, labels, progress, check_convergence,
            lambda rows, done: drawn.extend(write_files(
                folder, rows, done, recipes, title, deflection_scale, not_run=labels[len(rows):]
            )),
        )  # fmt: skip
    _raise_drawn(drawn, out_dir)
    errors = tuple(run.error for run in runs if run.error is not None)
    return CompareResult(out_dir, rows, replaced, stop, errors, tuple(labels[len(rows) :]))


def _raise_drawn(drawn: list[Exception], out_dir: Path) -> None:
    """Raise the first error of drawing the figure or the recording, once the comparison's
    folder is written without them."""
    if not drawn:
        return
    add_note(
        drawn[0],
        f"trep-pin: the comparison's table and CSV are in {out_dir}/; its figure or "
        "recording could not be made",
    )
    raise drawn[0]


def _run_and_write(folder, recipes, experiments, labels, progress, check, write) -> tuple:
    """:func:`run_each`, then ``write(rows, done)`` and the folder swapped into place: the
    runs, their rows, whether an earlier comparison was replaced, the stop signal.  The
    signals are held throughout but in the runs' loops: one between two runs keeps them."""
    stop, replaced, written = None, False, False
    try:
        with deferred("the files of the comparison") as held:
            runs = run_each(recipes, experiments, labels, progress, check, held)
            rows = [{"run": label, **run.summary} for label, run in zip(labels, runs)]
            write(
                rows, [(label, run.trajectory, run.experiment) for label, run in zip(labels, runs)]
            )
            stop = runs[-1].stop_signal
            replaced, written = folder.commit(), True
    except KeyboardInterrupt as exc:  # held back until the folder was complete
        if not written:
            raise
        stop = stop or getattr(exc, "signum", signal.SIGINT)
    return runs, rows, replaced, stop


def run_each(
    recipes: Sequence[Recipe],
    experiments: Sequence[Experiment],
    labels: Sequence[str],
    progress: Callable[[str, int, int], None] | None = None,
    check_convergence: bool | None = None,
    held: Deferred | None = None,
) -> list[RecipeRun]:
    """The built recipes run one after the other (:func:`trep_pin.job.simulate_recipe`),
    until one is interrupted (Ctrl-C, SIGTERM; in its convergence check too), or a signal
    is ``held`` (by the :func:`~trep_pin.signals.deferred` block around, after a run's
    loop): the runs so far.  A run stopped by an error of its code is judged as it ended
    (``failed``), the error its :attr:`~trep_pin.job.RecipeRun.error`, and the next runs
    run."""
    runs = []
    for recipe, exp, label in zip(recipes, experiments, labels):
        if runs and held is not None and held.pending:  # no further run starts
            break
        step = None if progress is None else (lambda i, n, label=label: progress(label, i, n))
        ref = None if progress is None else (
            lambda i, n, label=label: progress(f"{label} (reference)", i, n)
        )  # fmt: skip
        run = simulate_recipe(
            recipe,
            exp,
            progress=step,
            check_convergence=check_convergence,
            reference_progress=ref,
            keep_failed=True,
        )
        runs.append(run)
        if run.trajectory.interrupted or run.stop_signal:  # in the run or its check
            break
    return runs
