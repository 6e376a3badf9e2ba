"""``trep-pin singularities RECIPE`` for a spatial task: the crossings along the joint path
and the measures over a plane through the reference path (:mod:`.plane_map`)."""

from __future__ import annotations

import math
import time

from .command import (
    PLANE_EXTENT,
    PLANE_RESOLUTION,
    joint_path,
    output_folder,
    print_report,
    write_files,
)

#: Most nodes of a plane map (an IK each, about 0.3 ms on the Panda): 400 x 400.
MAX_PLANE_NODES = 400**2


def plane_options(args, axes: list[str]) -> tuple[int, float]:
    """The plane map's ``--resolution`` and ``--extent``; the slice options refused."""
    from .map import SingularityMapError

    slices = (
        ("--fixed", getattr(args, "fixed", None)),
        ("--full-turn", getattr(args, "full_turn", False) or None),
        ("--slice-tolerance", getattr(args, "slice_tolerance", None)),
    )
    for option, value in slices:
        if value is not None:
            raise SingularityMapError(
                f"{option}: a spatial task ({axes}) is mapped over a plane through its path, "
                "not in slices of held joints; leave it out"
            )
    resolution = PLANE_RESOLUTION if args.resolution is None else args.resolution
    if resolution < 16:
        raise SingularityMapError(
            f"--resolution: expected at least 16 nodes per side of the plane, got {resolution}"
        )
    if resolution**2 > MAX_PLANE_NODES:
        raise SingularityMapError(
            f"--resolution {resolution}: {resolution**2:.3g} nodes of a plane map, more than "
            f"{MAX_PLANE_NODES:.3g} (an inverse kinematics each); lower --resolution"
        )
    extent = PLANE_EXTENT if getattr(args, "extent", None) is None else float(args.extent)
    if not (math.isfinite(extent) and extent >= 1.0):
        raise SingularityMapError(
            f"--extent: expected a factor of at least 1 (the map covers the path), got {extent:g}"
        )
    return resolution, extent


def cmd_plane(args, recipe, exp) -> int:
    """The command for a spatial task: a plane map, the joint path's crossings, their files."""
    from .crossings import path_crossings
    from .outputs import write_path_csv, write_summary_json
    from .plane_map import check_task, experiment_plane_map
    from .plane_outputs import measure_units, plane_summary, plot_plane_map, write_plane_csv
    from .plane_recording import write_plane_recording
    from .text import path_lines, plane_lines

    robot = exp.robot
    check_task(robot)
    resolution, extent = plane_options(args, list(robot.task.axes))
    with output_folder(args.out, recipe.name) as folder:
        t0 = time.perf_counter()
        pmap = experiment_plane_map(exp, resolution, extent)
        t_map = time.perf_counter() - t0
        t1 = time.perf_counter()
        path, source = joint_path(
            exp, getattr(args, "run", None), getattr(args, "joint_path", "simulation")
        )
        crossings = path_crossings(path)
        t_path = time.perf_counter() - t1
        units = measure_units(robot)
        lines = [f"{recipe.name}: {source}, in {t_path:.2f} s"]
        lines += path_lines(robot, path, crossings)
        lines += plane_lines(robot, pmap, units, t_map)
        title = f"{recipe.name}: singularity measures over {pmap.grid.plane.describe()}"
        summary = plane_summary(pmap, units)
        writers = {
            "singularities.png": lambda p: plot_plane_map(p, pmap, units, title),
            "plane.csv": lambda p: write_plane_csv(p, pmap),
            "path.csv": lambda p: write_path_csv(p, path, robot),
            "singularities.json": lambda p: write_summary_json(
                p, recipe.name, source, crossings, [], [], plane=summary
            ),
            "singularities.rrd": lambda p: write_plane_recording(
                p, pmap, exp, units, recipe.name, notes=lines
            ),
        }
        replaced = write_files(folder, writers)
    return print_report(lines, folder, "plane.csv", "the plane's nodes", replaced)
