r"""Parameter sweeps: many runs of one recipe, in parallel, resumable.

A recipe's ``sweep`` section (checked with the rest of the recipe by
:mod:`trep_pin.recipe`; ``trep-pin run`` ignores it) names dotted recipe keys
and their values::

    sweep:
      mode: grid                  # grid: every combination | random: `samples` draws
      samples: 200                # random mode
      seed: 0                     # random mode
      metric: rms_xi_last_2s      # a key of trep_pin.metrics.summarize, for the figure
      colour_scale: auto          # auto | linear | log (auto: log for wide-ranging metrics)
      parameters:
        gains.g_b: {values: [0, 5, 10, 20]}                 # explicit values
        gains.b_b: {range: [-20000, 0], num: 15}            # linspace (grid) / uniform (random)
        robot.base.stiffness: {range: [100, 400], num: 5, scale: log}   # geomspace / log-uniform
        initial.q_deg.1: {values: [-50, -53, -56]}          # an index into a list
        robot.masses.tip: {values: [0.05, 0.095, 0.2]}      # an entry of a mapping

Each point of a sweep is the recipe with those keys replaced
(:meth:`~trep_pin.recipe.Recipe.with_overrides`, which re-validates it); its
id is a hash of the overrides.  :func:`run_point`, the worker, takes plain
data (recipe text, source path, overrides and the text of the files the
recipe names) and returns one row: the parameters, how the run ended, every
summary metric, and its wall and CPU time.  It writes no per-run files.

Rows are appended to ``DIR/results.jsonl``, one JSON line each, as they
arrive.  ``DIR/sweep.json`` holds hashes of the sweep's definition: the
recipe (without name, description, outputs and the sweep section), the sweep
section (without ``metric`` and ``colour_scale``, which change no run) and
the files the recipe names.  A rerun of the same sweep skips the points
already in ``results.jsonl``; a folder holding a different definition is
refused unless ``--restart``.  At the end the rows go to ``DIR/results.csv``
(and ``results.parquet`` when pyarrow imports), and ``DIR/sweep.png`` shows
the metric (see :func:`plot_sweep`).

Backends: ``local`` processes (:class:`LocalBackend`) or a ``ray`` cluster
(:class:`RayBackend`); any object with the same methods works.  The local
workers are fresh interpreters ("spawn"), so a script that calls
:func:`run_sweep` must do so under ``if __name__ == "__main__":``.
"""

from __future__ import annotations

import argparse
import copy
import csv
import datetime
import hashlib
import itertools
import json
import math
import os
import signal
import socket
import sys
import tempfile
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .exceptions import RecipeError, TrepPinError
from .metrics import summarize
from .recipe import (
    Recipe,
    build_experiment,
    load_recipe,
    parse_recipe,
    schema_entry,
    summary_metrics,
)
from .run import simulate

#: Files of a sweep folder (``--restart`` removes these, nothing else).
SWEEP_FILES = ("sweep.json", "results.jsonl", "results.csv", "results.parquet", "sweep.png")
#: Row statuses that count as finished (``invalid``: the point cannot start).
FINISHED = ("completed", "diverged", "invalid")
_ROW_STATUS = ("status", "completed", "diverged", "reason")
_ROW_TIMES = ("sim_wall_time_s", "wall_time_s", "cpu_time_s", "worker", "finished")


# ------------------------------------------------------------------ the plan
@dataclass(frozen=True)
class Point:
    """One run of a sweep: the recipe keys it replaces, and a stable id."""

    id: str
    overrides: dict


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep: its points and what to report.

    Attributes:
        recipe: The base recipe.
        parameters: The swept dotted keys, in the recipe's order.
        points: Distinct points (grid: the first parameter varies slowest).
        metric: Summary metric of the figure.
        definition: Hashes of the recipe, the sweep section and the files.
        files: The files the recipe names, shipped with each task.
        units: Unit of each metric, for labels.
    """

    recipe: Recipe
    parameters: tuple[str, ...]
    points: tuple[Point, ...]
    metric: str
    definition: dict
    files: tuple[dict, ...] = ()
    units: dict = field(default_factory=dict)

    @property
    def sweep(self) -> dict:
        return self.recipe.data["sweep"]

    def task(self, point: Point) -> dict:
        """The worker's input for one point: plain, picklable data."""
        return {
            "id": point.id,
            "recipe_text": self.recipe.text,
            "source": str(Path(self.recipe.source).resolve()),
            "overrides": point.overrides,
            "files": self.files,
        }


def _digest(obj) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _vkey(value) -> str:
    """A hashable key of a parameter value (values may be lists)."""
    return json.dumps(value, sort_keys=True, default=str)


def point_id(overrides: dict) -> str:
    """Stable id of a point: a hash of its overrides (12 hex digits)."""
    return _digest(overrides)[:12]


def _cast(key: str, x) -> int | float:
    """A generated number as the key wants it: an int for integer keys, else a float."""
    types = schema_entry(key)[0]
    types = types if isinstance(types, tuple) else (types,)
    if int in types and float not in types:
        return int(round(float(x)))
    return float(x)


