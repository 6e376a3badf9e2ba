"""The worker of every backend: :func:`run_point` runs one point and returns its row.

It takes plain data and writes no files, so that local processes and Ray
tasks on other machines can run it: a spawned process or a Ray worker
imports it by its path, ``trep_pin.sweep.worker.run_point``.  A point is run
as every recipe is, by :func:`trep_pin.job.simulate_recipe`; its row is read
from the run's summary.  A task of several points (``{"batch": [task, ...]}``,
:meth:`~trep_pin.sweep.SweepPlan.batch_task`) runs them in lockstep batches
(:func:`trep_pin.batch.simulate_batch`: each run's figures are those of the
run alone) and returns their rows together.

The Python warnings a task raises (a partial suppression, renamed links, ...)
are not printed by the worker: they travel back with its result
(``python_warnings``), and the driver shows each once
(:func:`trep_pin.sweep.driver.run_sweep`).
"""

from __future__ import annotations

import getpass
import hashlib
import os
import socket
import stat
import tempfile
import time
import warnings
from collections.abc import Iterable
from pathlib import Path

from ..batch import simulate_batch
from ..exceptions import TrepPinError
from ..job import judge_run, simulate_recipe
from ..metrics import Summary
from ..outputs import json_safe
from ..recipe import Recipe, build_experiment, metric_names, parse_recipe

_RECIPES: dict[tuple[str, str], Recipe] = {}  # per worker process


def private_dir() -> Path:
    """This user's folder for shipped files: ``<temp>/trep-pin-<uid>``, mode 0700.

    Created if missing.  An existing one must be a folder (not a link) that
    this user owns and nobody else can open: a file imported from it runs as
    this user.

    Raises:
        TrepPinError: The folder exists and is not private to this user.
    """
    uid = os.getuid() if hasattr(os, "getuid") else None
    folder = Path(tempfile.gettempdir()) / f"trep-pin-{getpass.getuser() if uid is None else uid}"
    try:
        folder.mkdir(mode=0o700, parents=True)
    except FileExistsError:
        pass
    if uid is None:  # Windows: the temporary folder is the user's own
        return folder
    st = os.lstat(folder)
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != uid:
        raise TrepPinError(
            f"{folder}: expected a folder owned by this user (uid {uid}) for the sweep's "
            f"shipped files, found {'a folder' if stat.S_ISDIR(st.st_mode) else 'a file or link'}"
            f" owned by uid {st.st_uid}; remove it"
        )
    if st.st_mode & 0o077:
        os.chmod(folder, 0o700)
    return folder


