"""``trep-pin singularities RECIPE``: the maps of a recipe's robot with its reference path."""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..exceptions import TrepPinError
from ..robot import Robot
from ..rollout import RolloutResult, path_measures, read_run_path, rollout
from ..run import simulate
from .crossings import (
    SLICE_TOLERANCE,
    PathCrossings,
    SliceVisit,
    path_crossings,
    slice_tolerance,
    slice_visit,
)
from .map import SingularityMapError, counts_text, is_revolute, plural, singularity_map
from .outputs import plot_maps, write_csv, write_path_csv, write_summary_json
from .recording import write_map_recording

#: Most grid nodes of one ``trep-pin singularities`` (all maps together): 1500 x 1500.
MAX_GRID_NODES = 1500**2


def parse_fixed(items: Sequence[str] | None, robot: Robot) -> list[dict[str, float]]:
    """``--fixed`` values -> one dict {joint: value [rad or m]} per map.

    Each item is ``JOINT=V[,V...]``, several joints in one item separated by
    commas (``joint1=0,45,joint2=10``) or in repeated options; values are in
    degrees for revolute joints and metres for prismatic ones.  Several
    values of a joint make several maps (all combinations).
    """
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
            "singularities.json and singularities.rrd."
        ),
    )
    p.add_argument("recipe", type=Path, help="YAML recipe file")
    p.add_argument(
        "--fixed",
        action="append",
        metavar="JOINT=DEG[,DEG...]",
        help="held joints and their values (degrees; metres for prismatic joints), one map per "
        "value, e.g. --fixed joint1=0,45; repeat for more joints "
        "(default: the first n - m arm joints at the recipe's initial values)",
    )
    p.add_argument(
        "--resolution", type=int, default=400, help="grid nodes per free joint (default: 400)"
    )
    p.add_argument(
        "--full-turn",
        action="store_true",
        help="sweep revolute free joints over a full turn instead of their joint limits",
    )
    p.add_argument(
        "--run",
        type=Path,
        default=None,
        metavar="RUN_FOLDER",
        help="take the joint path from the q_* columns of a run's timeseries.csv",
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
        default=math.degrees(SLICE_TOLERANCE["revolute"]),
        metavar="DEG",
        help="the path lies in a slice while each held joint is within this of its held value "
        "(degrees; the same number in millimetres for prismatic joints; default: "
        f"{math.degrees(SLICE_TOLERANCE['revolute']):g})",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: runs/singularities-<recipe name>)",
    )
    p.set_defaults(func=cmd_singularities)


#: Where the joint path comes from when no run folder is given.
JOINT_PATHS = ("simulation", "rollout")


