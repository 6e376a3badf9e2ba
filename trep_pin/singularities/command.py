"""What both forms of ``trep-pin singularities`` share: the joint path and where it comes
from, the sampled reference, the output folder."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported when the command runs: --help stays quick
    import numpy as np

    from ..folders import OutputFolder
    from ..rollout import RolloutResult

#: Where the joint path comes from when no run folder is given.
JOINT_PATHS = ("simulation", "rollout")
#: Nodes along each side of a spatial task's plane map unless ``--resolution`` says.
PLANE_RESOLUTION = 101
#: Side of a plane map over the path's larger extent in the plane unless ``--extent`` says.
PLANE_EXTENT = 1.5


def reference_samples(exp) -> np.ndarray:
    """The reference path's task coordinates from 0 to its duration, (N, m): at least 201
    samples, 100 per second."""
    import numpy as np

    duration = float(exp.path.duration)
    times = np.linspace(0.0, duration, max(201, int(math.ceil(duration * 100.0)) + 1))
    return np.array([exp.path.sample(float(t))[0] for t in times])


def joint_path(exp, run: Path | None = None, kind: str = "simulation") -> tuple[RolloutResult, str]:
    """The joint path of a recipe's experiment and the singularity measures along it.

    Args:
        exp: The experiment.
        run: A run folder: its ``timeseries.csv`` gives the path.
        kind: Without ``run``: ``"simulation"`` (:func:`~trep_pin.run.simulate`,
            the run ``trep-pin run`` makes) or ``"rollout"``
            (:func:`~trep_pin.rollout.rollout`).

    Returns:
        The path (measures at the base's equilibrium, :func:`~trep_pin.rollout.path_measures`)
        and one line saying where it came from.

    Raises:
        Stop: The simulation was interrupted (Ctrl-C, SIGTERM).
    """
    from ..rollout import path_measures, read_run_path, rollout
    from ..run import simulate
    from ..signals import Stop, interrupted_by
    from .map import SingularityMapError

    robot = exp.robot
    if run is not None:
        t, q = read_run_path(robot, run)
        res = path_measures(robot, t, q, exp.equilibrium, source=str(run))
        return res, f"joint path: the q_* columns of {Path(run) / 'timeseries.csv'}"
    if kind == "rollout":
        res = rollout(exp)
        return res, (
            f"joint path: kinematic rollout of {exp.resolver!r} (rigid base, zero deflection, "
            "no dynamics; a run adds the self-motion the deflection drives, which can move "
            "the crossings: see --joint-path simulation)"
        )
    if kind != "simulation":
        raise SingularityMapError(
            f"--joint-path: expected one of {list(JOINT_PATHS)}, got {kind!r}"
        )
    tr = simulate(exp)
    if tr.interrupted:  # Ctrl-C (SIGTERM): the command stops, its part of a path unmapped
        raise Stop(interrupted_by(tr))
    res = path_measures(robot, tr.t, tr.q, exp.equilibrium, source="simulation")
    how = "completed" if tr.completed else f"stopped early: {tr.reason}"
    return res, (
        f"joint path: simulation of the recipe ({exp.resolver!r}, 0 to {tr.t[-1]:.3f} s, {how})"
    )


#: The files of an output folder; a folder holding only these (written before folders had
#: markers) is taken as one the command wrote.
FILES = frozenset(
    {"singularities.png", "singularities.csv", "plane.csv", "path.csv", "singularities.json",
     "singularities.rrd"}
)  # fmt: skip


def output_folder(out: Path | None, name: str) -> OutputFolder:
    """The output folder (default ``runs/singularities-<name>``), written whole or not at
    all (:class:`~trep_pin.folders.OutputFolder`): locked while written, its files in
    ``<folder>.incomplete`` until they are all written, then swapped into place; a
    non-empty folder the command did not write is refused."""
    from ..folders import SINGULARITIES_MARKER, OutputFolder

    out = Path(out) if out is not None else Path("runs") / f"singularities-{name}"
    return OutputFolder(out, SINGULARITIES_MARKER, legacy=FILES, files=FILES)


def write_files(folder: OutputFolder, writers: dict[str, Callable[[Path], None]]) -> bool:
    """Each file written by its writer (``{name: write(path)}``), then the folder swapped
    into place, stop signals held back until it is; True if an earlier folder was replaced.

    Raises:
        WriteError: A file could not be written (the earlier folder is kept).
    """
    from ..signals import deferred

    with deferred("the files of the maps"):
        for name, write in writers.items():
            recording = name.endswith(".rrd")  # Rerun's writer raises RuntimeError, logs on fd 2
            with folder.writing(name, (RuntimeError,) if recording else (), recording) as path:
                write(path)
        return folder.commit()


def print_report(
    lines: list[str], folder: OutputFolder, table: str, what: str, replaced: bool
) -> int:
    """Print the command's report, ``lines`` and then the files it wrote into ``folder``
    (``table``: the CSV of the geometry, holding ``what``); the exit status, 0."""
    lines = [
        *lines,
        (
            f"  files: {folder.given / 'singularities.png'}, {table} ({what}), path.csv "
            "(joint path), singularities.json, singularities.rrd"
        ),
    ]
    if replaced:
        lines.append(f"  (replaced the earlier singularities folder in {folder.given})")
    print("\n".join(lines))
    sys.stdout.flush()
    return 0
