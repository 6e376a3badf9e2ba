"""``trep-pin singularities RECIPE``: the maps of a recipe's robot with its reference path."""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..exceptions import TrepPinError
from ..folders import folder_argument
from .command import (
    JOINT_PATHS,
    PLANE_EXTENT,
    PLANE_RESOLUTION,
    joint_path,
    output_folder,
    print_report,
    reference_samples,
    write_files,
)
from .tolerance import SLICE_TOLERANCE

if TYPE_CHECKING:  # the command's modules are imported when it runs: --help stays quick
    from ..robot import Robot
    from .map import SingularityMap

#: Most grid nodes of one ``trep-pin singularities`` (all maps together): 1500 x 1500.
MAX_GRID_NODES = 1500**2
#: Grid nodes per free joint of a planar task's maps unless ``--resolution`` says.
RESOLUTION = 400


def parse_fixed(items: Sequence[str] | None, robot: Robot) -> list[dict[str, float]]:
    """``--fixed`` values -> one dict {joint: value [rad or m]} per map.

    Each item is ``JOINT=V[,V...]``, several joints in one item separated by
    commas (``joint1=0,45,joint2=10``) or in repeated options; values are in
    degrees for revolute joints and metres for prismatic ones.  Several
    values of a joint make several maps (all combinations).
    """
    from .map import SingularityMapError, is_revolute

    values: dict[str, list[float]] = {}
    arm = list(robot.arm_joints)
    expected = "expected JOINT=DEG[,DEG...], e.g. joint1=0,45"
    for item in items or []:
        joint = None
        for token in (t.strip() for t in item.split(",")):
            if "=" in token:
                joint, _, token = (s.strip() for s in token.partition("="))
                if not joint:
                    raise SingularityMapError(f"--fixed {item!r}: missing joint name; {expected}")
                if joint not in arm:
                    raise SingularityMapError(
                        f"--fixed {item!r}: unknown arm joint {joint!r}; arm joints are {arm}"
                    )
                if joint in values:
                    raise SingularityMapError(f"--fixed {item!r}: joint {joint!r} given twice")
                values[joint] = []
            if joint is None:
                raise SingularityMapError(f"--fixed {item!r}: {expected}")
            try:
                v = float(token)
            except ValueError:
                raise SingularityMapError(
                    f"--fixed {item!r}: {token!r} is not a number; {expected}"
                ) from None
            if not math.isfinite(v):
                raise SingularityMapError(
                    f"--fixed {item!r}: expected finite values, got {token!r}"
                )
            values[joint].append(math.radians(v) if is_revolute(robot, joint) else v)
    joints = [j for j in arm if j in values]
    return [dict(zip(joints, combo)) for combo in itertools.product(*(values[j] for j in joints))]


def add_subcommand(subparsers) -> None:
    """Add ``singularities RECIPE [--fixed ..] [--run DIR] [--joint-path ..] ...`` to a CLI."""
    p = subparsers.add_parser(
        "singularities",
        help="map the algorithmic and kinematic singularities of a recipe's robot (Fig. 2)",
        description=(
            "Where the arm's joint path crosses det J_vs = 0 (algorithmic) and comes closest to "
            "det(J J^T) = 0 (kinematic singularities), in full joint space; and maps of the "
            "singular sets in the task workspace for held values of n - m arm joints (slices), "
            "with the recipe's reference path on top. A curve of a slice counts as crossed only "
            "while the path lies in that slice. Writes singularities.png, singularities.csv "
            "(slice geometry), path.csv (the joint path and the measures along it), "
            "singularities.json and singularities.rrd. A spatial task (three position axes, "
            "or two beside orientation axes) is mapped over a plane through its path instead "
            "(plane.csv in place of singularities.csv; see --extent)."
        ),
    )
    p.add_argument("recipe", type=Path, help="YAML recipe file")
    _add_map_options(p)
    _add_path_options(p)
    p.add_argument(
        "--out",
        type=folder_argument,
        default=None,
        help="output folder (default: runs/singularities-<recipe name>)",
    )
    p.set_defaults(func=cmd_singularities)


