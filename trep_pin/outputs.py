"""Files of a run: ``timeseries.csv``, ``summary.json`` and the run folder."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from .convergence import convergence_state
from .csvtext import format_table
from .folders import RUN_MARKER, OutputFolder
from .trajectory import Trajectory
from .validity import status_label

MARKER = RUN_MARKER
RUN_FILES = ("timeseries.csv", "summary.json", "recording.rrd", "recipe.yaml")


def run_folder(path: Path) -> OutputFolder:
    """The run folder ``path``, to be written whole (marker ``.trep-pin-run``).

    See :class:`~trep_pin.folders.OutputFolder`: locked while written, the
    files go to ``<name>.incomplete`` and replace an earlier run in one
    rename; a non-empty folder no run wrote is refused.
    """
    return OutputFolder(path, MARKER, files=RUN_FILES)


def csv_columns(tr: Trajectory) -> list[tuple[str, np.ndarray]]:
    """(name, column) pairs of ``timeseries.csv``, in order."""
    r = tr.robot
    cols = [("t", tr.t)]
    cols += [(f"xi_{b}", tr.xi[:, i]) for i, b in enumerate(r.base_joints)]
    cols += [(f"xi_rate_{b}", tr.xi_rate[:, i]) for i, b in enumerate(r.base_joints)]
    cols += [(f"xi_eq_{b}", tr.xi_eq[:, i]) for i, b in enumerate(r.base_joints)]
    cols += [(f"q_{j}", tr.q[:, i]) for i, j in enumerate(r.arm_joints)]
    cols += [(f"dq_{j}", tr.dq[:, i]) for i, j in enumerate(r.arm_joints)]
    cols += [(f"dq_cmd_{j}", tr.dq_cmd[:, i]) for i, j in enumerate(r.arm_joints)]
    cols += [(f"dq_res_{j}", tr.dq_res[:, i]) for i, j in enumerate(r.arm_joints)]
    cols += [(f"tau_{j}", tr.tau[:, i]) for i, j in enumerate(r.arm_joints)]
    cols += [(f"p_{a}", tr.p[:, i]) for i, a in enumerate(r.task.axes)]
    cols += [(f"pd_{a}", tr.pd[:, i]) for i, a in enumerate(r.task.axes)]
    cols += [("e_track", tr.e_track), ("det_JJt", tr.det_JJt), ("det_Jvs", tr.det_Jvs)]
    cols += [("as_measure", tr.as_measure)]
    cols += [(f"diag_{k}", v) for k, v in tr.diagnostics.items()]
    return cols


def csv_header(names: list[str]) -> str:
    """A CSV header line (no line end), names quoted where they hold a comma, quote or line end.

    Joint names come from the URDF and diagnostics from resolvers: any text,
    written so that every CSV reader (the ``csv`` module, pandas) finds the
    names and the columns they head.
    """
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerow(names)
    return out.getvalue()[:-1]


def write_csv(path: Path, tr: Trajectory) -> None:
    """One row per control step, SI units and radians, ``%.9g``; nan written as empty
    (:func:`~trep_pin.csvtext.format_table`)."""
    cols = csv_columns(tr)
    header = csv_header([name for name, _ in cols])
    path.write_text(header + "\n")
    if tr.count == 0:
        return
    table = np.column_stack([np.asarray(c, dtype=float) for _, c in cols])
    with path.open("ab") as f:
        f.write(format_table(table))


def json_safe(obj):
    """A value JSON can hold: non-finite floats -> None, numpy scalars and arrays -> Python
    numbers and lists, tuples and sets -> lists, keys -> strings, through dicts and lists;
    anything else (a value of a resolver of one's own: its ``resolved()``, its parameters)
    -> its ``repr``, so that a record is never lost to it."""
    if isinstance(obj, (np.ndarray, np.generic)):  # np.float64 is a float: first
        return json_safe(obj.tolist())
    if obj is None or isinstance(obj, (str, bool, int)):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k if isinstance(k, str) else str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [json_safe(v) for v in obj]
    return repr(obj)


def csv_cell(value) -> str:
    """A value as a CSV cell: :func:`json_safe`, then None (and nan) empty, ``true`` or
    ``false``, floats written exactly (``repr``)."""
    value = json_safe(value)
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def write_summary(path: Path, summary: dict) -> None:
    """JSON, with non-finite numbers written as null."""
    path.write_text(json.dumps(json_safe(summary), indent=2) + "\n")


def _figure(v, scale: float = 1.0, unit: str | None = None) -> str:
    """``v`` times ``scale`` in three digits, followed by ``unit`` if given; ``-`` without a
    value (a run that stopped before its first step has none)."""
    if v is None or not math.isfinite(v):
        return "-"
    return f"{v * scale:.3g}" + (f" {unit}" if unit else "")


def _mm(v, unit: str | None = None) -> str:
    """``v`` times 1e3 (:func:`_figure`): m as mm, rad as mrad."""
    return _figure(v, 1e3, unit)


def milli(unit: str) -> str:
    """The unit a deflection in ``unit`` (``m``, ``rad`` or ``m, rad``) is shown in, times 1e3."""
    return {"m": "mm", "rad": "mrad"}.get(unit, "mm, mrad")


def warning_lines(summaries: list[dict], label: str = "recipe") -> list[str]:
    """One Markdown list item per warning of each run (``- **name**: code: message``)."""
    return [
        f"- **{s[label]}**: `{w['code']}`: {w['message']}"
        for s in summaries
        for w in s.get("warnings") or ()
    ]


def _deflection_unit(summaries: list[dict]) -> str | None:
    """The deflection unit every summary shares (:func:`milli`), or None where they differ."""
    kinds = {s.get("deflection_unit", "m") for s in summaries}
    return milli(next(iter(kinds))) if len(kinds) == 1 else None


def figures_table(summaries: list[dict], label: str = "run") -> str:
    """A narrow Markdown table for the viewer's comparison tab: each run's deflection and
    tracking error, then one line per run with its status and the codes of its warnings
    (and why and when it stopped, for a run that stopped early).

    Its columns are those :func:`summary_table` has too; it leaves out the
    recipe, the resolver (the run's ``label`` names it), the singularity and
    command columns, so that it fits a panel a third of a screen wide.
    """
    shared = _deflection_unit(summaries)
    unit = f" [{shared}]" if shared else ""
    lines = [
        f"| {label} | max \\|Δξ\\|{unit} | rms Δξ, last 2 s{unit} | max e [mm] | rms e [mm] |",
        "|---|---|---|---|---|",
    ]
    for s in summaries:
        own = None if shared else milli(s.get("deflection_unit", "m"))
        cells = (_mm(s["max_abs_xi"], own), _mm(s["rms_xi_last_2s"], own),
                 _mm(s["max_e_track"]), _mm(s["rms_e_track"]))  # fmt: skip
        lines.append(f"| {_cell(s[label])} | " + " | ".join(cells) + " |")
    lines.append("")
    lines += [f"- **{s[label]}**: {_status_line(s)}" for s in summaries]
    lines += unchecked_footnote(summaries)
    return "\n".join(lines)


def unchecked_footnote(summaries: list[dict]) -> list[str]:
    """The Markdown lines under a list of runs none of which was checked for convergence
    (none where some were: each one's line says how it came out)."""
    if any(s.get("convergence") is not None for s in summaries):
        return []
    return ["", "Convergence not checked (`--check-convergence`)."]


def figure_label(label: str, summary: dict) -> str:
    """A run's label in a figure's legend: ``label``, and under it, for a run that completed
    with warnings, ``(not clean: <codes>)`` (a run that stopped early the figure marks
    itself)."""
    codes = dict.fromkeys(w["code"] for w in summary.get("warnings") or ())
    if summary["status"] != "completed" or not codes:
        return label
    return f"{label}\n(not clean: {', '.join(codes)})"


def recording_label(label: str, summary: dict) -> str:
    """A run's label in a comparison recording's 3D view and plots, on one line: ``label``,
    with ``(diverged at 6.08 s)``, ``(failed before its first step)``, ... for a run that
    stopped early, ``(not clean)`` for one that completed with warnings (their codes are
    in the comparison tab: with them, the labels of the 3D view ran into each other).  The
    viewer showed a failed run's frozen robot and a diverged run's peak under its bare
    name."""
    if summary["status"] == "completed":
        return f"{label} (not clean)" if summary.get("warnings") else label
    if not summary.get("steps"):
        return f"{label} ({summary['status']} before its first step)"
    return f"{label} ({summary['status']} at {summary['t_end']:.3g} s)"


def convergence_note(summaries: list[dict]) -> str:
    """The line a figure of these runs carries on their convergence: ``convergence not
    checked (--check-convergence)``, ``convergence checked against a reference integration``
    (a run that did not converge has ``not_converged`` among its warnings), or for how many
    of the runs it was."""
    checked = sum((s.get("convergence") or {}).get("converged") is not None for s in summaries)
    if not checked:
        return "convergence not checked (--check-convergence)"
    if checked == len(summaries):
        return "convergence checked against a reference integration"
    return f"convergence checked for {checked} of {len(summaries)} runs"


def _status_line(s: dict) -> str:
    """The run's status and warning codes, and for a run that stopped early, why and when
    (the figures beside it are of the part it ran)."""
    text = status_label(s["status"], s.get("warnings"))
    if s["status"] != "completed" and s.get("reason"):
        text += f" — {s['reason']}"
    check = s.get("convergence")
    if check is not None and check["converged"] is not False:  # not converged: a warning
        text += f"; {convergence_state(check)}"
    return text


def _cell(text) -> str:
    """Text as one Markdown table cell: a ``|`` of a recipe's name would split it."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def _seconds(t: float) -> str:
    """A run's end [s]: two decimals, three digits below 0.1 s (a 0.02 s run read 0.00)."""
    return f"{t:.3g}" if 0.0 < abs(t) < 0.1 else f"{t:.2f}"


def summary_table(summaries: list[dict]) -> str:
    """Markdown table of run summaries (the one ``trep-pin run`` prints).

    The status column is the run's status, followed by the codes of its
    warnings in brackets (:func:`trep_pin.validity.status_label`): only a
    plain ``completed`` is a clean result.  The deflection columns are in
    mm for translational bases, mrad for rotational ones (``deflection_unit``
    of each summary, :func:`milli`), named in the header when every row has
    the same; rows of different units each carry their own in the cell.
    """
    shared = _deflection_unit(summaries)
    unit = f" [{shared}]" if shared else ""
    head = (
        f"| recipe | resolver | status | t_end [s] | max \\|Δξ\\|{unit} "
        f"| rms Δξ last 2 s{unit} "
        "| max e [mm] | rms e [mm] | AS sign changes | max \\|q̇_cmd\\| [rad/s] |"
    )
    lines = [head, "|" + "---|" * 10]
    for s in summaries:
        state = status_label(s["status"], s.get("warnings"))
        resolver = s["resolver"].split("(")[0]
        if s["resolver"].startswith("PinvSC("):
            resolver += f" {s['resolver'].split('mode=')[1].split(',')[0].strip(chr(39))}"
        own = None if shared else milli(s.get("deflection_unit", "m"))
        lines.append(
            f"| {_cell(s['recipe'])} | {_cell(resolver)} | {state} | {_seconds(s['t_end'])} "
            f"| {_mm(s['max_abs_xi'], own)} | {_mm(s['rms_xi_last_2s'], own)} "
            f"| {_mm(s['max_e_track'])} | {_mm(s['rms_e_track'])} "
            f"| {s['det_Jvs_sign_changes'] if s['det_Jvs_sign_changes'] is not None else '-'} "
            f"| {_figure(s['max_abs_dq_cmd'])} |"
        )
    return "\n".join(lines)
