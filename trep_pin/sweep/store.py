"""The sweep folder: ``sweep.json``, ``results.jsonl`` and the tables of the rows.

``sweep.json`` holds the sweep's definition (hashes, see
:class:`~trep_pin.sweep.SweepPlan`); ``results.jsonl`` one row per finished
point, appended as it arrives, so that a rerun resumes; at the end the rows
go to ``results.csv`` (and ``results.parquet`` when pyarrow imports).

The folder is locked while a sweep writes it (:meth:`SweepStore.locked`,
:class:`~trep_pin.folders.FolderLock`); ``sweep.json`` and the tables are
replaced atomically (:func:`~trep_pin.folders.atomic_file`), so a kill
leaves the old file or the new one.  A ``sweep.json`` that is unreadable
anyway (or missing beside a ``results.jsonl``) is rebuilt from the plan,
keeping the rows of ``results.jsonl`` that are points of it.
"""

from __future__ import annotations

import csv
import datetime
import json
import os
import sys
from pathlib import Path

from ..exceptions import TrepPinError
from ..folders import (
    FolderLock,
    WriteError,
    atomic_file,
    check_target,
    is_temporary,
    write_text_atomic,
)
from ..outputs import json_safe
from ..recipe import summary_metrics
from .plan import SweepPlan, is_number, value_key

#: Files of a sweep folder (``--restart`` removes these, nothing else).
SWEEP_FILES = ("sweep.json", "results.jsonl", "results.csv", "results.parquet", "sweep.png")
#: Row statuses that count as finished (``failed``: its code raised at a step;
#: ``invalid``: the point cannot start).
FINISHED = ("completed", "diverged", "failed", "invalid")
_ROW_STATUS = ("status", "completed", "diverged", "reason", "warnings")
_ROW_TIMES = ("sim_wall_time_s", "wall_time_s", "cpu_time_s", "worker", "finished")


def is_warned(row: dict, exclude: frozenset[str]) -> bool:
    """A completed row with a warning among ``exclude`` (not a clean result)."""
    return row["status"] == "completed" and bool(set(row.get("warnings") or ()) & exclude)


def status_counts(rows: list[dict], exclude: frozenset[str] = frozenset()) -> dict[str, int]:
    """How many rows have each finished status; ``warned``: the completed ones with a
    warning among ``exclude``, ``with_warnings``: with any warning (both counted in
    ``completed`` too)."""
    counts = {s: sum(1 for r in rows if r["status"] == s) for s in FINISHED}
    counts["warned"] = sum(1 for r in rows if is_warned(r, exclude))
    counts["with_warnings"] = sum(
        1 for r in rows if r["status"] == "completed" and (r.get("warnings") or ())
    )
    return counts


def warned_text(n: dict[str, int]) -> str:
    """`` (24 with warnings, not clean results: 19 of them shown by exclude_warnings)`` for
    the counts of :func:`status_counts`, ``""`` without any."""
    if not n["with_warnings"]:
        return ""
    shown = n["with_warnings"] - n["warned"]
    let = f": {shown} of them shown by sweep.exclude_warnings" if shown else ""
    return f" ({n['with_warnings']} with warnings, not clean results{let})"


def clean_rows(rows: list[dict], metric: str, exclude: frozenset[str] = frozenset()) -> list[dict]:
    """The completed rows that have ``metric`` and no warning among ``exclude``."""
    return [
        r
        for r in rows
        if r["status"] == "completed" and r.get(metric) is not None and not is_warned(r, exclude)
    ]


def not_clean(row: dict) -> str:
    """``" (not clean: <codes>)"`` for a row with warnings that a sweep's
    ``exclude_warnings`` let through (its minimum is shown with them), else ``""``."""
    codes = row.get("warnings") or []
    return f" (not clean: {', '.join(codes)})" if codes else ""


def lowest_row(rows: list[dict], metric: str, exclude: frozenset[str] = frozenset()) -> dict | None:
    """The clean completed row (no warning among ``exclude``) with the lowest ``metric``."""
    ok = clean_rows(rows, metric, exclude)
    return min(ok, key=lambda r: r[metric]) if ok else None