def _grid_values(key: str, spec: dict) -> list:
    if "values" in spec:
        return list(spec["values"])
    lo, hi = spec["range"]
    make = np.geomspace if spec.get("scale") == "log" else np.linspace
    return [_cast(key, x) for x in make(lo, hi, spec["num"])]


def _random_values(key: str, spec: dict, n: int, rng: np.random.Generator) -> list:
    if "values" in spec:
        return [spec["values"][i] for i in rng.integers(len(spec["values"]), size=n)]
    lo, hi = spec["range"]
    if spec.get("scale") == "log":
        return [_cast(key, x) for x in np.exp(rng.uniform(math.log(lo), math.log(hi), n))]
    return [_cast(key, x) for x in rng.uniform(lo, hi, n)]


def expand(recipe: Recipe) -> list[dict]:
    """The overrides of every point of a recipe's sweep (duplicates kept).

    ``grid``: the product of the parameters' values, the first parameter
    varying slowest; a ``range`` gives ``num`` values from ``numpy.linspace``
    (``geomspace`` for ``scale: log``; ``num: 1`` gives the low end).
    ``random``: ``samples`` points drawn with ``numpy.random.default_rng(seed)``,
    parameter after parameter: a ``range`` uniformly (log-uniformly for
    ``scale: log``), ``values`` one of them with equal chances.  Integer keys
    get rounded values.
    """
    sw = recipe.data["sweep"]
    params = sw["parameters"] or {}
    if sw["mode"] == "grid":
        axes = [_grid_values(k, spec) for k, spec in params.items()]
        return [dict(zip(params, combo)) for combo in itertools.product(*axes)]
    rng = np.random.default_rng(sw["seed"])
    columns = [_random_values(k, spec, sw["samples"], rng) for k, spec in params.items()]
    return [dict(zip(params, row)) for row in zip(*columns)]


def _file_entry(key: str, written: str, path: Path, suffix: str = "") -> dict:
    text = path.read_text()
    return {
        "key": key,  # the recipe key that names the file
        "written": written,  # as the recipe writes it
        "path": str(path.resolve()),
        "name": path.name,
        "sha": hashlib.sha256(text.encode()).hexdigest(),
        "text": text,
        "suffix": suffix,  # ":Class" of a resolver file
    }


def _recipe_files(recipe: Recipe, swept: tuple[str, ...]) -> tuple[dict, ...]:
    """The URDF and the resolver file a recipe names (a swept one is not shipped)."""
    d, out = recipe.data, []
    if "robot.urdf" not in swept:
        urdf = Path(d["robot"]["urdf"])
        out.append(_file_entry("robot.urdf", str(urdf), recipe.base_dir / urdf))
    target, _, cls = d["resolver"]["name"].rpartition(":")
    if "resolver.name" not in swept and target.endswith(".py"):
        out.append(_file_entry("resolver.name", target, recipe.base_dir / target, ":" + cls))
    return tuple(out)


def _point_error(exc: RecipeError, recipe: Recipe, key: str, where: str) -> RecipeError:
    msg = str(exc).removeprefix(f"{exc.source}: ")
    return RecipeError(recipe.source, key, f"{where}: {msg}")


def plan_sweep(recipe: Recipe) -> SweepPlan:
    """Expand and check a recipe's sweep, before anything runs.

    Every value of every parameter (the two ends of a ``range``) is applied
    alone to the recipe, which re-validates types and values; the base
    recipe and the first point are built (model, path, resolver).  A point
    that fails only in combination (e.g. an unreachable start) runs as a
    row with status ``invalid``.

    Raises:
        RecipeError: No sweep section, or a value the recipe does not take.
    """
    if "sweep" not in recipe.raw:
        raise RecipeError(
            recipe.source, "sweep", "missing section; expected the parameters to sweep"
        )
    sw = recipe.data["sweep"]
    params = tuple(sw["parameters"])
    unique: dict[str, dict] = {}
    for overrides in expand(recipe):
        unique.setdefault(point_id(overrides), overrides)
    points = tuple(Point(i, o) for i, o in unique.items())
    for key in params:
        values = {_vkey(p.overrides[key]): p.overrides[key] for p in points}
        if "range" in sw["parameters"][key]:  # numbers between two ends: check the ends
            values = {"lo": min(values.values()), "hi": max(values.values())}
        for value in values.values():
            try:
                recipe.with_overrides({key: value})
            except RecipeError as exc:
                raise _point_error(
                    exc, recipe, f"sweep.parameters.{key}", f"value {value!r}"
                ) from None
    exp = build_experiment(recipe)
    try:
        build_experiment(recipe.with_overrides(points[0].overrides))
    except RecipeError as exc:
        raise _point_error(exc, recipe, "sweep.parameters", f"at {points[0].overrides}") from None

    files = _recipe_files(recipe, params)
    data = copy.deepcopy(recipe.data)
    for key in ("name", "description", "output", "sweep"):
        data.pop(key, None)
    unused = ("metric", "colour_scale") + (("samples", "seed") if sw["mode"] == "grid" else ())
    definition = {
        "recipe": _digest(data),
        "sweep": _digest({k: v for k, v in sw.items() if k not in unused}),
        "files": {f["written"]: f["sha"] for f in files},
    }
    robot = exp.robot
    kinds = [robot.model.joints[robot.model.getJointId(b)].shortname() for b in robot.base_joints]
    prismatic = ["P" in k for k in kinds]
    defl = "m" if all(prismatic) else ("rad" if not any(prismatic) else "m or rad")
    units = {
        "t_end": "s",
        "max_abs_xi": defl,
        "rms_xi_last_2s": defl,
        "max_e_track": "m",
        "rms_e_track": "m",
        "max_abs_dq_cmd": "rad/s",
        "sim_wall_time_s": "s",
    }
    return SweepPlan(recipe, params, points, sw["metric"], definition, files, units)


