"""The rows of B trajectories, written a step at a time for every member, and each member's
:class:`~trep_pin.trajectory.Trajectory` at the end.

Arrays are (rows, members, ...): a step's row of every member is one
contiguous write.  :func:`record_bytes` is what they take, for the batch's
memory check.
"""

from __future__ import annotations

import numpy as np

from ..robot import Robot
from ..trajectory import Trajectory

__all__ = ["BatchRecord", "StepDiagnostics", "record_bytes"]

#: The float series of a row, by the size of a row's entry ("k", "n", "m" or 1).
_SERIES = {
    "t": 1,
    "xi": "k",
    "xi_rate": "k",
    "xi_eq": "k",
    "q": "n",
    "dq": "n",
    "dq_cmd": "n",
    "dq_res": "n",
    "tau": "n",
    "p": "m",
    "pd": "m",
    "e": "m",
    "det_JJt": 1,
    "det_Jvs": 1,
    "as_measure": 1,
}
_FLAGS = ("torque_saturated", "in_contact", "limited")


def _width(robot: Robot, size) -> int:
    return {"k": robot.k, "n": robot.n, "m": robot.m}.get(size, 1)


def record_bytes(robot: Robot, members: int, rows: int, diagnostics: int = 2) -> int:
    """Bytes the record of ``members`` runs of ``rows`` rows takes (diagnostics included),
    and as much again for the trajectories made of it."""
    floats = sum(_width(robot, s) for s in _SERIES.values()) + diagnostics
    return 2 * members * rows * (8 * floats + len(_FLAGS) * robot.n)


class BatchRecord:
    """Every member's rows, in arrays over the batch."""

    def __init__(self, robot: Robot, members: int, rows: int):
        self.robot, self.rows, self.members = robot, rows, members
        for name, size in _SERIES.items():
            shape = (rows, members) if size == 1 else (rows, members, _width(robot, size))
            setattr(self, name, np.full(shape, np.nan))
        for name in _FLAGS:
            setattr(self, name, np.zeros((rows, members, robot.n), dtype=bool))
        self.diagnostics: dict[str, np.ndarray] = {}
        self.keys: list[dict[str, None]] = [{} for _ in range(members)]  # each member's, in order
        self.count = np.zeros(members, dtype=int)
        self._has: dict[str, np.ndarray] = {}
        #: each member's ``dq_peak`` rows (its periods of more than one sub-step), by row
        self.dq_peak: list[dict[int, np.ndarray]] = [{} for _ in range(members)]

    def peaks(self, i: int, members: np.ndarray, phys) -> None:
        """Row ``i``'s ``dq_peak`` of the ``members`` whose period had sub-steps (few rows
        in most runs: kept by row, not in an array over the batch)."""
        for b in members[phys.peaked[members]].tolist():
            self.dq_peak[b][i] = phys.dq_peak[b].copy()

    def column(self, name: str, members) -> np.ndarray:
        """The diagnostic ``name`` (rows, members), nan where not written; ``members``
        (indices) have it from now on."""
        col = self.diagnostics.get(name)
        if col is None:
            col = self.diagnostics[name] = np.full((self.rows, self.members), np.nan)
            self._has[name] = np.zeros(self.members, dtype=bool)
        has = self._has[name]
        members = np.asarray(members).reshape(-1)
        for b in members[~has[members]].tolist():
            self.keys[b].setdefault(name)
            has[b] = True
        return col

    def trajectory(self, b: int, robot: Robot) -> Trajectory:
        """Member ``b``'s rows as its own trajectory (copies; status set by the caller)."""
        c = int(self.count[b])
        series = {name: getattr(self, name)[:c, b].copy() for name in (*_SERIES, *_FLAGS)}
        diagnostics = {k: self.diagnostics[k][:c, b].copy() for k in self.keys[b]}
        peak = None
        if self.dq_peak[b]:  # as a run alone keeps it: rows from the first such period
            peak = np.zeros((c, robot.n))
            for i, row in self.dq_peak[b].items():
                if i < c:
                    peak[i] = row
        return Trajectory(robot, diagnostics=diagnostics, count=c, dq_peak=peak, **series)


class StepDiagnostics:
    """A step's diagnostics: by name, the rows that gave it and their values (written over
    the batch in one assignment each), and each group of rows with the order it gave its
    names in, so that a member's new columns are made in its resolver's order, as its run
    alone makes them (a batched form: one group; a member solved alone: its own)."""

    def __init__(self):
        self.values: dict[str, tuple[list, list]] = {}
        self.groups: list[tuple[list, tuple]] = []

    def add(self, rows: list, values: dict[str, list]) -> None:
        """The values of rows ``rows`` (a batched form's), by name."""
        self.groups.append((rows, tuple(values)))
        for name, vals in values.items():
            r, v = self.values.setdefault(name, ([], []))
            r.extend(rows)
            v.extend(vals)

    def add_one(self, j: int, values: dict) -> None:
        """The values of row ``j`` (a member solved alone), by name."""
        self.groups.append(([j], tuple(values)))
        for name, val in values.items():
            r, v = self.values.setdefault(name, ([], []))
            r.append(j)
            v.append(val)

    def write(self, rec: BatchRecord, i: int, act: np.ndarray, kept: np.ndarray) -> None:
        """Row ``i`` of the members ``act[kept]`` (those whose code raised: none of it)."""
        for rows, names in self.groups:
            if len(rows) == 1:  # one member: its new names only (a lookup, each step)
                if kept[rows[0]]:
                    b = int(act[rows[0]])
                    for name in names:
                        if name not in rec.keys[b]:
                            rec.column(name, [b])
                continue
            members = act[rows][kept[rows]]
            for name in names:
                rec.column(name, members)
        every = kept.all()
        for name, (rows, vals) in self.values.items():
            rows, vals = np.array(rows, dtype=int), np.array(vals, dtype=float)
            if not every:
                rows, vals = rows[kept[rows]], vals[kept[rows]]
            if rows.size:
                rec.diagnostics[name][i, act[rows]] = vals
