"""Regenerate the README's results tables, every run checked for convergence.

Runs every TREP-R recipe (as command 1 of the README does) and the
``compare`` section of each arm recipe, each with the convergence check on
(:mod:`trep_pin.convergence`), and writes the two tables between their
markers in ``README.md``:

* ``<!-- results:begin -->`` ... ``<!-- results:end -->``: the table
  ``trep-pin run recipes/trep_r_*.yaml --check-convergence`` prints;
* ``<!-- arms:begin -->`` ... ``<!-- arms:end -->``: one row per arm and
  resolver, and each arm's ``compare.png`` copied to
  ``docs/figures/<arm>_compare.png``.

Every figure is that of a run whose status and warnings are in the same row
(``not_converged`` among them where the figure moves with the step).  The
runs go to ``runs/tables/`` (replaced).  Needs the ``robots`` extra for the
real arms.  Usage, from the repository root::

    .venv/bin/python docs/tables.py [--no-write]
"""

from __future__ import annotations

import argparse
import re
import shutil
import sys
import time
import warnings
from pathlib import Path

from trep_pin.compare import compare, recipe_resolvers, run_labels, with_resolver
from trep_pin.compare.comparison import run_each
from trep_pin.job import run_recipe, simulate_recipe
from trep_pin.outputs import summary_table
from trep_pin.recipe import build_experiment, load_recipe
from trep_pin.validity import status_label

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "runs" / "tables"
FIGURES = ROOT / "docs" / "figures"
ARMS = {
    "planar_4r": "4R",
    "panda": "Panda",
    "ur5": "UR5",
    "xarm7": "xArm7",
    "z1": "Z1",
    "kinova": "Jaco2",
    "talos": "TALOS",
}


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _g(x: float | None, scale: float = 1e3) -> str:
    """Three significant digits, ``1510`` below 10⁴, ``2.86·10⁶`` from 10⁴ on and
    ``5.56·10⁻⁵`` below 10⁻³; ``–`` for none (mm by default)."""
    if x is None or x != x:
        return "–"
    v = x * scale
    if v == 0 or 1e-3 <= abs(v) < 1e4:
        return f"{float(f'{v:.3g}'):g}"  # not 1.51e+03 from 10³ on
    mantissa, exponent = f"{v:.2e}".split("e")
    return f"{mantissa}·10{str(int(exponent)).translate(_SUPERSCRIPT)}"


def trep_r_table(progress=print, check_convergence: bool = True, write: bool = True) -> str:
    """The TREP-R table; ``write``: the runs' folders in ``runs/tables/`` (else in memory
    only); without ``check_convergence`` no run gets its ``not_converged``."""
    summaries = []
    for path in sorted((ROOT / "recipes").glob("trep_r_*.yaml")):
        progress(f"  {path.stem}")
        recipe = load_recipe(path)
        if write:
            res = run_recipe(recipe, RUNS, recording=False, check_convergence=check_convergence)
            summaries.append(res.summary)
        else:
            summaries.append(simulate_recipe(recipe, check_convergence=check_convergence).summary)
    return summary_table(summaries)


def arm_rows(arm: str, check_convergence: bool = True, write: bool = True) -> list[dict]:
    """The summaries of an arm recipe's ``compare`` runs, labelled (``run``); ``write``: the
    comparison folder in ``runs/tables/`` and its figure in ``docs/figures/``."""
    recipe = load_recipe(ROOT / "recipes" / f"{arm}_pinv_sc.yaml")
    runs = [with_resolver(recipe, spec) for spec in recipe_resolvers(recipe)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the partial-suppression notes
        if not write:
            labels = run_labels(runs)
            done = run_each(runs, [build_experiment(r) for r in runs], labels,
                            check_convergence=check_convergence)  # fmt: skip
            return [{"run": label, **run.summary} for label, run in zip(labels, done)]
        res = compare(runs, RUNS / f"compare-{arm}", check_convergence=check_convergence)
    shutil.copyfile(res.out_dir / "compare.png", FIGURES / f"{arm}_compare.png")
    return res.rows


def arm_table(progress=print, check_convergence: bool = True, write: bool = True, rows=None) -> str:
    """The arms' table (``check_convergence``, ``write``: as :func:`arm_rows`); ``rows``:
    each arm's rows, run already."""
    head = (
        "| arm | run | status | max \\|Δξ\\| | rms Δξ last 2 s | max e | max e_rot [mrad] "
        "| max \\|q̇\\| asked [rad/s] | max \\|q̇\\| sent [rad/s] |"
    )
    lines = [head, "|" + "---|" * 9]
    for arm, shown in ARMS.items():
        progress(f"  {arm}")
        done = rows[arm] if rows is not None else arm_rows(arm, check_convergence, write)
        for i, row in enumerate(done):
            label = status_label(row["status"], row["warnings"])
            if row["status"] != "completed":
                label += f" at {row['t_end']:.2f} s"
            lines.append(
                f"| {shown if i == 0 else ''} | {row['run']} | {label} "
                f"| {_g(row['max_abs_xi'])} | {_g(row['rms_xi_last_2s'])} "
                f"| {_g(row['max_e_track'])} | {_g(row['max_e_rot'])} "
                f"| {_g(row['max_abs_dq_res'], 1.0)} | {_g(row['max_abs_dq_cmd'], 1.0)} |"
            )
    return "\n".join(lines)


def replace_block(text: str, name: str, table: str) -> str:
    pattern = re.compile(rf"(<!-- {name}:begin -->\n).*?(\n<!-- {name}:end -->)", re.S)
    if not pattern.search(text):
        raise SystemExit(f"README.md: no <!-- {name}:begin --> ... <!-- {name}:end --> block")
    return pattern.sub(lambda m: m.group(1) + table + m.group(2), text)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--no-write", action="store_true", help="print the tables only")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    print("TREP-R recipes, each checked for convergence:")
    trep = trep_r_table()
    print("arm recipes (their compare sections), each run checked for convergence:")
    arms = arm_table()
    print(f"\n{trep}\n\n{arms}\n\n({time.perf_counter() - t0:.0f} s)")
    if not args.no_write:
        readme = ROOT / "README.md"
        text = replace_block(readme.read_text(), "results", trep)
        readme.write_text(replace_block(text, "arms", arms))
        print(f"written into {readme}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
