"""What both forms of ``trep-pin singularities`` share: the joint path and where it comes
from, the sampled reference, the output folder."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported when the command runs: --help stays quick
    import numpy as np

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


def output_files(out: Path | None, name: str, table: str = "singularities.csv") -> dict[str, Path]:
    """The output folder (made if missing; default ``runs/singularities-<name>``) and its
    files: ``png``, ``csv`` (named ``table``), ``path``, ``json``, ``rrd``."""
    from .map import SingularityMapError

    out = Path(out) if out is not None else Path("runs") / f"singularities-{name}"
    if out.exists() and not out.is_dir():
        raise SingularityMapError(f"{out}: output path exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    return {k: out / f for k, f in (("png", "singularities.png"), ("csv", table),
            ("path", "path.csv"), ("json", "singularities.json"), ("rrd", "singularities.rrd"))}  # fmt: skip


def print_report(lines: list[str], files: dict[str, Path], table: str) -> int:
    """Print the command's report, ``lines`` and then the files it wrote (``table``: what
    the CSV holds); the command's exit status, 0."""
    lines = [
        *lines,
        (
            f"  files: {files['png']}, {files['csv'].name} ({table}), {files['path'].name} "
            f"(joint path), {files['json'].name}, {files['rrd'].name}"
        ),
    ]
    print("\n".join(lines))
    sys.stdout.flush()
    return 0
