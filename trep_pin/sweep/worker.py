"""The worker of every backend: :func:`run_point` runs one point and returns its row.

It takes plain data and writes no files, so that local processes and Ray
tasks on other machines can run it: a spawned process or a Ray worker
imports it by its path, ``trep_pin.sweep.worker.run_point``.
"""

from __future__ import annotations

import hashlib
import math
import os
import socket
import tempfile
import time
from pathlib import Path

import numpy as np

from ..exceptions import TrepPinError
from ..metrics import summarize
from ..recipe import Recipe, build_experiment, parse_recipe
from ..run import simulate

_RECIPES: dict[tuple[str, str], Recipe] = {}  # per worker process
_LOCAL_FILES: dict[tuple[str, str], str] = {}


def _local_file(entry: dict) -> str:
    """The shipped file here: the original if unchanged, else a copy in the temp folder."""
    key = (entry["path"], entry["sha"])
    if key not in _LOCAL_FILES:
        path = Path(entry["path"])
        try:
            same = hashlib.sha256(path.read_bytes()).hexdigest() == entry["sha"]
        except OSError:
            same = False
        if not same:  # another machine, or the file changed since the sweep started
            folder = Path(tempfile.gettempdir()) / "trep-pin-sweep-files" / entry["sha"][:16]
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / entry["name"]
            if not path.is_file():
                tmp = folder / f".{entry['name']}.{os.getpid()}"
                tmp.write_text(entry["text"])
                os.replace(tmp, path)  # atomic: workers may race
        _LOCAL_FILES[key] = str(path)
    return _LOCAL_FILES[key]


def _clean(value):
    """JSON-safe: non-finite floats -> None, numpy scalars -> Python numbers."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def run_point(task: dict) -> dict:
    """Run one point of a sweep: the worker of every backend.

    Args:
        task: From :meth:`~trep_pin.sweep.SweepPlan.task`: ``id``, ``recipe_text``,
            ``source`` (the recipe's path, for relative paths and messages),
            ``overrides`` (dotted key -> value) and ``files`` (the files the
            recipe names, with their text, used where the original is
            missing or changed).

    Returns:
        A row: ``id``, ``parameters``, ``status`` (``completed``,
        ``diverged``, or ``invalid`` for a point that cannot start, e.g. an
        unreachable start), ``completed``, ``diverged``, ``reason``, the
        metrics of :func:`~trep_pin.metrics.summarize` (non-finite as None),
        ``sim_wall_time_s``, ``wall_time_s`` and ``cpu_time_s`` of the whole
        point [s], ``worker`` (``host:pid``) and ``finished`` (Unix time [s]).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    row = {"id": task["id"], "parameters": task["overrides"]}
    key = (task["source"], hashlib.sha256(task["recipe_text"].encode()).hexdigest())
    try:
        if key not in _RECIPES:
            _RECIPES[key] = parse_recipe(task["recipe_text"], task["source"])
        shipped = {f["key"]: _local_file(f) + f["suffix"] for f in task["files"]}
        recipe = _RECIPES[key].with_overrides({**shipped, **task["overrides"]})
        tr = simulate(build_experiment(recipe))
        status = "completed" if tr.completed else ("diverged" if tr.diverged else "interrupted")
        row.update(
            status=status,
            completed=tr.completed,
            diverged=tr.diverged,
            reason=tr.reason or "completed",
        )
        row.update({k: _clean(v) for k, v in summarize(tr).items()})
        row["sim_wall_time_s"] = tr.wall_time_s
    except TrepPinError as exc:
        row.update(status="invalid", completed=False, diverged=False, reason=str(exc))
    row["wall_time_s"] = time.perf_counter() - t0
    row["cpu_time_s"] = time.process_time() - c0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    row["finished"] = time.time()
    return row