# ---------------------------------------------------------------- the worker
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
        task: From :meth:`SweepPlan.task`: ``id``, ``recipe_text``,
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


# ----------------------------------------------------------------- backends
def _worker_init(driver: int) -> None:
    """Leave Ctrl-C to the driver (it stops the sweep cleanly); exit when it dies."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch():  # a killed driver would leave its workers waiting forever
        while os.getppid() == driver:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="trep-pin-driver-watch", daemon=True).start()


class LocalBackend:
    """Worker processes on this machine (``ProcessPoolExecutor``, "spawn" context).

    The backend interface, which :class:`RayBackend` shares: ``slots`` (runs
    at a time), ``submit(task)`` -> a handle, ``wait(handles, timeout)`` ->
    the finished ones, ``result(handle)`` -> the row (raises the worker's
    exception), ``cancel(handles, force)`` (drop those not started; with
    ``force`` stop the running ones too) and ``close(abandon)``.

    Args:
        workers: Processes; default ``os.cpu_count()``.
    """

    def __init__(self, workers: int | None = None):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.slots = int(workers or os.cpu_count() or 1)
        # "spawn": fresh interpreters, nothing inherited from the driver's threads
        ctx = multiprocessing.get_context("spawn")
        self._pool = ProcessPoolExecutor(
            self.slots, mp_context=ctx, initializer=_worker_init, initargs=(os.getpid(),)
        )

    def __repr__(self) -> str:
        return f"local backend ({self.slots} worker process{'es' if self.slots > 1 else ''})"

    def submit(self, task: dict):
        return self._pool.submit(run_point, task)

    def wait(self, handles: list, timeout: float) -> list:
        from concurrent.futures import FIRST_COMPLETED, wait

        return list(wait(handles, timeout, return_when=FIRST_COMPLETED).done)

    def result(self, handle) -> dict:
        return handle.result()

    def cancel(self, handles: list, force: bool = False) -> None:
        for h in handles:
            h.cancel()  # only those not started; running ones stop in close(abandon=True)

    def close(self, abandon: bool = False) -> None:
        if abandon:
            procs = getattr(self._pool, "_processes", None) or {}
            for proc in list(procs.values()):
                proc.terminate()
        self._pool.shutdown(wait=not abandon, cancel_futures=True)


class RayBackend:
    """The same worker as Ray tasks of one CPU each, on a cluster or a local Ray.

    Every node needs trep-pin installed (``pip install 'trep-pin[ray]'``);
    the recipe's URDF and resolver file travel with each task, so the nodes
    need no copy of them.  A Ray the caller has initialised is used as it
    is, and left running.

    Args:
        address: ``ray.init`` address (``auto``, ``ray://head:10001``);
            default: start a local Ray on this machine.
        slots: Tasks in flight at a time; default: the cluster's CPUs.
    """

    def __init__(self, address: str | None = None, slots: int | None = None):
        try:
            import ray
        except ImportError:
            raise TrepPinError(
                "--backend ray needs Ray: pip install 'trep-pin[ray]' (or pip install ray)"
            ) from None
        self._ray = ray
        self._owned = not ray.is_initialized()
        if self._owned:
            ray.init(address=address, log_to_driver=False)
        self._remote = ray.remote(num_cpus=1)(run_point)
        self.slots = int(slots or max(1, int(ray.cluster_resources().get("CPU", 1))))
        self.address = address or ("a local Ray" if self._owned else "the running Ray")

    def __repr__(self) -> str:
        return f"ray backend ({self.address}, {self.slots} tasks at a time)"

    def submit(self, task: dict):
        return self._remote.remote(task)

    def wait(self, handles: list, timeout: float) -> list:
        ready, rest = self._ray.wait(handles, num_returns=1, timeout=timeout)
        if ready and rest:
            more, _ = self._ray.wait(rest, num_returns=len(rest), timeout=0)
            ready += more
        return ready

    def result(self, handle) -> dict:
        return self._ray.get(handle)

    def cancel(self, handles: list, force: bool = False) -> None:
        if not force:
            return  # Ray cannot tell waiting tasks from running ones: let them finish
        for h in handles:
            try:
                self._ray.cancel(h, force=True)
            except Exception:  # noqa: BLE001 - finished or gone already
                pass

    def close(self, abandon: bool = False) -> None:
        if self._owned:
            self._ray.shutdown()


def make_backend(name: str, workers: int | None = None, ray_address: str | None = None):
    """A backend by name, ``local`` or ``ray``."""
    if ray_address is not None and name != "ray":
        raise TrepPinError("--ray-address is for --backend ray")
    if workers is not None and workers < 1:
        raise TrepPinError(f"--workers: expected at least 1, got {workers}")
    if name == "local":
        return LocalBackend(workers)
    if name == "ray":
        return RayBackend(ray_address, workers)
    raise TrepPinError(f"unknown backend {name!r}; expected 'local' or 'ray'")


# ---------------------------------------------------------------- the folder
class SweepStore:
    """A sweep folder: ``sweep.json`` (the definition) and ``results.jsonl`` (the rows)."""

    def __init__(self, folder: Path | str):
        self.folder = Path(folder)
        self.meta = self.folder / "sweep.json"
        self.results = self.folder / "results.jsonl"
        self._fh = None

    def prepare(self, plan: SweepPlan, restart: bool = False) -> tuple[dict[str, dict], str]:
        """Check the folder against the plan; return its finished rows and a note.

        Raises:
            TrepPinError: The folder holds another sweep's results (and not
                ``restart``), or files no sweep wrote.
        """
        f, note = self.folder, ""
        if f.exists() and not f.is_dir():
            raise TrepPinError(f"{f}: exists and is not a folder")
        if f.is_dir() and any(f.iterdir()) and not self.meta.exists():
            raise TrepPinError(
                f"{f}: folder is not empty and has no sweep.json (not a sweep folder); "
                "choose another one with --out"
            )
        created = None
        if self.meta.exists():
            try:
                old = json.loads(self.meta.read_text())
                created = old.get("created")
                changed = [k for k, v in plan.definition.items() if old["definition"].get(k) != v]
            except (ValueError, KeyError, TypeError, AttributeError):
                changed = ["unreadable"]
            if restart:
                n = self._count_lines()
                for name in SWEEP_FILES:
                    (f / name).unlink(missing_ok=True)
                note, created = f"--restart: discarded {n} earlier result(s) in {f}/", None
            elif changed:
                what = {
                    "recipe": "the recipe",
                    "sweep": "the sweep section",
                    "files": "a file the recipe names",
                    "unreadable": "sweep.json is unreadable",
                }
                raise TrepPinError(
                    f"{f}: holds the results of a different sweep "
                    f"({', '.join(what[c] for c in changed)} changed since); rerun with "
                    "--restart to discard them, or choose another folder with --out"
                )
        f.mkdir(parents=True, exist_ok=True)
        now = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
        meta = {
            "recipe": plan.recipe.source,
            "name": plan.recipe.name,
            "created": created or now,
            "mode": plan.sweep["mode"],
            "parameters": list(plan.parameters),
            "points": len(plan.points),
            "metric": plan.metric,
            "definition": plan.definition,
        }
        self.meta.write_text(json.dumps(meta, indent=2) + "\n")
        return self.finished(plan), note

    def _count_lines(self) -> int:
        try:
            with self.results.open() as fh:
                return sum(1 for line in fh if line.strip())
        except OSError:
            return 0

    def finished(self, plan: SweepPlan) -> dict[str, dict]:
        """Rows of ``results.jsonl`` that are finished points of this plan (the first per id)."""
        wanted = {p.id: p.overrides for p in plan.points}
        rows: dict[str, dict] = {}
        if not self.results.exists():
            return rows
        for line in self.results.read_text().splitlines():
            try:
                row = json.loads(line)
            except ValueError:
                continue  # a line cut short by a kill
            rid = row.get("id") if isinstance(row, dict) else None
            if (
                rid in wanted
                and rid not in rows
                and row.get("parameters") == wanted[rid]
                and row.get("status") in FINISHED
            ):
                rows[rid] = row
        return rows

    def append(self, row: dict) -> None:
        """Add one row and flush it: a kill loses no finished point."""
        if self._fh is None:
            torn = False
            if self.results.exists() and self.results.stat().st_size:
                with self.results.open("rb") as fh:
                    fh.seek(-1, os.SEEK_END)
                    torn = fh.read(1) != b"\n"
            self._fh = self.results.open("a")
            if torn:  # end the line a kill cut short, so that it stays alone
                self._fh.write("\n")
        self._fh.write(json.dumps({k: _clean(v) for k, v in row.items()}) + "\n")
        self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


# ------------------------------------------------------------------ progress
class SweepProgress:
    """``done/total``, diverged count, elapsed time and ETA on stderr.

    Redrawn in place on a terminal; otherwise one line every 10 %.
    """

    def __init__(self, name: str, total: int, done: list[dict] = (), stream=None):
        self.name, self.total, self.start = name, total, len(done)
        self.done = len(done)
        self.diverged = sum(r.get("status") == "diverged" for r in done)
        self.invalid = sum(r.get("status") == "invalid" for r in done)
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty()
        self.t0 = time.perf_counter()
        self._drawn, self._decile = 0.0, -1

    def update(self, row: dict | None = None) -> None:
        """Count a finished row (or just refresh the clock with ``None``)."""
        if row is not None:
            self.done += 1
            self.diverged += row.get("status") == "diverged"
            self.invalid += row.get("status") == "invalid"
        now = time.perf_counter()
        decile = 10 * self.done // max(self.total, 1)
        if self.tty and (now - self._drawn > 0.1 or self.done == self.total):
            self.stream.write("\r" + self.line() + "\033[K")
            self.stream.flush()
            self._drawn = now
        elif not self.tty and row is not None and decile != self._decile:
            self.stream.write(self.line() + "\n")
            self.stream.flush()
        self._decile = decile

    def line(self) -> str:
        el = time.perf_counter() - self.t0
        ran, left = self.done - self.start, self.total - self.done
        eta = "done" if not left else (f"ETA {el / ran * left:.0f} s" if ran else "ETA ?")
        pct = 100 * self.done // max(self.total, 1)
        bar = "#" * (pct // 5) + "-" * (20 - pct // 5)
        bad = f", {self.invalid} invalid" if self.invalid else ""
        return (
            f"  {self.name} [{bar}] {self.done}/{self.total} {pct:3d}%  "
            f"{self.diverged} diverged{bad}  {el:.1f} s  {eta}"
        )

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


# ---------------------------------------------------------------- the driver
@dataclass
class SweepOutcome:
    """What one call of :func:`run_sweep` did.

    Attributes:
        rows: Every finished row of the plan, sorted by parameters.
        ran: Points run by this call.
        resumed: Points found finished in ``results.jsonl``.
        crashed: ``(point id, error)`` of points whose worker failed
            unexpectedly; they are not saved, so a rerun retries them.
        interrupted: Stopped by Ctrl-C.
        wall_time_s: Wall time of this call's runs [s].
        busy_time_s: Sum of the wall times of this call's runs [s]
            (``busy / wall``: runs at a time on average).
        cpu_time_s: Sum of their CPU times [s].
        backend: The backend's description.
        files: The files written at the end.
        note: What ``--restart`` discarded.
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


