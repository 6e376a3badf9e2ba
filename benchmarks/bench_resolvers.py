"""Speed of the control loop: steps per second and real-time factor per resolver.

For every TREP-R recipe (or the recipes given on the command line) this runs
a whole run of ``--duration`` seconds (default 6 s, the paper's circle),
``--repeat`` times, and prints the best time of

* the simulation alone (control loop + physics), and
* the whole run with its outputs: simulation, ``timeseries.csv`` and the
  Rerun ``recording.rrd`` (written to a temporary folder).

Usage::

    python benchmarks/bench_resolvers.py [RECIPE ...] [--duration 6] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

from trep_pin import build_experiment, load_recipe, simulate
from trep_pin.outputs import write_csv
from trep_pin.recording import write_recording

ROOT = Path(__file__).resolve().parents[1]


def best_of(repeat: int, fn) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def bench(recipe_path: Path, duration: float, repeat: int, out: Path) -> dict:
    recipe = load_recipe(recipe_path).with_overrides({"simulation.duration": duration})

    def sim_only():
        return simulate(build_experiment(recipe))

    def whole():
        exp = build_experiment(recipe)
        tr = simulate(exp)
        write_csv(out / "timeseries.csv", tr)
        write_recording(out / "recording.rrd", tr, exp, recipe.text, status="benchmark")
        return tr

    t_sim, tr = best_of(repeat, sim_only)
    t_all, _ = best_of(repeat, whole)
    steps = tr.count - 1
    simulated = float(tr.t[-1])
    return {
        "recipe": recipe.name,
        "resolver": type(build_experiment(recipe).resolver).__name__,
        "simulated_s": simulated,
        "steps_per_s": steps / t_sim,
        "rt_sim": simulated / t_sim,
        "rt_all": simulated / t_all,
        "t_sim": t_sim,
        "t_all": t_all,
        "status": "completed" if tr.completed else tr.reason,
    }


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("recipes", nargs="*", type=Path)
    ap.add_argument("--duration", type=float, default=6.0, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=3, help="runs per figure; the best is kept")
    args = ap.parse_args()
    recipes = args.recipes or sorted((ROOT / "recipes").glob("trep_r_*.yaml"))
    print(f"python {platform.python_version()}, {os.cpu_count()} cores, {platform.machine()}")
    print(f"whole runs of {args.duration:g} s simulated, best of {args.repeat}\n")
    head = (
        f"{'recipe':<26} {'resolver':<22} {'steps/s':>9} {'RT x (sim)':>11} "
        f"{'RT x (+csv+rrd)':>16} {'wall sim':>9} {'wall all':>9}  status"
    )
    print(head)
    print("-" * len(head))
    with tempfile.TemporaryDirectory() as tmp:
        for path in recipes:
            r = bench(path, args.duration, args.repeat, Path(tmp))
            print(
                f"{r['recipe']:<26} {r['resolver']:<22} {r['steps_per_s']:9.0f} {r['rt_sim']:11.1f} "
                f"{r['rt_all']:16.1f} {r['t_sim']:8.3f}s {r['t_all']:8.3f}s  {r['status']}"
            )


if __name__ == "__main__":
    main()
