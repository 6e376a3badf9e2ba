"""The driver of a sweep: :func:`run_sweep` feeds a backend and saves what finishes."""

from __future__ import annotations

import math
import re
import signal
import sys
import time
import warnings
from collections import deque
from dataclasses import dataclass
from pathlib import Path

from ..folders import atomic_file
from ..signals import deferred, interruptible, signal_name
from .backends import make_backend
from .figure import plot_sweep
from .plan import SweepPlan, format_parameters, sort_key
from .progress import SweepProgress
from .store import FINISHED, SweepStore, write_tables

#: A number in a message (``16``, ``0.608``, ``1.2e+04``, ``-3``).
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


@dataclass
class SweepOutcome:
    """What one call of :func:`run_sweep` did.

    Attributes:
        rows: Every finished row of the plan, sorted by parameters.
        ran: Points run by this call.
        resumed: Points found finished in ``results.jsonl``.
        crashed: ``(point id, error)`` of points whose worker failed
            unexpectedly; they are not saved, so a rerun retries them.
        interrupted: Stopped by Ctrl-C or SIGTERM (or one came while the
            tables were written).
        wall_time_s: Wall time of this call's runs [s].
        busy_time_s: Sum of the wall times of this call's runs [s]
            (``busy / wall``: runs at a time on average).
        cpu_time_s: Sum of their CPU times [s].
        backend: The backend's description.
        files: The files written at the end.
        note: What ``--restart`` discarded, or how ``sweep.json`` was rebuilt.
        stop_signal: The signal that stopped the sweep (SIGINT, SIGTERM), or None.
    """

    rows: list[dict]
    ran: int
    resumed: int
    crashed: list[tuple[str, str]]
    interrupted: bool
    wall_time_s: float
    busy_time_s: float
    cpu_time_s: float
    backend: str
    files: list[Path]
    note: str = ""
    stop_signal: int | None = None


def run_sweep(
    plan: SweepPlan,
    folder: Path | str,
    backend="local",
    workers: int | None = None,
    ray_address: str | None = None,
    restart: bool = False,
    progress: bool = True,
    figure: bool = True,
    batch: int | None = None,
) -> SweepOutcome:
    """Run the points of ``plan`` that ``folder`` lacks, then write the table and figure.

    Ctrl-C (or SIGTERM) stops submitting, waits for the runs going on (a
    second one abandons them), keeps every finished row and writes the
    outputs of what finished; a rerun resumes.  The folder is locked
    meanwhile: a second sweep on it is refused
    (:class:`~trep_pin.folders.FolderInUse`).

    Args:
        plan: From :func:`plan_sweep`.
        folder: The sweep folder (created).
        backend: ``"local"``, ``"ray"`` or a backend object (see
            :class:`LocalBackend`).
        workers: Local processes (default ``os.cpu_count()``) or Ray tasks
            in flight (default: the cluster's CPUs).
        ray_address: Ray cluster address, with ``backend="ray"``.
        restart: Discard the folder's earlier results first.
        progress: Show the progress line on stderr.
        figure: Write ``sweep.png``.
        batch: Points per task, run in lockstep batches
            (:func:`trep_pin.batch.simulate_batch`); 1: one point per task,
            each run alone; default: the points spread over two tasks per
            slot, at most :data:`~trep_pin.batch.DEFAULT_BATCH` a task.

    Raises:
        SimulationError: ``batch`` is not a positive integer, or its runs'
            records would not fit in half the memory available.
    """
    if batch is not None:
        from ..batch import check_batch_size
        from ..recipe import build_experiment

        check_batch_size(batch, build_experiment(plan.recipe) if batch > 1 else None)
    store = SweepStore(folder)
    with store.locked():
        return _run(plan, store, backend, workers, ray_address, restart, progress, figure, batch)


def _backend(backend, workers: int | None, ray_address: str | None):
    """The backend object: made by name, or the one given."""
    return make_backend(backend, workers, ray_address) if isinstance(backend, str) else backend