def _sort_key(value):
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return (0, float(value), "")
    return (1, 0.0, _vkey(value))


def _is_number(value) -> bool:
    return _sort_key(value)[0] == 0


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

    Ctrl-C stops submitting, waits for the runs going on (a second Ctrl-C
    abandons them), keeps every finished row and writes the outputs of
    what finished; a rerun resumes.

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
    done, note = store.prepare(plan, restart)
    todo = deque(p for p in plan.points if p.id not in done)
    rows, new, crashed = dict(done), [], []
    interrupted, desc = False, "no backend"
    prog = (
        SweepProgress(plan.recipe.name, len(plan.points), list(done.values())) if progress else None
    )
    t0 = time.perf_counter()
    if todo:
        be = make_backend(backend, workers, ray_address) if isinstance(backend, str) else backend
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
            except KeyboardInterrupt:
                interrupted = True
                todo.clear()
                be.cancel(list(inflight))
                if prog:
                    prog.close()
                print(
                    "trep-pin: stopping; waiting for the runs going on to finish "
                    "(Ctrl-C again to abandon them)",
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
    files = write_tables(ordered, plan, store.folder)
    if figure and ordered:
        files.append(plot_sweep(ordered, plan, store.folder / "sweep.png"))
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
    )


# ---------------------------------------------------------- table and figure
def table_columns(rows: list[dict], plan: SweepPlan) -> list[str]:
    """``id``, the parameters, the status, the metrics, then the times."""
    known = [m for m in summary_metrics() if m not in _ROW_TIMES]
    seen = {k for r in rows for k in r} - {"id", "parameters", *_ROW_STATUS, *_ROW_TIMES}
    metrics = [m for m in known if m in seen] + sorted(seen - set(known))
    return ["id", *plan.parameters, *_ROW_STATUS, *metrics, *_ROW_TIMES]


