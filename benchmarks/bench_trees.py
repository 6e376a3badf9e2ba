"""Speed of two (or more) source trees side by side: CPU time of ``simulate()`` per recipe.

For a change that must not slow the loop down: each tree (a checkout of trep-pin,
e.g. a ``git worktree`` of the commit before the change) is run in its own
process, the trees alternate for ``--rounds`` rounds, and each recipe's best CPU
time (``time.process_time``, less affected by a busy machine than the wall
clock) over every round and repeat is printed with its ratio to the first tree.

Usage::

    git worktree add /tmp/before <commit>
    python benchmarks/bench_trees.py /tmp/before . [--rounds 3] [--repeat 3]

The recipes are every ``recipes/trep_r_*.yaml`` and ``recipes/panda_pinv_sc.yaml``
of each tree (the Panda needs the ``robots`` extra).
"""

from __future__ import annotations

import argparse
import collections
import os
import subprocess
import sys
from pathlib import Path

#: Run inside each tree's process: one line "<recipe> <best CPU s>" per recipe.
CHILD = r"""
import glob, os, sys, time, warnings
warnings.simplefilter("ignore")
from trep_pin import build_experiment, load_recipe
from trep_pin.run import simulate
root, repeat = sys.argv[1], int(sys.argv[2])
recipes = sorted(glob.glob(f"{root}/recipes/trep_r_*.yaml")) + [f"{root}/recipes/panda_pinv_sc.yaml"]
for r in recipes:
    best = float("inf")
    for _ in range(repeat):
        exp = build_experiment(load_recipe(r))
        c = time.process_time()
        simulate(exp)
        best = min(best, time.process_time() - c)
    print(os.path.basename(r), best, flush=True)
"""


def run_tree(tree: Path, repeat: int) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(tree), str(repeat)],
        env=env, cwd=tree, capture_output=True, text=True, check=True,
    )  # fmt: skip
    return {name: float(t) for name, t in (line.split() for line in out.stdout.splitlines())}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("trees", nargs="+", type=Path, help="source trees; the first is the reference")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args()
    trees = [t.resolve() for t in a.trees]
    best = collections.defaultdict(dict)
    for i in range(a.rounds):
        for tree in trees:
            for name, t in run_tree(tree, a.repeat).items():
                best[name][tree] = min(t, best[name].get(tree, float("inf")))
            print(f"round {i + 1}: {tree} done", file=sys.stderr)
    head = " | ".join(str(t) for t in trees)
    print(f"| recipe | {head} | ratio to the first |")
    print("|---" * (len(trees) + 2) + "|")
    for name, times in best.items():
        cells = " | ".join(f"{times[t]:.3f}" for t in trees)
        ratios = ", ".join(f"{times[t] / times[trees[0]]:.3f}" for t in trees[1:])
        print(f"| {name} | {cells} | {ratios} |")


if __name__ == "__main__":
    main()
