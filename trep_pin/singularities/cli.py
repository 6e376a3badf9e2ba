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
from .approach import NEAR, closest_approach
from .map import SingularityMapError, _counts, _is_revolute, singularity_map
from .outputs import plot_maps, write_csv
from .recording import write_recording

#: Most grid nodes of one ``trep-pin singularities`` (all maps together): 1500 x 1500.
MAX_GRID_NODES = 1500**2


def _approach_text(distance: float, t: float) -> str:
    if distance < 1e-5:  # below the resolution of the sampled path
        return f"crosses at t = {t:.3f} s"
    return f"closest {distance * 1e3:.2f} mm at t = {t:.3f} s"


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
            values[joint].append(math.radians(v) if _is_revolute(robot, joint) else v)
    joints = [j for j in arm if j in values]
    return [dict(zip(joints, combo)) for combo in itertools.product(*(values[j] for j in joints))]


def add_subcommand(subparsers) -> None:
    """Add ``singularities RECIPE [--fixed ..] [--resolution N] [--out DIR]`` to a CLI."""
    p = subparsers.add_parser(
        "singularities",
        help="map the algorithmic and kinematic singularities of a recipe's robot (Fig. 2)",
        description=(
            "Draw where det J_vs = 0 (algorithmic) and det(J J^T) = 0 (kinematic singularities) "
            "lie in the task workspace, for held values of n - m arm joints, with the recipe's "
            "reference path on top. Writes singularities.png, .csv and .rrd."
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
        "--tolerance",
        type=float,
        default=NEAR * 1e3,
        metavar="MM",
        help=f"report where the path comes this close to an algorithmic singularity "
        f"(default: {NEAR * 1e3:g} mm)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: runs/singularities-<recipe name>)",
    )
    p.set_defaults(func=cmd_singularities)


def _reference(exp) -> tuple[np.ndarray, np.ndarray]:
    duration = float(exp.path.duration)
    times = np.linspace(0.0, duration, max(201, int(math.ceil(duration * 100.0)) + 1))
    return times, np.array([exp.path.sample(float(t))[0] for t in times])


def cmd_singularities(args) -> int:
    """``trep-pin singularities``: maps of a recipe's robot with its reference path."""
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
    tolerance = float(getattr(args, "tolerance", NEAR * 1e3)) * 1e-3
    if not tolerance > 0.0:
        raise SingularityMapError(
            f"--tolerance: expected a positive distance [mm], got {args.tolerance}"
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
        ranges = {j: (-math.pi, math.pi) for j in arm if _is_revolute(robot, j)}
    maps = []
    for fixed in fixed_sets:
        rng = None
        if ranges is not None:
            rng = {j: r for j, r in ranges.items() if j not in fixed}
        maps.append(singularity_map(robot, fixed, args.resolution, ranges=rng))
    t_maps = time.perf_counter() - t0
    times, reference = _reference(exp)

    out = Path(args.out) if args.out is not None else Path("runs") / f"singularities-{recipe.name}"
    if out.exists() and not out.is_dir():
        raise SingularityMapError(f"{out}: output path exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    png, csv, rrd = out / "singularities.png", out / "singularities.csv", out / "singularities.rrd"
    title = f"{recipe.name}: singularities in the workspace (base at equilibrium)"
    plot_maps(png, maps, reference, title)
    write_csv(csv, maps)
    write_recording(rrd, maps, reference, recipe.name)

    free = ", ".join(maps[0].free)
    print(
        f"{recipe.name}: {len(maps)} singularity map(s) of {robot!r}, "
        f"{args.resolution} x {args.resolution} grid over {free}, in {t_maps:.2f} s"
    )
    for smap in maps:
        print(f"  {smap.label}: {_counts(smap)}")
        a = closest_approach(smap, reference, times, tolerance, lambda t: exp.path.sample(t)[0])
        if a is None:
            print("    reference path: no algorithmic singularity in this map")
            continue
        where = f"({', '.join(f'{v:.3f}' for v in a.point)}) m"
        print(
            f"    reference path vs algorithmic singularities: "
            f"{_approach_text(a.distance, a.time)}, {where}"
        )
        if a.passages:
            spans = "; ".join(
                f"[{ps.start:.3f}, {ps.end:.3f}] s ({_approach_text(ps.distance, ps.time)})"
                for ps in a.passages
            )
            print(f"    within {tolerance * 1e3:g} mm for t in {spans}")
    print(f"  files: {png}, {csv.name}, {rrd.name}")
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