def _flat_rows(rows: list[dict], plan: SweepPlan, cols: list[str]) -> list[dict]:
    flat = []
    for r in rows:
        f = {c: r.get(c) for c in cols}
        f.update(r["parameters"])
        flat.append(f)
    for key in plan.parameters:  # one type per column: ints become floats beside floats
        vals = [f[key] for f in flat]
        if all(_is_number(v) for v in vals) and any(isinstance(v, float) for v in vals):
            for f in flat:
                f[key] = float(f[key])
    return flat


def write_tables(rows: list[dict], plan: SweepPlan, folder: Path) -> list[Path]:
    """``results.csv`` (None as empty) and, when pyarrow imports, ``results.parquet``."""
    cols = table_columns(rows, plan)
    flat = _flat_rows(rows, plan, cols)
    path = folder / "results.csv"
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for f in flat:
            w.writerow(["" if f[c] is None else f[c] for c in cols])
    written = [path]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    try:
        pq.write_table(pa.Table.from_pylist(flat), folder / "results.parquet")
        written.append(folder / "results.parquet")
    except (pa.ArrowException, TypeError, ValueError) as exc:
        print(f"trep-pin: results.parquet not written: {exc}", file=sys.stderr)
    return written


#: Metrics whose colour scale ``auto`` makes logarithmic when they span > 30x.
_LOG_METRICS = {"max_abs_xi", "rms_xi_last_2s", "max_e_track", "rms_e_track", "max_abs_dq_cmd"}