def _add_map_options(p: argparse.ArgumentParser) -> None:
    """``--fixed``, ``--resolution``, ``--full-turn``: which slices, on what grid."""
    p.add_argument(
        "--fixed",
        action="append",
        metavar="JOINT=DEG[,DEG...]",
        help="held joints and their values (degrees; metres for prismatic joints), one map per "
        "value, e.g. --fixed joint1=0,45; repeat for more joints "
        "(default: the first n - m arm joints at the recipe's initial values)",
    )
    p.add_argument(
        "--resolution",
        type=int,
        default=None,
        help=f"grid nodes per free joint (default: {RESOLUTION}); for a spatial task, per "
        f"side of its plane map (default: {PLANE_RESOLUTION})",
    )
    p.add_argument(
        "--extent",
        type=float,
        default=None,
        metavar="FACTOR",
        help="a spatial task's plane map: the side of its square over the path's larger "
        f"extent in the plane (default: {PLANE_EXTENT:g})",
    )
    p.add_argument(
        "--full-turn",
        action="store_true",
        help="sweep revolute free joints over a full turn instead of their joint limits",
    )


def _add_path_options(p: argparse.ArgumentParser) -> None:
    """``--run``, ``--joint-path``, ``--slice-tolerance``: the joint path and its slices."""
    p.add_argument(
        "--run",
        type=Path,
        default=None,
        metavar="RUN_FOLDER",
        help="take the joint path from the q_* columns of a run's timeseries.csv (of the "
        "recipe's robot; the only way for a resolver of one's own, which is not run here)",
    )
    p.add_argument(
        "--joint-path",
        choices=JOINT_PATHS,
        default="simulation",
        help="without --run: 'simulation' (default) simulates the recipe, as `trep-pin run` "
        "does, without writing a run folder; 'rollout' integrates the resolver kinematically "
        "(rigid base, zero deflection, no dynamics: it leaves out the self-motion a deflection "
        "drives, see trep_pin.rollout)",
    )
    p.add_argument(
        "--slice-tolerance",
        type=float,
        default=None,
        metavar="DEG",
        help="the path lies in a slice while each held joint is within this of its held value "
        "(degrees; the same number in millimetres for prismatic joints; default: "
        f"{math.degrees(SLICE_TOLERANCE['revolute']):g})",
    )


def cmd_singularities(args) -> int:
    """``trep-pin singularities``: path crossings and maps of a recipe's robot: slices for a
    planar task, a plane through the path for a spatial one (:func:`.spatial.cmd_plane`)."""
    from ..recipe import build_experiment, load_recipe

    t0 = time.perf_counter()
    recipe = load_recipe(args.recipe)
    exp = build_experiment(recipe, import_code=False)  # the maps need no resolver
    if getattr(args, "run", None) is None:
        check_resolver_runs(recipe)
    if exp.robot.m != 2:
        from .spatial import cmd_plane

        return cmd_plane(args, recipe, exp)
    return _cmd_slices(args, recipe, exp, t0)


def check_resolver_runs(recipe) -> None:
    """Refuse to simulate or roll out a recipe whose resolver is code of one's own: the
    command reads that file without running it, so the joint path must come from a run
    of the recipe (``--run``)."""
    from ..resolvers import is_user_code
    from .map import SingularityMapError

    name = recipe.data["resolver"]["name"]
    if is_user_code(name):
        raise SingularityMapError(
            f"{recipe.source}: resolver {name!r} is code of one's own, which "
            "`trep-pin singularities` reads without running it, so it cannot simulate or "
            f"roll out the joint path; run the recipe first (`trep-pin run {recipe.source}` "
            f"writes runs/{recipe.name}/) and give its folder: --run runs/{recipe.name}"
        )