def _sha256(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


def _local_file(entry: dict) -> str:
    """The shipped file here: the original if its content is the one shipped, else a copy.

    The copy goes to :func:`private_dir` (``<sha>/<name>``), written
    atomically, and its content is checked against the shipped hash before
    it is used, as the original's is.
    """
    path = Path(entry["path"])
    if _sha256(path) == entry["sha"]:
        return str(path)
    # another machine, or the file changed since the sweep started
    folder = private_dir() / entry["sha"]
    path = folder / entry["name"]
    if _sha256(path) != entry["sha"]:
        folder.mkdir(mode=0o700, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{entry['name']}.")
        with os.fdopen(fd, "wb") as f:
            f.write(entry["text"].encode("utf-8", "surrogateescape"))
        os.replace(tmp, path)  # atomic: workers may race
        if _sha256(path) != entry["sha"]:
            raise TrepPinError(f"{path}: the copy of {entry['path']} does not have its content")
    return str(path)


def point_row(summary: dict, metrics: Iterable[str] = ()) -> dict:
    """The figures of a sweep's row from a run's summary (:func:`trep_pin.job.run_summary`):
    how it ended, the codes of its warnings (each once), the built-in metrics and those
    named in ``metrics`` (the recipe's own; non-finite as None) and ``sim_wall_time_s``."""
    return {
        **{k: summary[k] for k in ("status", "completed", "diverged", "reason")},
        "warnings": list(dict.fromkeys(w["code"] for w in summary["warnings"])),
        **{k: json_safe(summary[k]) for k in (*Summary.names(), *metrics)},
        "sim_wall_time_s": summary["sim_wall_time_s"],
    }


def run_point(task: dict) -> dict:
    """Run one point of a sweep (or a batch of them, :func:`run_batch`): the worker of every
    backend.

    Args:
        task: From :meth:`~trep_pin.sweep.SweepPlan.task`: ``id``, ``recipe_text``,
            ``source`` (the recipe's path, for relative paths and messages),
            ``overrides`` (dotted key -> value) and ``files`` (the files the
            recipe names, with their text, used where the original is
            missing or changed).

    Returns:
        A row: ``id``, ``parameters``, ``status`` (``completed``,
        ``diverged``, ``failed`` for a run stopped by its code's error (a
        resolver that raised at some step: the figures of what it ran, as
        ``trep-pin run`` writes them), or ``invalid`` for a point that cannot
        start, e.g. an unreachable start), ``completed``, ``diverged``, ``reason``,
        ``warnings`` (the codes of the run's warnings, :mod:`trep_pin.validity`), the
        metrics of :func:`~trep_pin.metrics.summarize`, the recipe's own included
        (non-finite as None),
        ``sim_wall_time_s``, ``wall_time_s`` and ``cpu_time_s`` of the whole
        point [s], ``worker`` (``host:pid``) and ``finished`` (Unix time [s]);
        and ``python_warnings``, the Python warnings the task raised
        (:func:`python_warnings`), which the driver shows and does not save.
    """
    with warnings.catch_warnings(record=True) as caught:
        out = run_batch(task) if "batch" in task else _run_alone(task)
    out["python_warnings"] = python_warnings(caught)
    return out


def python_warnings(caught: Iterable[warnings.WarningMessage]) -> list[list[str]]:
    """The distinct warnings of a task, in the order raised, as plain data that any
    backend carries: ``[category's module, category's name, message]``."""
    seen = {}
    for w in caught:
        key = (w.category.__module__, w.category.__qualname__, str(w.message))
        seen.setdefault(key, list(key))
    return list(seen.values())


def _run_alone(task: dict) -> dict:
    """:func:`run_point` of a task of one point."""
    t0, c0 = time.perf_counter(), time.process_time()
    row = {"id": task["id"], "parameters": task["overrides"]}
    try:
        recipe = _point_recipe(task)
        # checked for convergence where the recipe asks; an error of its code: ``failed``
        run = simulate_recipe(recipe, keep_failed=True)
        row.update(point_row(run.summary, metric_names(recipe)))
    except TrepPinError as exc:
        row.update(_invalid(exc))
    return _finished(row, time.perf_counter() - t0, time.process_time() - c0)


def _point_recipe(task: dict) -> Recipe:
    """The point's recipe: the sweep's, with the shipped files and the point's overrides."""
    key = (task["source"], hashlib.sha256(task["recipe_text"].encode()).hexdigest())
    if key not in _RECIPES:
        _RECIPES[key] = parse_recipe(task["recipe_text"], task["source"])
    overrides = task["overrides"]
    shipped = {  # a swept file's entry is taken for the points of its value only
        f["key"]: _local_file(f) + f["suffix"]
        for f in task["files"]
        if f.get("value") is None or overrides.get(f["key"]) == f["value"]
    }
    return _RECIPES[key].with_overrides({**overrides, **shipped})


def _invalid(exc: TrepPinError) -> dict:
    return {"status": "invalid", "completed": False, "diverged": False, "reason": str(exc)}


def _finished(row: dict, wall: float, cpu: float) -> dict:
    row["wall_time_s"] = wall
    row["cpu_time_s"] = cpu
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    row["finished"] = time.time()
    return row


def run_batch(task: dict) -> dict:
    """Run the points of ``task["batch"]`` in lockstep batches.

    Returns:
        ``rows``: the rows of the points that ran (as :func:`run_point` makes
        them, a run stopped by its code's error ``failed``; each point's wall
        and CPU time its own building and judging plus an equal share of the
        batch's simulation), and ``crashed``: ``(point id, error)`` of points
        whose run raised without a record of it.
    """
    tasks, built, rows = task["batch"], [], {}
    for t in tasks:
        t0, c0 = time.perf_counter(), time.process_time()
        rows[t["id"]] = {"id": t["id"], "parameters": t["overrides"]}
        try:
            recipe = _point_recipe(t)
            exp = build_experiment(recipe)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            built.append((t["id"], recipe, exp, wall, cpu))
        except TrepPinError as exc:
            rows[t["id"]].update(_invalid(exc))
            _finished(rows[t["id"]], time.perf_counter() - t0, time.process_time() - c0)
    t1, c1 = time.perf_counter(), time.process_time()
    results = simulate_batch([b[2] for b in built], batch_size=max(1, len(built)))
    share = (time.perf_counter() - t1) / max(1, len(built))
    cpu_share = (time.process_time() - c1) / max(1, len(built))
    crashed = []
    for (pid, recipe, exp, wall, cpu), tr in zip(built, results):
        t2, c2 = time.perf_counter(), time.process_time()
        if isinstance(tr, BaseException):
            if getattr(tr, "trajectory", None) is None:
                crashed.append((pid, f"{type(tr).__name__}: {tr}"))
                del rows[pid]
                continue
            tr = tr.trajectory  # failed at a step: judged as simulate_recipe keeps it
        summary = judge_run(recipe, exp, tr).summary
        rows[pid].update(point_row(summary, metric_names(recipe)))
        wall += share + time.perf_counter() - t2
        _finished(rows[pid], wall, cpu + cpu_share + time.process_time() - c2)
    return {"rows": list(rows.values()), "crashed": crashed}