def _fmt(value) -> str:
    return f"{value:.4g}" if _is_number(value) else str(value)


class _Axis(NamedTuple):
    """One parameter on a figure axis: its values, their positions and cell edges."""

    key: str
    values: list
    pos: np.ndarray
    edges: np.ndarray
    to_scale: bool  # positions are the values (else 0, 1, ... labelled with them)
    log: bool
    index: dict

    @classmethod
    def of(cls, plan: SweepPlan, key: str, ordinal: bool) -> _Axis:
        vals = {_vkey(p.overrides[key]): p.overrides[key] for p in plan.points}
        values = sorted(vals.values(), key=_sort_key)
        to_scale = all(_is_number(v) for v in values) and not ordinal
        log = to_scale and plan.sweep["parameters"][key].get("scale") == "log"
        pos = np.array(values, dtype=float) if to_scale else np.arange(len(values), dtype=float)
        t = np.log(pos) if log else pos
        if len(t) == 1:
            half = 0.3 if log else max(0.5, 0.1 * abs(t[0]))
            mid = np.array([t[0] - half, t[0] + half])
        else:
            inner = (t[1:] + t[:-1]) / 2
            mid = np.concatenate([[2 * t[0] - inner[0]], inner, [2 * t[-1] - inner[-1]]])
        edges = np.exp(mid) if log else mid
        return cls(
            key, values, pos, edges, to_scale, log, {_vkey(v): i for i, v in enumerate(values)}
        )

    def i(self, row: dict) -> int:
        return self.index[_vkey(row["parameters"][self.key])]

    def at(self, row: dict) -> float:
        return float(self.pos[self.i(row)])

    def dress(self, ax, which: str) -> None:
        getattr(ax, f"set_{which}label")(self.key)
        if self.log:
            getattr(ax, f"set_{which}scale")("log")
        if not self.to_scale:
            getattr(ax, f"set_{which}ticks")(self.pos, [_fmt(v) for v in self.values])


