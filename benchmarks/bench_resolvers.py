"""Speed of the control loop: steps per second and real-time factor per resolver.

For each robot and resolver this runs whole runs, ``--repeat`` times, and
prints the best time of

* the simulation alone (:func:`trep_pin.run.simulate`: control loop +
  physics; the experiment is built before the clock starts), and
* the whole job (:func:`trep_pin.job.run_recipe`: build, simulate, then
  ``timeseries.csv``, ``summary.json`` and the Rerun ``recording.rrd`` in a
  run folder, written to a temporary folder), end to end.

Robots (``--robots``):

* ``trep_r``: every ``recipes/trep_r_*.yaml`` (one resolver each), run for
  6 s, the paper's circle;
* ``panda``, ``ur5``, ``xarm7``: ``recipes/<robot>_pinv_sc.yaml`` with each
  resolver of ``--resolvers`` (``pinv``, ``pinv_sc`` as in the recipe,
  ``exact``, ``qp``: the entries of the recipe's ``compare`` section), run
  for the recipe's duration (7 s at 1 kHz control, 2 physics sub-steps).

Recipe files given on the command line are run as they are instead.  A run
that diverges is timed over the steps it made (see the status column).  One
untimed job per case first loads what a fresh process loads once (imports,
the composed URDF): about 1 s that a single ``trep-pin run`` pays on top.

Usage::

    python benchmarks/bench_resolvers.py [RECIPE ...] [--robots panda ur5 ...]
        [--resolvers pinv pinv_sc ...] [--duration S] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
import warnings
from pathlib import Path

from trep_pin import build_experiment, load_recipe, simulate
from trep_pin.compare import recipe_resolvers, with_resolver
from trep_pin.job import run_recipe
from trep_pin.recipe import Recipe

ROOT = Path(__file__).resolve().parents[1]
RECIPES = ROOT / "recipes"

#: Resolvers of the real arms, as the recipes' ``compare`` sections give them.
RESOLVERS = ("pinv", "pinv_sc", "exact", "qp")
ARMS = ("panda", "ur5", "xarm7")
ROBOTS = ("trep_r", *ARMS)
TREP_R_DURATION = 6.0  # [s], the paper's circle


def best_of(repeat: int, fn) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def cases(args) -> list[tuple[str, Recipe]]:
    """(label, recipe) of every run to time."""

    def timed(recipe: Recipe, duration: float | None) -> Recipe:
        return (
            recipe if duration is None else recipe.with_overrides({"simulation.duration": duration})
        )

    if args.recipes:
        return [(p.stem, timed(load_recipe(p), args.duration)) for p in args.recipes]
    resolvers = args.resolvers or list(RESOLVERS)
    out = []
    for robot in args.robots:
        if robot == "trep_r":
            dur = TREP_R_DURATION if args.duration is None else args.duration
            for path in sorted(RECIPES.glob("trep_r_*.yaml")):
                resolver = load_recipe(path).data["resolver"]["name"]
                # a user's resolver (an import path) only when no resolver is named
                if resolver in resolvers or (args.resolvers is None and resolver not in RESOLVERS):
                    out.append((path.stem, timed(load_recipe(path), dur)))
            continue
        recipe = load_recipe(RECIPES / f"{robot}_pinv_sc.yaml")
        for spec in recipe_resolvers(recipe):
            if spec.name in resolvers:
                run = timed(with_resolver(recipe, spec), args.duration)
                out.append((f"{robot} {spec.name}", run))
    return out


def bench(recipe: Recipe, repeat: int, out: Path) -> dict:
    def sim_only():
        exp = build_experiment(recipe)
        t0 = time.perf_counter()
        tr = simulate(exp)
        return time.perf_counter() - t0, exp, tr

    def whole():
        return run_recipe(recipe, out, recording=True)

    run_recipe(recipe, out, recording=True)  # untimed: imports, composed URDFs, caches
    t_build, _ = best_of(repeat, lambda: build_experiment(recipe))
    t_sim, exp, tr = min((sim_only() for _ in range(repeat)), key=lambda r: r[0])
    t_all, _ = best_of(repeat, whole)
    steps = tr.count - 1
    simulated = float(tr.t[-1])
    return {
        "resolver": repr(exp.resolver),
        "simulated_s": simulated,
        "steps_per_s": steps / t_sim,
        "rt_sim": simulated / t_sim,
        "rt_all": simulated / t_all,
        "t_build": t_build,
        "t_sim": t_sim,
        "t_all": t_all,
        "status": "completed" if tr.completed else tr.reason,
    }


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("recipes", nargs="*", type=Path, help="recipe files (instead of --robots)")
    ap.add_argument("--robots", nargs="+", choices=ROBOTS, default=list(ROBOTS))
    ap.add_argument(
        "--resolvers",
        nargs="+",
        choices=list(RESOLVERS),
        help="default: all, and on TREP-R its user-resolver recipe too",
    )
    ap.add_argument(
        "--duration",
        type=float,
        default=None,
        help=f"simulated seconds per run (default: {TREP_R_DURATION:g} s on TREP-R, the "
        "recipe's own on the real arms)",
    )
    ap.add_argument("--repeat", type=int, default=3, help="runs per figure; the best is kept")
    args = ap.parse_args()
    print(f"python {platform.python_version()}, {os.cpu_count()} cores, {platform.machine()}")
    print(
        f"best of {args.repeat}; sim: simulate() alone; job: run_recipe() end to end "
        "(build + sim + csv + summary + rrd)\n"
    )
    head = (
        f"{'run':<26} {'resolver':<34} {'steps/s':>8} {'RT x sim':>9} {'RT x job':>9} "
        f"{'build':>7} {'sim':>7} {'job':>7}  status"
    )
    print(head)
    print("-" * len(head))
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # mount renames, partial suppression: not news here
        for label, recipe in cases(args):
            r = bench(recipe, args.repeat, Path(tmp))
            resolver = r["resolver"] if len(r["resolver"]) <= 34 else r["resolver"][:31] + "..."
            print(
                f"{label:<26} {resolver:<34} {r['steps_per_s']:8.0f} {r['rt_sim']:9.1f} "
                f"{r['rt_all']:9.1f} {r['t_build']:6.3f}s {r['t_sim']:6.3f}s {r['t_all']:6.3f}s"
                f"  {r['status']}",
                flush=True,
            )


if __name__ == "__main__":
    main()
