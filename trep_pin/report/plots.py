"""The report's figures: Fig. 2 (singularity maps), Figs. 6 and 7, every resolver together."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..figures import plot_run, plot_runs
from ..outputs import convergence_note, figure_label
from ..singularities import plot_maps, singularity_map
from ..singularities import write_csv as write_singularity_csv
from .claims import RECIPES

if TYPE_CHECKING:
    from ..experiment import Experiment
    from ..folders import OutputFolder
    from ..job import JobResult

__all__ = ["write_fig2", "write_run_figures"]


def write_fig2(folder: OutputFolder, exp: Experiment) -> None:
    """Fig. 2: the maps at joint 1 = 0° and 45° (``fig2_singularities.png``), at its start
    value with the reference circle on top (``fig2_start.png``), and their table
    (``fig2_singularities.csv``)."""
    robot, q0 = exp.robot, exp.q0
    first = robot.arm_joints[0]
    maps = [
        singularity_map(robot, {first: math.radians(a)}) for a in (0.0, 45.0, math.degrees(q0[0]))
    ]
    path = exp.path
    reference = np.array([path.sample(t)[0] for t in np.linspace(0.0, path.duration, 400)])
    with folder.writing("fig2_singularities.png") as out:
        plot_maps(out, maps[:2], None, "Algorithmic singularities (Fig. 2)")
    with folder.writing("fig2_start.png") as out:
        plot_maps(out, maps[2:], reference, f"{first} at the start, with the circle")
    with folder.writing("fig2_singularities.csv") as out:
        write_singularity_csv(out, maps)


def write_run_figures(folder: OutputFolder, runs: dict[str, JobResult]) -> None:
    """Fig. 6 (Exp. 1), Fig. 7 (Exp. 2) and every run of the report in one figure, each
    saying which runs are not clean results and whether their convergence was checked."""
    for key, name in (("exp1", "fig6_pinv.png"), ("exp2", "fig7_pinv_sc.png")):
        run = runs[key]
        codes = [w["code"] for w in run.summary.get("warnings") or ()]
        note = convergence_note([run.summary])
        with folder.writing(name) as out:
            plot_run(out, RECIPES[key], run.trajectory, run.experiment, codes, note)
    with folder.writing("all_resolvers.png") as out:
        plot_runs(
            out,
            [
                (figure_label(RECIPES[r], runs[r].summary), runs[r].trajectory, runs[r].experiment)
                for r in RECIPES
            ],
            "TREP-R circle, every resolver",
            convergence_note([runs[r].summary for r in RECIPES]),
        )
