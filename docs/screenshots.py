"""Regenerate the README's screenshots of the recordings, as the Rerun viewer shows them.

Runs every shipped recipe (``recipes/*.yaml``), the ``compare`` section of
each arm recipe and the comparison of the TREP-R resolvers, and takes a
screenshot of each recording at the end of its timeline with the real viewer,
headless (``rrd-screenshot RUN.rrd OUT.png 1600x1000 end``):

* ``docs/figures/recording_<recipe>.png``: ``runs/screenshots/<recipe>/recording.rrd``;
* ``docs/figures/comparison_<name>.png``: ``runs/screenshots/compare-<name>/comparison.rrd``.

The runs go to ``runs/screenshots/`` (replaced).  Needs the ``robots``
extra for the real arms, and the screenshot tool: ``--tool PATH`` or
``$RRD_SCREENSHOT`` (default ``../shared/tools/rrd-screenshot``), run with
this environment's ``python`` and ``rerun`` first on ``PATH``.  Usage, from
the repository root::

    .venv/bin/python docs/screenshots.py [--only NAME ...] [--tool PATH]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "runs" / "screenshots"
FIGURES = ROOT / "docs" / "figures"
SIZE = "1600x1000"
#: The comparisons: name -> the arguments of ``trep-pin compare``.
COMPARISONS = {
    "trep_r": [f"recipes/trep_r_{r}.yaml" for r in ("pinv", "pinv_sc", "exact", "qp")],
    **{
        arm: [f"recipes/{arm}_pinv_sc.yaml"]
        for arm in ("planar_4r", "panda", "ur5", "xarm7", "z1", "kinova", "talos")
    },
}


def _trep_pin(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "trep_pin", *args], cwd=ROOT, check=True)


def _shoot(tool: str, rrd: Path, png: Path, tries: int = 3) -> None:
    """A screenshot of ``rrd`` at the end of its timeline; again if the (software-rendered)
    viewer timed out."""
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    for attempt in range(1, tries + 1):
        done = subprocess.run([tool, str(rrd), str(png), SIZE, "end"], cwd=ROOT, env=env)
        if done.returncode == 0:
            print(f"  {png.relative_to(ROOT)}")
            return
        print(f"  {png.relative_to(ROOT)}: the viewer failed (try {attempt} of {tries})")
    raise SystemExit(f"no screenshot of {rrd}")


def recordings(tool: str, only: set[str]) -> None:
    """A screenshot of each recipe's recording."""
    for recipe in sorted((ROOT / "recipes").glob("*.yaml")):
        if only and recipe.stem not in only:
            continue
        _trep_pin("run", str(recipe.relative_to(ROOT)), "--out", str(RUNS))
        _shoot(tool, RUNS / recipe.stem / "recording.rrd", FIGURES / f"recording_{recipe.stem}.png")


def comparisons(tool: str, only: set[str]) -> None:
    """A screenshot of each comparison's recording."""
    for name, recipes in COMPARISONS.items():
        if only and name not in only:
            continue
        out = RUNS / f"compare-{name}"
        _trep_pin("compare", *recipes, "--out", str(out))
        _shoot(tool, out / "comparison.rrd", FIGURES / f"comparison_{name}.png")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", nargs="*", default=[], help="recipe stems or comparison names")
    p.add_argument(
        "--tool",
        default=os.environ.get("RRD_SCREENSHOT", str(ROOT.parent / "shared/tools/rrd-screenshot")),
        help="the rrd-screenshot tool",
    )
    args = p.parse_args(argv)
    if not Path(args.tool).is_file():
        p.error(f"{args.tool}: no rrd-screenshot tool (give --tool or $RRD_SCREENSHOT)")
    only = set(args.only)
    if not only and RUNS.exists():
        shutil.rmtree(RUNS)
    RUNS.mkdir(parents=True, exist_ok=True)
    recordings(args.tool, only)
    comparisons(args.tool, only)
    return 0


if __name__ == "__main__":
    sys.exit(main())