def _run(plan, store, backend, workers, ray_address, restart, progress, figure, batch=None):
    """:func:`run_sweep` once the folder is locked."""
    be, done, note = _prepare(plan, store, backend, workers, ray_address, restart)
    todo = deque(p for p in plan.points if p.id not in done)
    prog = (
        SweepProgress(plan.recipe.name, len(plan.points), list(done.values())) if progress else None
    )
    feed = _Feed(plan, store, prog, todo, dict(done), batch)
    t0 = time.perf_counter()
    files, late, wall = [], None, 0.0
    try:  # the signals held but where points are collected (_Feed.run): none is lost
        with deferred("the sweep's tables"):
            if not todo and be is not None:
                be.close()
            if todo:
                feed.run(be if be is not None else _backend(backend, workers, ray_address))
            if prog and not feed.interrupted:
                prog.close()
            wall = time.perf_counter() - t0
            ordered = sorted(
                feed.rows.values(),
                key=lambda r: [sort_key(r["parameters"][k]) for k in plan.parameters],
            )
            files = _write_outputs(ordered, plan, store.folder, figure)
    except KeyboardInterrupt as exc:  # held back until the files were complete
        if not files:
            raise
        late = getattr(exc, "signum", signal.SIGINT)
    new = feed.new
    return SweepOutcome(
        rows=ordered,
        ran=len(new),
        resumed=len(done),
        crashed=feed.crashed,
        interrupted=feed.interrupted or late is not None,
        wall_time_s=wall,
        busy_time_s=sum(r["wall_time_s"] for r in new),
        cpu_time_s=sum(r["cpu_time_s"] for r in new),
        backend=feed.desc,
        files=files,
        note=note,
        stop_signal=feed.stop or late,
    )


def _prepare(plan, store, backend, workers, ray_address, restart):
    """The folder checked against the plan (:meth:`SweepStore.prepare`): the backend made
    first with ``restart`` or in a new folder (or None), the finished rows and the note."""
    # with --restart, a backend that cannot start must fail before the results are
    # discarded, and in a new folder before sweep.json is written ("nothing run or written")
    fresh = not (store.meta.exists() or store.results.exists())
    be = (
        make_backend(backend, workers, ray_address)
        if (restart or fresh) and isinstance(backend, str)
        else None
    )
    try:
        done, note = store.prepare(plan, restart)
    except BaseException:
        if be is not None:
            be.close()
        raise
    return be, done, note


