"""Speed of lockstep batches against the single-run loop, and of a run from the shell.

For each robot (``--robots``: ``trep_r``, the paper's circle with ``pinv_sc``;
``panda``, ``recipes/panda_pinv_sc.yaml``) and batch size B (``--sizes``,
default 1 8 64 256) this builds B experiments that differ in their gains,
runs them with :func:`trep_pin.batch.simulate_batch` and prints the control
steps per second on this one process (one core) next to those of
:func:`trep_pin.run.simulate` running one of them, and their ratio.  Both
are timed in the same process, the single loop best of ``--repeat``; the
machine's load moves both alike, so read the ratio.

Then (unless ``--no-shell``) ``trep-pin run recipes/trep_r_pinv_sc.yaml``
and ``trep-pin --help`` are timed as new processes, best of ``--repeat``:
the run's time beyond the start-up, and its real-time factor on that.

Usage::

    python benchmarks/bench_batch.py [--robots trep_r panda] [--sizes 1 8 64 256]
        [--duration S] [--repeat 3] [--no-shell]
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from trep_pin import build_experiment, load_recipe, simulate
from trep_pin.batch import simulate_batch

ROOT = Path(__file__).resolve().parents[1]
RECIPES = {"trep_r": "trep_r_pinv_sc.yaml", "panda": "panda_pinv_sc.yaml"}


def best_of(repeat: int, fn) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def batch_rows(robot: str, sizes: list[int], duration: float, repeat: int) -> list[str]:
    """One line per batch size: steps/s of the batch and of the single loop, the ratio."""
    recipe = load_recipe(ROOT / "recipes" / RECIPES[robot])
    recipe = recipe.with_overrides({"simulation.duration": duration})
    steps = build_experiment(recipe).steps
    single = steps / best_of(repeat, lambda: simulate(build_experiment(recipe)))
    lines = []
    for size in sizes:
        variants = [
            recipe.with_overrides({"gains.K": 10.0 + 0.01 * i, "gains.g_b": 5.0 + 0.1 * i})
            for i in range(size)
        ]

        def run(variants=variants, size=size):
            exps = [build_experiment(r) for r in variants]  # built before the clock
            t0 = time.perf_counter()
            out = simulate_batch(exps, batch_size=size)
            elapsed = time.perf_counter() - t0
            assert all(not isinstance(x, BaseException) for x in out)
            return elapsed

        elapsed = min(run() for _ in range(1 if size > 8 else repeat))
        rate = size * steps / elapsed
        lines.append(
            f"{robot:8s} {size:5d} {rate:12.0f} {single:12.0f} {rate / single:7.2f} "
            f"{rate * build_experiment(recipe).simulator.control_period:9.1f}"
        )
    return lines


def shell_times(repeat: int) -> str:
    """``trep-pin run`` of the TREP-R recipe against ``trep-pin --help``, new processes."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    recipe = ROOT / "recipes" / "trep_r_pinv_sc.yaml"
    with tempfile.TemporaryDirectory() as out:
        help_cmd = [sys.executable, "-m", "trep_pin", "--help"]
        run_cmd = [sys.executable, "-m", "trep_pin", "run", str(recipe), "--out", out]
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
        t_help = best_of(repeat, lambda: subprocess.run(help_cmd, check=True, **quiet))
        t_run = best_of(repeat, lambda: subprocess.run(run_cmd, check=True, **quiet))
    simulated = load_recipe(recipe).data["simulation"]["duration"]
    beyond = t_run - t_help
    return (
        f"shell: trep-pin --help {t_help:.2f} s; trep-pin run {recipe.name} {t_run:.2f} s "
        f"({simulated:g} s simulated): {beyond:.2f} s beyond the start-up, "
        f"{simulated / beyond:.1f}x real time on it, {simulated / t_run:.1f}x in all"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", choices=sorted(RECIPES), default=["trep_r", "panda"])
    p.add_argument("--sizes", nargs="+", type=int, default=[1, 8, 64, 256])
    p.add_argument("--duration", type=float, default=1.0, help="simulated time per run [s]")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--no-shell", action="store_true")
    args = p.parse_args()
    print(f"python {platform.python_version()}, {os.cpu_count()} cores, {platform.machine()}")
    print(f"{args.duration:g} s per run; steps/s on one process; RT x: real-time factor\n")
    print(f"{'robot':8s} {'B':>5s} {'batch st/s':>12s} {'single st/s':>12s} {'ratio':>7s} "
          f"{'RT x':>9s}")  # fmt: skip
    for robot in args.robots:
        for line in batch_rows(robot, args.sizes, args.duration, args.repeat):
            print(line, flush=True)
    if not args.no_shell:
        print()
        print(shell_times(args.repeat))


if __name__ == "__main__":
    main()