class _SweepFigure:
    """The figure of :func:`plot_sweep`: shared data, one method per kind."""

    def __init__(self, rows: list[dict], plan: SweepPlan):
        from matplotlib.colors import LogNorm, Normalize
        from matplotlib.figure import Figure

        self.rows, self.plan, self.metric = rows, plan, plan.metric
        sw = plan.sweep
        self.unit = plan.units.get(self.metric)
        self.ok = [r for r in rows if r["status"] == "completed" and r.get(self.metric) is not None]
        vals = np.array([r[self.metric] for r in self.ok], dtype=float)
        vals = vals[np.isfinite(vals)]
        positive = vals[vals > 0]
        self.log = sw["colour_scale"] == "log" or (
            sw["colour_scale"] == "auto"
            and self.metric in _LOG_METRICS
            and positive.size == vals.size > 1
            and positive.max() > 30 * positive.min()
        )
        shown = positive if self.log else vals
        norm = LogNorm if self.log else Normalize
        self.norm = norm(shown.min(), shown.max()) if shown.size else None
        unit = f" [{self.unit}]" if self.unit else ""
        self.label = f"{self.metric}{unit}" + (", log scale" if self.log else "")
        self.n = {s: sum(1 for r in rows if r["status"] == s) for s in FINISHED}
        self.best = min(self.ok, key=lambda r: r[self.metric]) if self.ok else None
        self.fig = Figure(figsize=(8.0, 6.2), dpi=120, layout="constrained")
        self.ax = self.fig.subplots()
        self.legend: list = []

    def star(self, x: float, y: float) -> None:
        self.ax.plot([x], [y], "*", color="gold", mec="k", ms=18, zorder=5)

    def line(self, x: _Axis) -> str:
        from matplotlib.patches import Patch

        ax, m = self.ax, self.metric
        done = sorted(self.ok, key=x.at)
        (ln,) = ax.plot([x.at(r) for r in done], [r[m] for r in done], "o-", color="C0")
        ln.set_label(f"completed ({self.n['completed']})")
        self.legend.append(ln)
        for status, colour, what in (
            ("diverged", "C3", "diverged"),
            ("invalid", "0.3", "could not start"),
        ):
            for r in self.rows:
                if r["status"] == status:
                    ax.axvline(x.at(r), color=colour, alpha=0.3, lw=4)
            if self.n[status]:
                self.legend.append(
                    Patch(color=colour, alpha=0.3, label=f"{what} ({self.n[status]})")
                )
        if self.best is not None:
            self.star(x.at(self.best), self.best[m])
        ax.set_ylabel(self.label)
        if self.log:
            ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        return f"{m} over {x.key}"

    def heatmap(self, x: _Axis, y: _Axis, others: tuple[str, ...]) -> str:
        from matplotlib.patches import Patch, Rectangle

        ax, m = self.ax, self.metric
        Z = np.full((len(y.values), len(x.values)), np.nan)
        state = np.zeros(Z.shape, dtype=int)  # 0 not run, 1 completed, 2 diverged, 3 invalid
        for r in self.rows:
            i, j = y.i(r), x.i(r)
            if r["status"] == "completed" and r.get(m) is not None:
                Z[i, j] = np.fmin(Z[i, j], r[m])  # the minimum over the other parameters
                state[i, j] = 1
            elif state[i, j] != 1:
                state[i, j] = 2 if r["status"] == "diverged" or state[i, j] == 2 else 3
        if self.log:
            Z[~(Z > 0)] = np.nan
        mesh = ax.pcolormesh(
            x.edges, y.edges, np.ma.masked_invalid(Z), cmap="viridis", norm=self.norm
        )
        self.fig.colorbar(mesh, ax=ax, label=self.label)
        looks = {2: ("0.82", "xx", "diverged"), 3: ("white", "..", "could not start")}
        for (i, j), s in np.ndenumerate(state):
            if s in looks:
                w, h = x.edges[j + 1] - x.edges[j], y.edges[i + 1] - y.edges[i]
                face, hatch, _ = looks[s]
                ax.add_patch(
                    Rectangle((x.edges[j], y.edges[i]), w, h, lw=0, facecolor=face,
                              edgecolor="0.45", hatch=hatch)
                )  # fmt: skip
        for s, status in ((2, "diverged"), (3, "invalid")):
            if self.n[status]:
                face, hatch, what = looks[s]
                label = f"{what} ({self.n[status]})"
                self.legend.append(
                    Patch(facecolor=face, edgecolor="0.45", hatch=hatch, label=label)
                )
        if (state == 0).any():
            self.legend.append(Patch(facecolor="white", edgecolor="0.6", label="not run yet"))
        if self.best is not None:
            self.star(x.at(self.best), y.at(self.best))
        ax.set_xlim(x.edges[0], x.edges[-1])
        ax.set_ylim(y.edges[0], y.edges[-1])
        agg = f"\n(each cell: minimum over {', '.join(others)}, completed runs)" if others else ""
        return f"{m} over {x.key} × {y.key}{agg}"

    def scatter(self, x: _Axis, y: _Axis, others: tuple[str, ...]) -> str:
        ax, m = self.ax, self.metric
        done = sorted(self.ok, key=lambda r: -r[m])  # the lowest drawn last, on top
        xy = ([x.at(r) for r in done], [y.at(r) for r in done])
        sc = ax.scatter(*xy, c=[r[m] for r in done], s=36, cmap="viridis", norm=self.norm)
        if done:
            self.fig.colorbar(sc, ax=ax, label=self.label)
        bad = [r for r in self.rows if r["status"] != "completed"]
        if bad:
            label = f"diverged or could not start ({len(bad)})"
            xy = ([x.at(r) for r in bad], [y.at(r) for r in bad])
            self.legend.append(ax.scatter(*xy, marker="x", color="0.35", label=label))
        if self.best is not None:
            self.star(x.at(self.best), y.at(self.best))
        agg = f"\n(each dot one run, over all values of {', '.join(others)})" if others else ""
        return f"{m} over {x.key} × {y.key}{agg}"

    def finish(self, shown: str, path: Path) -> Path:
        ax, total, where = self.ax, len(self.plan.points), ""
        if self.best is not None:
            (star,) = ax.plot([], [], "*", color="gold", mec="k", ms=12, ls="none")
            where = ", ".join(f"{k} = {_fmt(v)}" for k, v in self.best["parameters"].items())
            unit = f" {self.unit}" if self.unit else ""
            star.set_label(f"minimum {self.best[self.metric]:.3g}{unit} at {where}")
            self.legend.append(star)
        if self.legend:
            ncol = 1 if len(self.legend) < 3 and len(where) > 40 else 2
            self.fig.legend(handles=self.legend, loc="outside lower center", ncol=ncol,
                            frameon=False, fontsize=9)  # fmt: skip
        n = self.n
        counts = f"{len(self.rows)} of {total} runs" if len(self.rows) < total else f"{total} runs"
        counts += f": {n['completed']} completed, {n['diverged']} diverged"
        counts += f", {n['invalid']} could not start" if n["invalid"] else ""
        ax.set_title(f"{self.plan.recipe.name}: {shown}\n{counts}", fontsize=10)
        self.fig.savefig(path)
        return path


