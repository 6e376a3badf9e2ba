"""The driver of a sweep: :func:`run_sweep` feeds a backend and saves what finishes."""

from __future__ import annotations

import signal
import sys
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

from ..exceptions import TrepPinError
from ..folders import atomic_file
from ..signals import deferred, signal_name
from .backends import make_backend
from .figure import plot_sweep
from .plan import SweepPlan, _sort_key
from .progress import SweepProgress
from .store import FINISHED, SweepStore, write_tables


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
    """
    store = SweepStore(folder)
    with store.locked():
        return _run(plan, store, backend, workers, ray_address, restart, progress, figure)


def _backend(backend, workers: int | None, ray_address: str | None):
    """The backend object: made by name, or the one given."""
    return make_backend(backend, workers, ray_address) if isinstance(backend, str) else backend


def _run(plan, store, backend, workers, ray_address, restart, progress, figure) -> SweepOutcome:
    """:func:`run_sweep` once the folder is locked."""
    # with --restart, a backend that cannot start must fail before the results are discarded
    be = (
        make_backend(backend, workers, ray_address)
        if restart and isinstance(backend, str)
        else None
    )
    try:
        done, note = store.prepare(plan, restart)
    except BaseException:
        if be is not None:
            be.close()
        raise
    todo = deque(p for p in plan.points if p.id not in done)
    rows, new, crashed = dict(done), [], []
    interrupted, desc, stop = False, "no backend", None
    prog = (
        SweepProgress(plan.recipe.name, len(plan.points), list(done.values())) if progress else None
    )
    t0 = time.perf_counter()
    if not todo and be is not None:
        be.close()
    if todo:
        be = be if be is not None else _backend(backend, workers, ray_address)
        desc = repr(be)
        inflight: dict = {}

        def collect(handles, quiet=False):
            for h in handles:
                point = inflight.pop(h)
                try:
                    row = be.result(h)
                except Exception as exc:  # noqa: BLE001 - reported, and retried by a rerun
                    if not quiet:
                        crashed.append((point.id, f"{type(exc).__name__}: {exc}"))
                    continue
                if row.get("status") not in FINISHED:
                    continue
                store.append(row)
                rows[row["id"]] = row
                new.append(row)
                if prog:
                    prog.update(row)

        try:
            try:
                while todo or inflight:
                    while todo and len(inflight) < 2 * be.slots:
                        point = todo.popleft()
                        try:
                            inflight[be.submit(plan.task(point))] = point
                        except Exception as exc:  # e.g. a worker process killed by the OS
                            raise TrepPinError(
                                f"{desc}: cannot run more points ({type(exc).__name__}: {exc}); "
                                f"the finished ones are kept in {store.results}, a rerun resumes"
                            ) from exc
                    collect(be.wait(list(inflight), 0.5))
                    if prog:
                        prog.update()
            except KeyboardInterrupt as exc:
                interrupted, stop = True, getattr(exc, "signum", signal.SIGINT)
                todo.clear()
                be.cancel(list(inflight))
                if prog:
                    prog.close()
                print(
                    f"trep-pin: {signal_name(stop)}: stopping; waiting for the runs going on "
                    "to finish (Ctrl-C again to abandon them)",
                    file=sys.stderr,
                )
                try:
                    while inflight:
                        collect(be.wait(list(inflight), 0.5), quiet=True)
                except KeyboardInterrupt:
                    be.cancel(list(inflight), force=True)
                    be.close(abandon=True)
                    be = None
        finally:
            if be is not None:
                be.close()
            store.close()
    if prog and not interrupted:
        prog.close()
    wall = time.perf_counter() - t0
    ordered = sorted(
        rows.values(), key=lambda r: [_sort_key(r["parameters"][k]) for k in plan.parameters]
    )
    try:
        with deferred("the sweep's tables"):
            files = write_tables(ordered, plan, store.folder)
            if figure and ordered:
                with atomic_file(store.folder / "sweep.png") as tmp:
                    plot_sweep(ordered, plan, tmp)
                files.append(store.folder / "sweep.png")
    except KeyboardInterrupt as exc:  # held back until the files were complete
        interrupted = True
        stop = stop or getattr(exc, "signum", signal.SIGINT)
    return SweepOutcome(
        rows=ordered,
        ran=len(new),
        resumed=len(done),
        crashed=crashed,
        interrupted=interrupted,
        wall_time_s=wall,
        busy_time_s=sum(r["wall_time_s"] for r in new),
        cpu_time_s=sum(r["cpu_time_s"] for r in new),
        backend=desc,
        files=files,
        note=note,
        stop_signal=stop,
    )