def idle_parameters(rows: list[dict], plan: SweepPlan) -> list[str]:
    """The swept keys that changed no run: every two points that differ in that key alone
    (and ran: completed or diverged) have the same status and figures.  A resolver, or a
    resolver's mode, that does not use a parameter (``pinv_sc``'s ``b_b`` in mode
    ``damped``) makes such a key, whose flat figure would read as 'no effect'."""
    from ..metrics import Summary

    ran = [r for r in rows if r.get("status") in ("completed", "diverged")]
    figures = ("status", *Summary.names())
    idle = []
    for key in plan.parameters:
        groups: dict[str, dict[str, str]] = {}  # the other keys' values -> {value: outcome}
        for r in ran:
            p = r["parameters"]
            others = value_key({k: v for k, v in p.items() if k != key})
            outcome = value_key([json_safe(r.get(f)) for f in figures])
            groups.setdefault(others, {})[value_key(p.get(key))] = outcome
        compared = [g for g in groups.values() if len(g) > 1]
        if compared and all(len(set(g.values())) == 1 for g in compared):
            idle.append(key)
    return idle


class SweepStore:
    """A sweep folder: ``sweep.json`` (the definition) and ``results.jsonl`` (the rows)."""

    def __init__(self, folder: Path | str):
        self.folder = Path(folder)
        self.meta = self.folder / "sweep.json"
        self.results = self.folder / "results.jsonl"
        self._fh = None

    def locked(self) -> FolderLock:
        """The folder's lock, to hold while the sweep runs (a context manager).

        Raises:
            FolderInUse: Another sweep is writing the folder.
        """
        target = check_target(os.path.realpath(self.folder))  # one lock, however it is named
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise WriteError(self.folder.parent, exc.strerror or str(exc)) from exc
        return FolderLock(target, "trep-pin sweep", self.folder)

    def _read_meta(self) -> dict | None:
        """``sweep.json``, or None where it is unreadable (cut short, not JSON)."""
        try:
            meta = json.loads(self.meta.read_text())
        except (OSError, ValueError):
            return None
        if not isinstance(meta, dict) or not isinstance(meta.get("definition"), dict):
            return None
        return meta

    def prepare(self, plan: SweepPlan, restart: bool = False) -> tuple[dict[str, dict], str]:
        """Check the folder against the plan; return its finished rows and a note.

        Raises:
            TrepPinError: The folder holds another sweep's results (and not
                ``restart``), or files no sweep wrote.
            WriteError: ``sweep.json`` cannot be written.
        """
        ours = self._check_folder()
        created, note = self._against_earlier(plan, restart) if ours else (None, "")
        self._clear_leftovers()
        self._write_meta(plan, created)
        return self.finished(plan), note

    def _check_folder(self) -> bool:
        """Raise unless the folder is absent, empty or a sweep's; True if it is a sweep's."""
        f = self.folder
        if f.exists() and not f.is_dir():
            raise WriteError(f, "it exists and is not a folder", "nothing was written")
        ours = self.meta.exists() or self.results.exists()
        if f.is_dir() and not ours and any(not is_temporary(p.name) for p in f.iterdir()):
            raise TrepPinError(
                f"{f}: folder is not empty and has no sweep.json (not a sweep folder); "
                "choose another one with --out"
            )
        return ours

    def _against_earlier(self, plan: SweepPlan, restart: bool) -> tuple[str | None, str]:
        """The earlier sweep in the folder: discarded (``restart``), its unreadable
        ``sweep.json`` noted, or its definition checked against the plan's.

        Returns:
            ``(created, note)``: when the earlier sweep was created (None if it is not
            kept or not known) and what was done.
        """
        f, note, created = self.folder, "", None
        old = self._read_meta() if self.meta.exists() else None
        if restart:
            n = self._count_lines()
            for name in SWEEP_FILES:
                (f / name).unlink(missing_ok=True)
            note = f"--restart: discarded {n} earlier result(s) in {f}/"
        elif old is None:
            kept = len(self.finished(plan))
            what = "unreadable" if self.meta.exists() else "missing"
            note = (
                f"{self.meta} was {what} (cut short by a kill?): rebuilt it from this sweep, "
                f"keeping the {kept} row(s) of results.jsonl that are points of it; rerun with "
                "--restart if the recipe changed since they ran"
            )
        else:
            created = old.get("created")
            what = {
                "recipe": "the recipe",
                "sweep": "the sweep section",
                "files": "a file the recipe names",
            }
            changed = [
                what.get(k, k) for k, v in plan.definition.items() if old["definition"].get(k) != v
            ]
            if changed:
                raise TrepPinError(
                    f"{f}: holds the results of a different sweep ({', '.join(changed)} "
                    "changed since); rerun with --restart to discard them, or choose "
                    "another folder with --out"
                )
        return created, note

    def _clear_leftovers(self) -> None:
        """Create the folder, and remove the files a kill left half written."""
        f = self.folder
        try:
            f.mkdir(parents=True, exist_ok=True)
            for p in f.iterdir():  # files a kill left half written
                if is_temporary(p.name) and p.is_file():
                    p.unlink()
        except OSError as exc:
            raise WriteError(f, exc.strerror or str(exc), "nothing was written") from exc

    def _write_meta(self, plan: SweepPlan, created: str | None) -> None:
        """``sweep.json``: the plan's definition, and when the sweep was first created."""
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
        write_text_atomic(self.meta, json.dumps(meta, indent=2) + "\n")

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
        """Add one row and flush it: a kill loses no finished point.

        Raises:
            WriteError: The row cannot be written (disk full, ...); the rows
                before it are kept.
        """
        try:
            self._append(row)
        except OSError as exc:
            raise WriteError(
                self.results, exc.strerror or str(exc), "the rows before this one are kept"
            ) from exc

    def _append(self, row: dict) -> None:
        if self._fh is None:
            torn = False
            if self.results.exists() and self.results.stat().st_size:
                with self.results.open("rb") as fh:
                    fh.seek(-1, os.SEEK_END)
                    torn = fh.read(1) != b"\n"
            self._fh = self.results.open("a")
            if torn:  # end the line a kill cut short, so that it stays alone
                self._fh.write("\n")
        self._fh.write(json.dumps({k: json_safe(v) for k, v in row.items()}) + "\n")
        self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            fh, self._fh = self._fh, None
            try:
                fh.close()
            except OSError as exc:  # the last buffered bytes: a full disk
                raise WriteError(self.results, exc.strerror or str(exc)) from exc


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
        if isinstance(f.get("warnings"), list):  # the codes, one cell
            f["warnings"] = ";".join(f["warnings"])
        flat.append(f)
    for key in plan.parameters:  # one type per column: ints become floats beside floats
        vals = [f[key] for f in flat]
        if all(is_number(v) for v in vals) and any(isinstance(v, float) for v in vals):
            for f in flat:
                f[key] = float(f[key])
        elif any(isinstance(v, (dict, list)) for v in vals):  # JSON text, as results.jsonl
            for f in flat:  # holds it (a dict was Python's repr in the CSV, a null-filled
                v = f[key]  # struct in the Parquet)
                f[key] = v if v is None or isinstance(v, str) else json.dumps(v)
    return flat