def _reference(exp) -> np.ndarray:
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
    """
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
    res = path_measures(robot, tr.t, tr.q, exp.equilibrium, source="simulation")
    how = "completed" if tr.completed else f"stopped early: {tr.reason}"
    return res, (
        f"joint path: simulation of the recipe ({exp.resolver!r}, 0 to {tr.t[-1]:.3f} s, {how})"
    )


def _deg(robot: Robot, joint: str, value: float) -> str:
    if is_revolute(robot, joint):
        return f"{math.degrees(value):.1f}°"
    return f"{value * 1e3:.1f} mm"


def _path_lines(robot: Robot, path: RolloutResult, pc: PathCrossings) -> list[str]:
    arm = list(robot.arm_joints)
    lines = []
    if pc.square:
        if pc.count:
            t1 = pc.first
            q1 = [float(np.interp(t1, path.t, path.q[:, i])) for i in range(robot.n)]
            where = ", ".join(f"{j} = {_deg(robot, j, v)}" for j, v in zip(arm, q1))
            lines.append(
                f"  along the path (full joint space): det J_vs changes sign "
                f"{plural(pc.count, 'time')}, first at t = {t1:.3f} s ({where})"
            )
            if pc.count > 1:
                lines.append(
                    "    all sign changes at t = "
                    + ", ".join(f"{c:.3f}" for c in pc.crossings[:20])
                    + (" ..." if pc.count > 20 else "")
                    + " s"
                )
        else:
            ta, va = pc.closest_algorithmic
            lines.append(
                f"  along the path (full joint space): det J_vs does not change sign; smallest "
                f"|det J_vs| {va:.3g} at t = {ta:.3f} s ({100 * va / pc.algorithmic_median:.2g} % "
                "of its median along the path)"
            )
    else:
        ta, va = pc.closest_algorithmic
        lines.append(
            f"  along the path (full joint space): J_vs is not square, no sign to change; the "
            f"algorithmic measure w_as is smallest at t = {ta:.3f} s ({va:.3g}, "
            f"{100 * va / pc.algorithmic_median:.2g} % of its median along the path)"
        )
    tk, vk = pc.closest_kinematic
    lines.append(
        f"    closest to a kinematic singularity at t = {tk:.3f} s: det(J Jᵀ) = {vk:.3g} "
        f"({100 * vk / pc.kinematic_median:.2g} % of its median along the path)"
    )
    for i, j in enumerate(arm):  # a path past a joint limit is no path the arm can take
        lo, hi = robot.q_min[i], robot.q_max[i]
        out = (path.q[:, i] < lo) | (path.q[:, i] > hi)
        if out.any():
            first = float(path.t[np.argmax(out)])
            worst = float(path.q[out, i][np.argmax(np.abs(path.q[out, i] - 0.5 * (lo + hi)))])
            lines.append(
                f"    the path leaves {j}'s range [{_deg(robot, j, lo)}, {_deg(robot, j, hi)}] "
                f"at t = {first:.3f} s (up to {_deg(robot, j, worst)})"
            )
    return lines


def _slice_lines(robot: Robot, visit: SliceVisit) -> list[str]:
    tol = ", ".join(
        f"|{j} - {_deg(robot, j, v)}| <= {_deg(robot, j, visit.tolerance[j])}"
        for j, v in visit.held.items()
    )
    if not visit.visited:
        ranges = ", ".join(
            f"{j} from {_deg(robot, j, lo)} to {_deg(robot, j, hi)}"
            for j, (lo, hi) in visit.held_range.items()
        )
        return [
            f"    the path never lies in this slice ({tol} nowhere; {ranges} along it): "
            "none of its curves is crossed, the reference drawn on this map is not the arm's path"
        ]
    spans = "; ".join(f"[{a:.3f}, {b:.3f}]" for a, b in visit.intervals)
    lines = [f"    the path lies in this slice ({tol}) for t in {spans} s"]
    if len(visit.crossings):
        times = ", ".join(f"{c:.3f}" for c in visit.crossings)
        lines.append(f"    and crosses this slice's algorithmic curves there, at t = {times} s")
    else:
        lines.append("    and crosses none of this slice's algorithmic curves there")
    return lines


def cmd_singularities(args) -> int:
    """``trep-pin singularities``: path crossings and slice maps of a recipe's robot."""
    from ..recipe import build_experiment, load_recipe

    t0 = time.perf_counter()
    recipe = load_recipe(args.recipe)
    exp = build_experiment(recipe, import_code=False)  # the maps need no resolver
    robot = exp.robot
    arm = list(robot.arm_joints)
    if args.fixed:
        fixed_sets = parse_fixed(args.fixed, robot)
    else:
        count = max(robot.n - robot.m, 0)
        fixed_sets = [{j: float(exp.q0[i]) for i, j in enumerate(arm[:count])}]
    tol = float(getattr(args, "slice_tolerance", math.degrees(SLICE_TOLERANCE["revolute"])))
    if not (tol > 0.0 and math.isfinite(tol)):
        raise SingularityMapError(
            f"--slice-tolerance: expected a positive angle [deg], got {args.slice_tolerance}"
        )
    nodes = len(fixed_sets) * args.resolution**2
    if nodes > MAX_GRID_NODES:
        raise SingularityMapError(
            f"--resolution {args.resolution} over {len(fixed_sets)} map(s) is {nodes:.3g} grid "
            f"nodes, more than {MAX_GRID_NODES:.3g} (about 400 bytes each, kept until the "
            "figure is drawn); lower --resolution or hold fewer values with --fixed"
        )
    ranges = None
    if getattr(args, "full_turn", False):
        ranges = {j: (-math.pi, math.pi) for j in arm if is_revolute(robot, j)}
    maps = []
    for fixed in fixed_sets:
        rng = None
        if ranges is not None:
            rng = {j: r for j, r in ranges.items() if j not in fixed}
        maps.append(singularity_map(robot, fixed, args.resolution, ranges=rng))
    t_maps = time.perf_counter() - t0
    t1 = time.perf_counter()
    path, source = joint_path(
        exp, getattr(args, "run", None), getattr(args, "joint_path", "simulation")
    )
    crossings = path_crossings(path)
    visits = [
        slice_visit(robot, m, path, slice_tolerance(robot, m, math.radians(tol), tol * 1e-3))
        for m in maps
    ]
    t_path = time.perf_counter() - t1
    reference = _reference(exp)

    out = Path(args.out) if args.out is not None else Path("runs") / f"singularities-{recipe.name}"
    if out.exists() and not out.is_dir():
        raise SingularityMapError(f"{out}: output path exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    files = {k: out / f for k, f in (("png", "singularities.png"), ("csv", "singularities.csv"),
             ("path", "path.csv"), ("json", "singularities.json"), ("rrd", "singularities.rrd"))}  # fmt: skip
    title = f"{recipe.name}: singularities in the workspace, slices (base at equilibrium)"
    plot_maps(files["png"], maps, reference, title)
    write_csv(files["csv"], maps)
    write_path_csv(files["path"], path, robot)
    write_summary_json(files["json"], recipe.name, source, crossings, maps, visits)
    lines = [f"{recipe.name}: {source}, in {t_path:.2f} s"]
    lines += _path_lines(robot, path, crossings)
    free = ", ".join(maps[0].free)
    held = ", ".join(maps[0].fixed)
    lines.append(
        f"slice geometry: {plural(len(maps), 'map')} of {robot!r}, {args.resolution} x "
        f"{args.resolution} grid over {free} with {held} held, base at equilibrium, "
        f"in {t_maps:.2f} s"
    )
    for smap, visit in zip(maps, visits):
        lines.append(f"  {smap.label}: {counts_text(smap)}")
        lines += _slice_lines(robot, visit)
    write_map_recording(files["rrd"], maps, reference, recipe.name, notes=lines)
    lines.append(
        f"  files: {files['png']}, {files['csv'].name} (slice geometry), {files['path'].name} "
        f"(joint path), {files['json'].name}, {files['rrd'].name}"
    )
    print("\n".join(lines))
    sys.stdout.flush()
    return 0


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
