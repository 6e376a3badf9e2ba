"""The worker of every backend: :func:`run_point` runs one point and returns its row.

It takes plain data and writes no files, so that local processes and Ray
tasks on other machines can run it: a spawned process or a Ray worker
imports it by its path, ``trep_pin.sweep.worker.run_point``.  A point is run
as every recipe is, by :func:`trep_pin.job.simulate_recipe`; its row is read
from the run's summary.
"""

from __future__ import annotations

import getpass
import hashlib
import os
import socket
import stat
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path

from ..exceptions import TrepPinError
from ..job import simulate_recipe
from ..metrics import Summary
from ..outputs import json_safe
from ..recipe import Recipe, metric_names, parse_recipe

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
        unreachable start), ``completed``, ``diverged``, ``reason``,
        ``warnings`` (the codes of the run's warnings, :mod:`trep_pin.validity`), the
        metrics of :func:`~trep_pin.metrics.summarize`, the recipe's own included
        (non-finite as None),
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
        run = simulate_recipe(recipe, check_convergence=False)
        row.update(point_row(run.summary, metric_names(recipe)))
    except TrepPinError as exc:
        row.update(status="invalid", completed=False, diverged=False, reason=str(exc))
    row["wall_time_s"] = time.perf_counter() - t0
    row["cpu_time_s"] = time.process_time() - c0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    row["finished"] = time.time()
    return row
