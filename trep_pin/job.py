"""One recipe -> one run folder: build, simulate, write the outputs.

Whatever happens in the loop (completion, divergence, Ctrl-C, an error in a
resolver), the three files are written with what was recorded, and
``summary.json`` says how the run ended; an error is raised again after.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .metrics import summarize
from .outputs import prepare_run_dir, write_csv, write_summary
from .recipe import Recipe, build_experiment
from .run import Experiment, Trajectory, simulate
from .validity import assess, criteria_dict


@dataclass(frozen=True)
class JobResult:
    """Where a run's files went and how it ended."""

    out_dir: Path
    summary: dict
    trajectory: Trajectory
    experiment: Experiment
    replaced: bool


def run_recipe(
    recipe: Recipe,
    out_root: Path | str = "runs",
    progress: Callable[[int, int], None] | None = None,
    recording: bool | None = None,
    deflection_scale: float | None = None,
) -> JobResult:
    """Run a validated recipe and write ``<out_root>/<name>/``.

    Args:
        recipe: The recipe.
        out_root: Parent folder of the run folder.
        progress: Called as ``progress(step, steps)`` during the run.
        recording: Write ``recording.rrd``; default from the recipe's
            ``output.recording``.
        deflection_scale: Factor on the base deflection in the recording's 3D
            view (default: automatic, see :func:`trep_pin.recording.write_recording`).
    """
    t_start = time.perf_counter()
    exp = build_experiment(recipe)
    out_dir = Path(out_root) / recipe.name
    replaced = prepare_run_dir(out_dir)
    (out_dir / "recipe.yaml").write_text(recipe.text)
    try:
        tr = simulate(exp, progress=progress)
    except Exception as exc:
        tr = getattr(exc, "trajectory", None)
        if tr is None:
            raise
        _write(recipe, exp, tr, out_dir, recording, t_start, deflection_scale)
        if hasattr(exc, "add_note"):  # Python >= 3.11
            exc.add_note(f"trep-pin: what the run recorded is in {out_dir}/")
        raise
    summary = _write(recipe, exp, tr, out_dir, recording, t_start, deflection_scale)
    return JobResult(out_dir, summary, tr, exp, replaced)


def run_summary(recipe: Recipe, exp: Experiment, tr: Trajectory) -> dict:
    """What ``summary.json`` says of a run: recipe, resolver, how it ended, its warnings
    (:func:`trep_pin.validity.assess` with the experiment's thresholds), metrics."""
    return {
        "recipe": recipe.name,
        "recipe_file": recipe.source,
        "resolver": repr(exp.resolver),
        "status": tr.status,
        "warnings": [w.to_dict() for w in assess(tr, exp.validity)],
        "validity": criteria_dict(exp.validity),
        "completed": tr.completed,
        "diverged": tr.diverged,
        "interrupted": tr.interrupted,
        "failed": tr.failed,
        "reason": tr.reason or "completed",
        **summarize(tr),
        "sim_wall_time_s": tr.wall_time_s,
        "deflection_unit": exp.robot.deflection_unit,
    }


def _write(
    recipe: Recipe,
    exp: Experiment,
    tr: Trajectory,
    out_dir: Path,
    recording,
    t_start,
    deflection_scale=None,
):
    """The three files of a run, whatever way it ended; returns the summary."""
    summary = run_summary(recipe, exp, tr)
    out = recipe.data["output"]
    if out["csv"]:
        write_csv(out_dir / "timeseries.csv", tr)
    if out["recording"] if recording is None else recording:
        from .recording import write_recording

        write_recording(
            out_dir / "recording.rrd",
            tr,
            exp,
            recipe.text,
            deflection_scale=deflection_scale,
            warnings=summary["warnings"],
        )
    summary["wall_time_s"] = time.perf_counter() - t_start
    summary["realtime_factor"] = (
        summary["t_end"] / summary["wall_time_s"] if summary["wall_time_s"] else None
    )
    write_summary(out_dir / "summary.json", summary)
    return summary
