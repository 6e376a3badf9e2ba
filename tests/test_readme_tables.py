"""The README's results tables, regenerated and compared with the text.

``docs/tables.py`` writes both tables with every run checked for convergence,
which takes minutes: the RK4 reference of each run at 11 to 39 sub-steps per
control period costs 5–40× the run.  Here every run is simulated as the table
says (the same recipes, resolvers and code) without that check and the tables
must equal the README's, cell by cell, but for the ``not_converged`` codes the
check adds: those are asserted to be exactly the rows the README explains (the
``exact`` resolver's but on the Jaco2, and ``pinv`` on TALOS) (tests/test_convergence.py checks the check itself).
A change that moves a figure must update the README in the same commit
(``docs/tables.py``).
"""

from __future__ import annotations

import importlib.util
import re

import pytest
from conftest import ROOT, compare_runs, robot_data_file

spec = importlib.util.spec_from_file_location("tables", ROOT / "docs" / "tables.py")
tables = importlib.util.module_from_spec(spec)
spec.loader.exec_module(tables)


def readme_block(name: str) -> str:
    text = (ROOT / "README.md").read_text()
    match = re.search(rf"<!-- {name}:begin -->\n(.*?)\n<!-- {name}:end -->", text, re.S)
    assert match, name
    return match.group(1)


def without_not_converged(table: str) -> tuple[str, list[str]]:
    """The table with ``not_converged`` taken out of the status cells, and the runs it was in."""
    rows = []
    for line in table.splitlines():
        if "not_converged" in line:
            rows.append([c.strip() for c in line.strip("|").split("|")][1])
    table = table.replace(", not_converged)", ")").replace(" (not_converged)", "")
    return table, rows


def quiet(*args):
    pass


def test_trep_r_table_is_the_readme_s():
    text, not_converged = without_not_converged(readme_block("results"))
    assert not_converged == ["Exact"]  # the resolver column of trep_r_exact's row
    assert tables.trep_r_table(quiet, check_convergence=False, write=False) == text


@pytest.fixture(scope="module")
def arm_rows():
    """Each arm recipe's compare runs, as the table shows them: {arm: [row, ...]}."""
    for uri in ("panda_description/urdf/panda.urdf", "ur_description/urdf/ur5_robot.urdf",
                "xarm_description/urdf/xarm7.urdf", "z1_description/urdf/z1.urdf",
                "kinova_description/robots/kinova.urdf",
                "talos_data/robots/talos_reduced.urdf"):  # fmt: skip
        robot_data_file(f"package://example-robot-data/robots/{uri}")
    return {
        arm: [{"run": label, **run.summary} for label, run in compare_runs(arm)]
        for arm in tables.ARMS
    }  # the runs tests/test_arm_recipes.py checks


def test_arm_table_is_the_readme_s(arm_rows):
    text, not_converged = without_not_converged(readme_block("arms"))
    # the exact resolver's rows but the Jaco2's, and pinv's on TALOS (the Z1's converged once
    # a period with a torque held at its limit took a finer step)
    assert not_converged == ["exact"] * 5 + ["pinv", "exact"]
    generated = tables.arm_table(quiet, rows=arm_rows).splitlines()
    for line, expected in zip(generated, text.splitlines(), strict=True):
        assert line == expected


def ratios(arm_rows, resolver: str, figure: str) -> dict[str, float]:
    """pinv's figure over the resolver's, per arm."""
    out = {}
    for arm, rows in arm_rows.items():
        by = {row["run"].split("(")[0]: row for row in rows}
        out[arm] = by["pinv"][figure] / by[resolver][figure]
    return out


def test_readme_statements_about_the_arm_runs(arm_rows):
    """ "pinv_sc cuts the largest deflection by 41 (Z1) to 106 (Panda) times and the late
    vibration by 230 (4R) to 100 000 (xArm7) times ... a clean result on every arm"; qp "the
    largest deflection 41 (Z1) to 107 (Panda) times smaller, the late vibration 150 (4R) to
    100 000 (xArm7) times, tracking within 1.2 mm, a clean result on every arm"; every run
    completes ("no run diverges")."""
    for resolver, peaks, lates in (
        ("pinv_sc", (40.5, 41.5, 105.5, 106.5), (230.0, 235.0)),  # what rounds to the text's
        ("qp", (40.5, 41.5, 106.5, 107.5), (150.0, 152.0)),
    ):
        peak = ratios(arm_rows, resolver, "max_abs_xi")
        assert min(peak, key=peak.get) == "z1" and peaks[0] <= peak["z1"] < peaks[1]
        assert max(peak, key=peak.get) == "panda" and peaks[2] <= peak["panda"] < peaks[3]
        late = ratios(arm_rows, resolver, "rms_xi_last_2s")
        assert min(late, key=late.get) == "planar_4r" and lates[0] <= late["planar_4r"] < lates[1]
        assert max(late, key=late.get) == "xarm7" and 1e5 <= late["xarm7"] < 1.2e5
    for rows in arm_rows.values():
        assert all(row["status"] == "completed" for row in rows)
        for name in ("pinv_sc", "qp"):
            row = next(row for row in rows if row["run"].startswith(name))
            assert row["warnings"] == [] and row["max_e_track"] < 1.2e-3, name


def test_readme_statements_about_the_vertical_arm():
    """ "pinv diverges at 6.08 s; pinv_sc completes, a clean result, with 1.00 mm at most and
    0.241 mm late RMS"."""
    from trep_pin.compare import ResolverSpec, with_resolver
    from trep_pin.job import simulate_recipe
    from trep_pin.recipe import load_recipe

    recipe = load_recipe(ROOT / "recipes" / "vertical_3r_pinv_sc.yaml")
    pinv = simulate_recipe(with_resolver(recipe, ResolverSpec("pinv"))).summary
    assert pinv["status"] == "diverged" and f"{pinv['t_end']:.2f}" == "6.08"
    sc = simulate_recipe(recipe).summary
    assert sc["status"] == "completed" and sc["warnings"] == []
    assert f"{sc['max_abs_xi'] * 1e3:.2f}" == "1.00"
    assert f"{sc['rms_xi_last_2s'] * 1e3:.3g}" == "0.241"


@pytest.mark.parametrize("name", ["results", "arms"])
def test_the_tables_are_between_their_markers_once(name):
    text = (ROOT / "README.md").read_text()
    assert text.count(f"<!-- {name}:begin -->") == text.count(f"<!-- {name}:end -->") == 1