def _cmd_slices(args, recipe, exp, t0: float) -> int:
    """Path crossings and slice maps of a planar task (``m = 2``)."""
    from .crossings import path_crossings, slice_tolerance, slice_visit
    from .map import SingularityMapError
    from .outputs import plot_maps, write_csv, write_path_csv, write_summary_json
    from .recording import write_map_recording
    from .text import path_lines, slices_lines

    robot = exp.robot
    if getattr(args, "extent", None) is not None:
        raise SingularityMapError(
            f"--extent: only for a spatial task's plane map; the task {list(robot.task.axes)} "
            "is planar (m = 2), mapped in slices of held joints"
        )
    fixed_sets = _fixed_sets(args, exp)
    tol = getattr(args, "slice_tolerance", None)
    tol = float(math.degrees(SLICE_TOLERANCE["revolute"]) if tol is None else tol)
    if not (tol > 0.0 and math.isfinite(tol)):
        raise SingularityMapError(
            f"--slice-tolerance: expected a positive angle [deg], got {args.slice_tolerance}"
        )
    resolution = RESOLUTION if args.resolution is None else args.resolution
    _check_grid_nodes(resolution, len(fixed_sets))
    with output_folder(args.out, recipe.name) as folder:
        maps = _maps(robot, fixed_sets, resolution, getattr(args, "full_turn", False))
        t_maps = time.perf_counter() - t0
        t1 = time.perf_counter()
        path, source = joint_path(
            exp, getattr(args, "run", None), getattr(args, "joint_path", "simulation")
        )
        crossings = path_crossings(path)
        tolerances = [slice_tolerance(robot, m, math.radians(tol), tol * 1e-3) for m in maps]
        visits = [slice_visit(robot, m, path, tt) for m, tt in zip(maps, tolerances)]
        t_path = time.perf_counter() - t1
        reference = reference_samples(exp)
        lines = [f"{recipe.name}: {source}, in {t_path:.2f} s"]
        lines += path_lines(robot, path, crossings)
        lines += slices_lines(robot, maps, visits, resolution, t_maps)
        title = f"{recipe.name}: singularities in the workspace, slices (base at equilibrium)"
        writers = {
            "singularities.png": lambda p: plot_maps(p, maps, reference, title),
            "singularities.csv": lambda p: write_csv(p, maps),
            "path.csv": lambda p: write_path_csv(p, path, robot),
            "singularities.json": lambda p: write_summary_json(
                p, recipe.name, source, crossings, maps, visits
            ),
            "singularities.rrd": lambda p: write_map_recording(
                p, maps, reference, recipe.name, notes=lines
            ),
        }
        replaced = write_files(folder, writers)
    return print_report(lines, folder, "singularities.csv", "slice geometry", replaced)


def _fixed_sets(args, exp) -> list[dict[str, float]]:
    """The held values of each map: ``--fixed``, or the first ``n - m`` arm joints at ``q0``."""
    robot = exp.robot
    if args.fixed:
        return parse_fixed(args.fixed, robot)
    count = max(robot.n - robot.m, 0)
    return [{j: float(exp.q0[i]) for i, j in enumerate(list(robot.arm_joints)[:count])}]


def _check_grid_nodes(resolution: int, count: int) -> None:
    """At most :data:`MAX_GRID_NODES` grid nodes over ``count`` maps."""
    from .map import SingularityMapError

    nodes = count * resolution**2
    if nodes > MAX_GRID_NODES:
        raise SingularityMapError(
            f"--resolution {resolution} over {count} map(s) is {nodes:.3g} grid "
            f"nodes, more than {MAX_GRID_NODES:.3g} (about 400 bytes each, kept until the "
            "figure is drawn); lower --resolution or hold fewer values with --fixed"
        )


def _maps(
    robot: Robot, fixed_sets: list[dict[str, float]], resolution: int, full_turn: bool
) -> list[SingularityMap]:
    """One map per set of held values; revolute free joints over a full turn if asked."""
    from .map import is_revolute, singularity_map

    ranges = None
    if full_turn:
        ranges = {j: (-math.pi, math.pi) for j in robot.arm_joints if is_revolute(robot, j)}
    maps = []
    for fixed in fixed_sets:
        rng = None
        if ranges is not None:
            rng = {j: r for j, r in ranges.items() if j not in fixed}
        maps.append(singularity_map(robot, fixed, resolution, ranges=rng))
    return maps


def main(argv: list[str] | None = None) -> int:
    """Run the sub-command on its own (``python -m trep_pin.singularities RECIPE ...``)."""
    parser = argparse.ArgumentParser(prog="trep-pin")
    add_subcommand(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["singularities", *(sys.argv[1:] if argv is None else argv)])
    try:
        return args.func(args)
    except TrepPinError as exc:
        print(f"trep-pin: error: {exc}", file=sys.stderr)
        return 2