class _Feed:
    """The points of one call: submitted to a backend, collected and saved as they finish.

    Attributes:
        todo: Points not submitted yet.
        rows: Every finished row by id (the folder's and this call's).
        new: The rows this call ran.
        crashed: ``(point id, error)`` of the points whose worker failed.
        interrupted, stop: Whether a stop signal came, and which.
        desc: The backend's description.
    """

    def __init__(self, plan: SweepPlan, store: SweepStore, prog, todo, rows, batch=None):
        self.plan, self.store, self.prog, self.batch = plan, store, prog, batch
        self.todo, self.rows = todo, rows
        self.new: list[dict] = []
        self.crashed: list[tuple[str, str]] = []
        self.warned: set[tuple[str, str]] = set()
        self.inflight: dict = {}
        # the points of tasks whose worker failed, run again one at a time, nothing beside
        self.suspects: deque = deque()
        self.alone: set[str] = set()  # the points that ran (or run) so
        self.interrupted, self.stop = False, None
        self.be, self.desc = None, "no backend"

    def run(self, be) -> None:
        """Submit and collect until every point ran or a stop signal came; closes ``be``."""
        self.be, self.desc = be, repr(be)
        self.per = self._per_task()
        try:
            try:
                with interruptible():  # here a stop signal stops the sweep at once
                    while self.todo or self.inflight or self.suspects:
                        self._submit()
                        self._collect(self.be.wait(list(self.inflight), 0.5))
                        if self.prog:
                            self.prog.update()
            except KeyboardInterrupt as exc:
                self._stop(exc)
        finally:
            if self.be is not None:
                self.be.close()
            self.store.close()

    def _per_task(self) -> int:
        """Points per task: ``batch``, or (on a backend that says it ``batches``) the
        points spread over two tasks per slot, at most :data:`~trep_pin.batch.DEFAULT_BATCH`
        (worked out once: tasks of one size).

        A lockstep batch costs less per run the more runs it has (the shipped
        210-run sweep on 2 workers: tasks of 27 took 95 s of CPU, of 53 took
        73 s); a second task per slot waits here, so a slot that ends early
        takes more and a stop signal leaves tasks that never started.
        """
        if self.batch is not None:
            return self.batch
        if not getattr(self.be, "batches", False):  # a backend of the caller's: point tasks
            return 1
        from ..batch import DEFAULT_BATCH

        return max(1, min(DEFAULT_BATCH, math.ceil(len(self.todo) / (2 * self.be.slots))))

    def _submit(self) -> None:
        """Keep the backend's slots busy, one task each: a task handed over cannot be taken
        back (a process pool moves it to a worker's queue at once, Ray cannot tell waiting
        tasks from running ones), so a stop signal leaves the rest here, never started.

        After a worker failed (its process killed, by the OS or by a point's code: every
        task of the pool fails with it), the points of the failed tasks run again one at a
        time with nothing beside them: a point that fails so is the culprit, named, and
        the others are saved."""
        if self.suspects:
            if not self.inflight:
                point = self.suspects.popleft()
                self.alone.add(point.id)
                self._hand([point])
            return
        while self.todo and len(self.inflight) < self.be.slots:
            self._hand([self.todo.popleft() for _ in range(min(self.per, len(self.todo)))])

    def _hand(self, points: list) -> None:
        """Submit one task of ``points`` (one point: a point task)."""
        task = self.plan.task(points[0]) if len(points) == 1 else self.plan.batch_task(points)
        try:
            self.inflight[self.be.submit(task)] = points
        except Exception as exc:  # e.g. a worker process killed by the OS (or by its code)
            # no more points: the ones running are collected, the outputs written, and
            # these reported as not saved (a rerun runs them)
            why = f"not run: {self.desc} cannot run more points ({type(exc).__name__}: {exc})"
            self.crashed += [(p.id, why) for p in [*points, *self.suspects, *self.todo]]
            self.todo.clear()
            self.suspects.clear()

    def _collect(self, handles, quiet=False) -> None:
        """Save the finished rows of ``handles``; a failed worker is noted (unless ``quiet``)."""
        for h in handles:
            points = self.inflight.pop(h)
            try:
                out = self.be.result(h)
            except Exception as exc:  # noqa: BLE001 - reported, and retried by a rerun
                if quiet:
                    continue
                if len(points) == 1 and points[0].id in self.alone:  # its own doing
                    why = f"{type(exc).__name__}: {exc}".rstrip(": ")
                    self.crashed.append(
                        (points[0].id, f"its worker failed running it alone ({why}) at "
                         f"{format_parameters(points[0].overrides)}")
                    )  # fmt: skip
                else:  # which of them? each again, alone
                    self.suspects.extend(points)
                continue
            self._warn(out.pop("python_warnings", ()))
            if not quiet:
                self.crashed += [tuple(c) for c in out.get("crashed", ())]
            for row in out["rows"] if "rows" in out else [out]:
                self._save(row)

    def _warn(self, caught) -> None:
        """The Python warnings a worker raised (:func:`~trep_pin.sweep.worker.python_warnings`),
        raised here, each message once, and of messages that differ only in their numbers
        (each point's own stiffness, say) the first: a sweep of 200 stiffnesses warns once
        that its step is too coarse, not 200 times."""
        for module, name, text in caught:
            key = (name, _NUMBER.sub("#", text))
            if key in self.warned:
                continue
            self.warned.add(key)
            if self.prog:
                self.prog.clear()
            warnings.warn(text, _category(module, name), stacklevel=2)

    def _save(self, row: dict) -> None:
        """Keep a finished row: in ``results.jsonl``, the rows and the progress."""
        if row.get("status") not in FINISHED:
            return
        self.store.append(row)
        self.rows[row["id"]] = row
        self.new.append(row)
        if self.prog:
            self.prog.update(row)

    def _stop(self, exc: KeyboardInterrupt) -> None:
        """Stop submitting and wait for the runs going on; a second signal abandons them."""
        self.interrupted, self.stop = True, getattr(exc, "signum", signal.SIGINT)
        self.todo.clear()
        self.suspects.clear()
        self.be.cancel(list(self.inflight))
        if self.prog:
            self.prog.close()
        print(
            f"trep-pin: {signal_name(self.stop)}: stopping; waiting for the runs going on "
            "to finish (Ctrl-C again to abandon them)",
            file=sys.stderr,
        )
        try:
            with interruptible():  # a second signal abandons them
                while self.inflight:
                    self._collect(self.be.wait(list(self.inflight), 0.5), quiet=True)
        except KeyboardInterrupt:
            self.be.cancel(list(self.inflight), force=True)
            self.be.close(abandon=True)
            self.be = None


def _category(module: str, name: str) -> type[Warning]:
    """The warning class ``module.name`` if this process has it, else ``UserWarning``
    (nothing is imported: a worker's module may not be here)."""
    cls = getattr(sys.modules.get(module), name, None)
    return cls if isinstance(cls, type) and issubclass(cls, Warning) else UserWarning


def _write_outputs(rows: list[dict], plan: SweepPlan, folder: Path, figure: bool) -> list[Path]:
    """The tables and ``sweep.png`` (the caller holds the stop signals back meanwhile);
    returns the files written."""
    files = write_tables(rows, plan, folder)
    if figure and rows:
        with atomic_file(folder / "sweep.png") as tmp:
            plot_sweep(rows, plan, tmp)
        files.append(folder / "sweep.png")
    return files