def write_tables(rows: list[dict], plan: SweepPlan, folder: Path) -> list[Path]:
    """``results.csv`` (None as empty) and, when pyarrow imports, ``results.parquet``.

    Each replaces the earlier one atomically (:func:`~trep_pin.folders.atomic_file`).

    Raises:
        WriteError: A table cannot be written (the earlier one is kept).
    """
    cols = table_columns(rows, plan)
    flat = _flat_rows(rows, plan, cols)
    path = folder / "results.csv"
    with atomic_file(path) as tmp, tmp.open("w", newline="") as fh:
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
        with atomic_file(folder / "results.parquet") as tmp:
            pq.write_table(pa.Table.from_pylist(_one_type_per_column(flat, plan)), tmp)
        written.append(folder / "results.parquet")
    except (pa.ArrowException, TypeError, ValueError) as exc:
        # an earlier one would stand beside this results.csv with other rows
        (folder / "results.parquet").unlink(missing_ok=True)
        print(f"trep-pin: results.parquet not written: {exc}", file=sys.stderr)
    return written


def _one_type_per_column(flat: list[dict], plan: SweepPlan) -> list[dict]:
    """The rows with a parameter column of values of several types (``substeps: [auto,
    3]``, a list beside a number) as text, the CSV's cells: Parquet takes one type a column."""
    out = [dict(f) for f in flat]
    for key in plan.parameters:
        kinds = {type(f[key]) for f in flat if f[key] is not None}
        if len(kinds) > 1:
            for f in out:
                v = f[key]
                f[key] = v if v is None or isinstance(v, str) else value_key(v)
    return out