def plot_sweep(rows: list[dict], plan: SweepPlan, path: Path | str) -> Path:
    """Draw the sweep's metric as a PNG at ``path``.

    * One parameter: the metric over it, diverged points as red bands.
    * A grid of two or more: a heat-map over the first two, each cell the
      minimum of the metric over the other parameters' completed runs;
      cells where no run completed are grey and hatched (diverged) or
      dotted (could not start).  A ``range`` axis is to scale (log for
      ``scale: log``); a ``values`` axis has evenly spaced cells labelled
      with the values.
    * A random sweep of two or more: a scatter of every run over the first two.

    A star marks the minimum; the title says what is shown and how many
    runs completed and diverged.  The colour (or y) scale is logarithmic for
    ``colour_scale: log``, and for ``auto`` when a deflection or error
    metric spans more than 30x.
    """
    f = _SweepFigure(rows, plan)
    params = plan.parameters
    heat = len(params) > 1 and plan.sweep["mode"] == "grid"
    axes = [_Axis.of(plan, k, heat and "values" in plan.sweep["parameters"][k]) for k in params[:2]]
    axes[0].dress(f.ax, "x")
    if len(params) == 1:
        shown = f.line(axes[0])
    else:
        axes[1].dress(f.ax, "y")
        draw = f.heatmap if heat else f.scatter
        shown = draw(axes[0], axes[1], params[2:])
    return f.finish(shown, Path(path))


# -------------------------------------------------------------- command line
def add_subcommand(subparsers) -> argparse.ArgumentParser:
    """Add ``sweep RECIPE [--out DIR] [--workers N] [--backend local|ray] ...``."""
    p = subparsers.add_parser(
        "sweep",
        help="run a recipe's parameter sweep in parallel; writes results.csv and sweep.png",
        description="Run the points of a recipe's sweep section that the folder does not "
        "hold yet, then write results.csv, results.parquet and sweep.png.",
    )
    p.add_argument("recipe", type=Path, help="YAML recipe with a sweep section")
    p.add_argument(
        "--out", type=Path, default=None, help="sweep folder (default: runs/sweep-<recipe name>)"
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="runs at a time: local processes (default: all cores) or Ray tasks",
    )
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local processes, or Ray (pip install 'trep-pin[ray]')",
    )
    p.add_argument(
        "--ray-address",
        default=None,
        help="Ray cluster address, e.g. auto or ray://head:10001 (default: start a local Ray)",
    )
    p.add_argument(
        "--restart",
        action="store_true",
        help="discard the folder's earlier results and run every point again",
    )
    p.set_defaults(func=cmd_sweep)
    return p


def cmd_sweep(args) -> int:
    """``trep-pin sweep``: 0 when every point ran, 1 if some worker failed, 130 after Ctrl-C."""
    recipe = load_recipe(args.recipe)
    plan = plan_sweep(recipe)
    folder = args.out if args.out is not None else Path("runs") / f"sweep-{recipe.name}"
    total = len(plan.points)
    print(f"sweep {recipe.name}: {total} points over {' x '.join(plan.parameters)}")
    out = run_sweep(plan, folder, args.backend, args.workers, args.ray_address, args.restart)
    if out.note:
        print(f"  {out.note}")
    now = f"{out.ran} run on the {out.backend}" if out.ran or out.crashed else "nothing left to run"
    print(f"  {out.resumed} found finished in {folder}/results.jsonl; {now}")
    if out.ran:
        print(
            f"  wall time {out.wall_time_s:.1f} s; the runs took {out.busy_time_s:.1f} s and "
            f"{out.cpu_time_s:.1f} s of CPU in all ({out.busy_time_s / out.wall_time_s:.2f} "
            "at a time on average)"
        )
    n = {s: sum(1 for r in out.rows if r["status"] == s) for s in FINISHED}
    bad = f", {n['invalid']} could not start" if n["invalid"] else ""
    print(f"  {n['completed']} completed, {n['diverged']} diverged{bad}")
    ok = [r for r in out.rows if r["status"] == "completed" and r.get(plan.metric) is not None]
    if ok:
        best = min(ok, key=lambda r: r[plan.metric])
        where = ", ".join(f"{k} = {_fmt(v)}" for k, v in best["parameters"].items())
        print(f"  lowest {plan.metric}: {best[plan.metric]:.4g} at {where}")
    print(f"  files in {folder}/: {', '.join(p.name for p in out.files)}")
    for pid, err in out.crashed[:3]:
        print(f"trep-pin: point {pid} failed: {err}", file=sys.stderr)
    if out.interrupted:
        again = f"trep-pin sweep {args.recipe}" + (f" --out {args.out}" if args.out else "")
        print(
            f"trep-pin: interrupted with {total - len(out.rows)} of {total} points left; "
            f"the finished ones are kept in {folder}/results.jsonl. Resume with: {again}",
            file=sys.stderr,
        )
        return 130
    if out.crashed:
        print(
            f"trep-pin: {len(out.crashed)} point(s) failed and were not saved; "
            "a rerun retries them",
            file=sys.stderr,
        )
        return 1
    return 0
