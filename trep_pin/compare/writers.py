"""The files of a comparison: ``compare.png``, ``comparison.md``, ``comparison.csv``
and ``comparison.rrd`` (see :mod:`trep_pin.compare`)."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

from ..convergence import convergence_state
from ..experiment import Experiment
from ..folders import OutputFolder, WriteError
from ..outputs import (
    convergence_note,
    csv_cell,
    figure_label,
    figures_table,
    recording_label,
    summary_table,
    unchecked_footnote,
    warning_lines,
)
from ..recipe import Recipe
from ..trajectory import Trajectory
from .labels import entity_keys

FILES = ("compare.png", "comparison.md", "comparison.csv", "comparison.rrd")


def write_files(
    folder: OutputFolder,
    rows: list[dict],
    done: list[tuple[str, Trajectory, Experiment]],
    recipes: list[Recipe],
    title: str,
    deflection_scale: float | None,
    not_run: Sequence[str] = (),
) -> list[Exception]:
    """``comparison.md``, ``comparison.csv``, ``compare.png`` and ``comparison.rrd``;
    ``not_run``: the labels of the runs a stop signal kept from starting (said in
    ``comparison.md`` and the recording's tab).  An error in drawing the figure or the
    recording (not in writing a file) leaves that file out, the others written: the
    errors are returned, to be raised once the folder is in place."""
    # matplotlib and rerun are imported only when needed
    from ..figures import plot_runs
    from ..recording import RecordedRun, write_comparison_recording

    markdown = comparison_table(rows)
    with folder.writing("comparison.md") as path:
        path.write_text(_markdown_file(title, rows, markdown, not_run))
    with folder.writing("comparison.csv") as path:
        write_csv(path, rows)
    labelled = [(figure_label(label, row), tr, exp) for (label, tr, exp), row in zip(done, rows)]
    keys = entity_keys([label for label, _, _ in done])
    recorded = [
        RecordedRun(recording_label(label, row), key, tr, exp, recipe.text)
        for (label, tr, exp), key, recipe, row in zip(done, keys, recipes, rows)
    ]
    errors = []
    try:
        with folder.writing("compare.png") as path:
            plot_runs(path, labelled, title, convergence_note(rows))
    except WriteError:
        raise
    except Exception as exc:  # noqa: BLE001 - the figure's own error: the tables are kept
        errors.append(exc)
    try:  # Rerun's file writer reports a failed write (a full disk) as a RuntimeError
        with folder.writing("comparison.rrd", (RuntimeError,), hold_log=True) as path:
            write_comparison_recording(
                path,
                recorded,
                figures_table(rows) + _not_run_note(not_run),
                name=folder.target.name,
                deflection_scale=deflection_scale,
            )
    except WriteError:
        raise
    except Exception as exc:  # noqa: BLE001 - the recording's own error: the rest is kept
        errors.append(exc)
    return errors


def comparison_table(rows: list[dict]) -> str:
    """The Markdown table of ``trep-pin run``, with a ``run`` column first when runs
    are not told apart by their recipe names."""
    table = summary_table(rows)
    if all(row["run"] == row["recipe"] for row in rows):
        return table
    lines = table.split("\n")
    out = ["| run " + lines[0], "|---" + lines[1]]
    out += [f"| {row['run']} " + line for row, line in zip(rows, lines[2:])]
    return "\n".join(out)


def _not_run_note(not_run: Sequence[str]) -> str:
    if not not_run:
        return ""
    return "\n\nNot run (the comparison was stopped before them): " + ", ".join(
        f"**{label}**" for label in not_run
    )


def _markdown_file(title: str, rows: list[dict], table: str, not_run: Sequence[str] = ()) -> str:
    heading = f"# Comparison: {title}" if title else f"# Comparison of {len(rows)} runs"
    lines = [heading, "", table, ""]
    if not_run:
        lines += [_not_run_note(not_run).strip(), ""]
    stopped = [row for row in rows if not row["completed"]]
    if stopped:
        lines += ["Runs that stopped early:", ""]
        lines += [f"- **{row['run']}**: {row['reason']}" for row in stopped]
        lines.append("")
    warned = warning_lines(rows, "run")
    if warned:
        lines += ["Warnings (these runs' figures are not a clean result):", "", *warned, ""]
    lines += ["Runs:", ""]
    lines += [
        f"- **{row['run']}**: recipe `{row['recipe_file']}`, resolver `{row['resolver']}`"
        + ("" if row.get("convergence") is None else f"; {convergence_state(row['convergence'])}")
        for row in rows
    ]
    lines += unchecked_footnote(rows)
    lines += ["", "![Comparison](compare.png)", ""]
    return "\n".join(lines)


def _csv_row(row: dict) -> dict:
    """A summary row flat for CSV: ``warnings`` as its codes joined by ``;``, ``converged``
    (true, false or empty: not checked) for the convergence check, no ``validity``, no
    ``error`` (its traceback is in the run's summary; ``reason`` says it in one line)."""
    flat = {k: v for k, v in row.items() if k not in ("validity", "convergence", "error")}
    flat["warnings"] = ";".join(w["code"] for w in row.get("warnings") or ())
    check = row.get("convergence")
    flat["converged"] = None if check is None else check["converged"]
    return flat


def write_csv(path: Path, rows: list[dict]) -> None:
    """One row per run; SI units; floats written exactly (``repr``), nan as empty;
    ``warnings`` the codes of the run's warnings, separated by ``;``.  The columns are every
    run's (recipes with metrics of their own): a run without one has an empty cell."""
    rows = [_csv_row(row) for row in rows]
    columns = list(dict.fromkeys(key for row in rows for key in row))
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([csv_cell(row.get(key)) for key in columns])
