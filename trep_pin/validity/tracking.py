"""The warning ``tracking_lost``: the tip's error beyond its threshold for too long."""

from __future__ import annotations

import math

import numpy as np

from .criteria import RunWarning, ValidityCriteria


def _longest_run(mask: np.ndarray) -> tuple[int, int]:
    """Length and start index of the longest run of True in ``mask`` (0, -1 if none)."""
    if not mask.any():
        return 0, -1
    m = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(m))
    starts, ends = edges[::2], edges[1::2]
    k = int(np.argmax(ends - starts))
    return int(ends[k] - starts[k]), int(starts[k])


def _bridged(mask: np.ndarray, gap: int) -> np.ndarray:
    """``mask`` with its runs of False shorter than ``gap`` between two True filled in."""
    if not mask.any():
        return mask
    out = mask.copy()
    m = np.concatenate(([True], mask, [True])).astype(np.int8)
    edges = np.flatnonzero(np.diff(m))  # starts and ends of the False runs
    first, last = np.flatnonzero(mask)[[0, -1]]
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a < gap and a > first and b <= last:
            out[a:b] = True
    return out


def tracking_lost(tr, c: ValidityCriteria, dt: float) -> list[RunWarning]:
    """``tracking_lost`` for the position and the orientation error.

    The error is beyond its threshold over a stretch longer than
    ``tracking_time`` in which it never stays below it for
    ``tracking_time`` or more: an error that oscillates through the
    threshold (a vibrating tip) counts as lost, a single short spike does not.
    A completed run that ends beyond it has lost its path however short the
    last stretch (a stretch the end cuts off could never grow long enough).
    """
    out = []
    need = int(math.floor(c.tracking_time / dt + 1e-9)) + 1  # rows spanning > tracking_time
    checks = [("position", tr.e_track, c.tracking_error, "m", 1e3, "mm")]
    if tr.robot.task.orientation_axes:
        checks.append(("orientation", tr.e_rot, c.orientation_error, "rad", 1.0, "rad"))
    for what, err, threshold, unit, scale, shown in checks:
        with np.errstate(invalid="ignore"):
            over = ~(err <= threshold)  # nan counts as lost
        length, start = _longest_run(_bridged(over, need))
        end = ""
        if length < need:
            if not (tr.completed and over.size and over[-1]):
                continue
            start = int(np.flatnonzero(~over)[-1]) + 1 if not over.all() else 0
            length, end = over.size - start, " to the end of the run"
        t0 = float(tr.t[start])
        out.append(
            RunWarning(
                "tracking_lost",
                f"{what} error above {threshold * scale:g} {shown} for {length * dt:.3g} s "
                f"from t = {t0:.3f} s{end} (up to {float(np.nanmax(err)) * scale:.3g} {shown})",
                {
                    "error": what,
                    "threshold": threshold,
                    "unit": unit,
                    "longest_s": length * dt,
                    "from_t": t0,
                    "max_error": float(np.nanmax(err)),
                },
            )
        )
    return out
