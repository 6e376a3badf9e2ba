"""What is computed after a run, checked independently of the code that computes it.

Two shipped recipes run once (``trep_r_pinv_sc``: completed, one sign change of
``det J_vs``; ``trep_r_pinv_sc_constant``: diverged at 6.15 s, 14 sign
changes); their ``timeseries.csv`` is read back with the ``csv`` module and
every figure of ``summary.json`` is recomputed from it with plain NumPy
(windows, sign changes, maxima), each CSV column is checked by name against
the trajectory and against an independent source (the tip position from the
forward kinematics of the recorded joints, the reference from the path), and
the printed table against the summaries.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from trep_pin.job import run_recipe
from trep_pin.outputs import summary_table
from trep_pin.recipe import load_recipe

ROOT = Path(__file__).resolve().parents[1]
#: CSV cells are written with 9 significant digits.
CSV_REL = 5e-9


@pytest.fixture(scope="module", params=["trep_r_pinv_sc", "trep_r_pinv_sc_constant"])
def run(request, tmp_path_factory):
    recipe = load_recipe(ROOT / "recipes" / f"{request.param}.yaml")
    res = run_recipe(recipe, tmp_path_factory.mktemp("runs"), recording=False)
    with (res.out_dir / "timeseries.csv").open(newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    cols = {
        name: np.array([float(r[i]) if r[i] != "" else np.nan for r in body])
        for i, name in enumerate(header)
    }
    summary = json.loads((res.out_dir / "summary.json").read_text())
    return res, header, cols, summary


def close(a, b, rel=CSV_REL, abs_=0.0):
    return np.allclose(a, b, rtol=rel, atol=abs_, equal_nan=True)


def test_header_names_every_column_in_the_documented_order(run):
    res, header, _, _ = run
    r = res.trajectory.robot
    expected = ["t", "xi_base_x", "xi_rate_base_x", "xi_eq_base_x"]
    for prefix in ("q", "dq", "dq_cmd", "dq_res", "tau"):
        expected += [f"{prefix}_{j}" for j in ("joint1", "joint2", "joint3")]
    expected += ["p_x", "p_y", "pd_x", "pd_y", "e_track", "det_JJt", "det_Jvs", "as_measure"]
    assert r.arm_joints == ("joint1", "joint2", "joint3")
    assert header[: len(expected)] == expected
    assert all(name.startswith("diag_") for name in header[len(expected) :])
    assert "diag_limit_scale" in header and "diag_b_b" in header


def test_columns_by_name_are_the_trajectory(run):
    res, _, cols, _ = run
    tr = res.trajectory
    assert cols["t"].size == tr.count
    by_name = {
        "t": tr.t, "xi_base_x": tr.xi[:, 0], "xi_rate_base_x": tr.xi_rate[:, 0],
        "xi_eq_base_x": tr.xi_eq[:, 0], "e_track": tr.e_track, "det_JJt": tr.det_JJt,
        "det_Jvs": tr.det_Jvs, "as_measure": tr.as_measure,
        "p_x": tr.p[:, 0], "p_y": tr.p[:, 1], "pd_x": tr.pd[:, 0], "pd_y": tr.pd[:, 1],
    }  # fmt: skip
    for i, j in enumerate(tr.robot.arm_joints):
        for prefix, arr in (("q", tr.q), ("dq", tr.dq), ("dq_cmd", tr.dq_cmd),
                            ("dq_res", tr.dq_res), ("tau", tr.tau)):  # fmt: skip
            by_name[f"{prefix}_{j}"] = arr[:, i]
    for name, values in tr.diagnostics.items():
        by_name[f"diag_{name}"] = values
    assert set(by_name) == set(cols)
    for name, values in by_name.items():
        assert close(cols[name], values, abs_=1e-300), name


def test_tip_and_reference_columns_from_independent_sources(run):
    """``p_*`` is the tip of the recorded ``xi``, ``q`` (forward kinematics), ``pd_*`` the
    path at the recorded ``t``; ``e_track`` their distance."""
    res, _, cols, _ = run
    robot, path = res.trajectory.robot, res.experiment.path
    rows = np.linspace(0, cols["t"].size - 1, 25).astype(int)
    for i in rows:
        xi = np.array([cols["xi_base_x"][i]])
        q = np.array([cols[f"q_joint{j}"][i] for j in (1, 2, 3)])
        p = robot.tip_position(xi, q)
        assert close([cols["p_x"][i], cols["p_y"][i]], p, rel=1e-7, abs_=1e-9), i
        pd = path.sample(cols["t"][i])[0]
        assert close([cols["pd_x"][i], cols["pd_y"][i]], pd, rel=1e-7, abs_=1e-9), i
    e = np.hypot(cols["pd_x"] - cols["p_x"], cols["pd_y"] - cols["p_y"])
    assert close(cols["e_track"], e, rel=0.0, abs_=3e-9)  # 9 digits of p ~ 0.3 m
    # the desired tip starts where the tip is and runs the circle: the first row's error is 0
    assert cols["e_track"][0] < 1e-9


def _sign_changes(x: np.ndarray) -> int:
    """Sign changes, counted here with a loop of its own (zeros and nan skipped)."""
    count, last = 0, 0.0
    for v in x:
        if not np.isfinite(v) or v == 0.0:
            continue
        if last != 0.0 and (v > 0) != (last > 0):
            count += 1
        last = v
    return count


def test_summary_figures_recomputed_from_the_csv(run):
    res, _, cols, s = run
    t = cols["t"]
    defl = np.abs(cols["xi_base_x"] - cols["xi_eq_base_x"])
    late = defl[t > t[-1] - 2.0 + 1e-9]
    # the late window is the last 2 s of 1 ms rows: (t_end - 2 s, t_end]
    assert late.size == 2000
    cmd = np.abs(np.column_stack([cols[f"dq_cmd_joint{j}"] for j in (1, 2, 3)]))[:-1]
    res_ = np.abs(np.column_stack([cols[f"dq_res_joint{j}"] for j in (1, 2, 3)]))[:-1]
    assert np.isnan(cmd).sum() == 0 and np.isnan(cols["dq_cmd_joint1"][-1])  # final state
    expected = {
        "t_end": t[-1],
        "steps": t.size,
        "max_abs_xi": defl.max(),
        "rms_xi_last_2s": math.sqrt(np.mean(late**2)),
        "max_e_track": cols["e_track"].max(),
        "rms_e_track": math.sqrt(np.mean(cols["e_track"] ** 2)),
        "min_det_JJt": cols["det_JJt"].min(),
        "min_as_measure": cols["as_measure"].min(),
        "max_abs_dq_cmd": cmd.max(),
        "max_abs_dq_res": res_.max(),
        "saturated_fraction": np.mean((res_ > 6.0).any(axis=1)),
    }
    for name, value in expected.items():
        assert s[name] == pytest.approx(value, rel=1e-6, abs=1e-12), name
    assert s["det_Jvs_sign_changes"] == _sign_changes(cols["det_Jvs"])
    assert s["max_e_rot"] is None and s["rms_e_rot"] is None  # no orientation axes
    assert s["deflection_unit"] == "m"


def test_the_figures_of_the_two_runs_are_the_readme_s(run):
    """The sign changes and how each run ended, as the README's table says."""
    res, _, cols, s = run
    if res.trajectory.completed:
        assert s["det_Jvs_sign_changes"] == 1 and s["t_end"] == pytest.approx(8.0)
        # the sign change at 0.125 s (README, Exp. 2)
        t, d = cols["t"], cols["det_Jvs"]
        k = np.flatnonzero(np.sign(d[1:]) != np.sign(d[:-1]))
        assert k.size == 1 and 0.124 <= t[k[0] + 1] <= 0.126
    else:
        assert s["status"] == "diverged" and s["det_Jvs_sign_changes"] == 14
        assert f"{s['t_end']:.2f}" == "6.15"
        assert s["max_abs_xi"] > 0.05  # it stopped where the deflection left the beam's range


def test_printed_table_row_is_the_summary(run):
    _, _, _, s = run
    row = summary_table([s]).splitlines()[2]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[0] == s["recipe"] and cells[3] == f"{s['t_end']:.2f}"
    for cell, key in zip(cells[4:8], ("max_abs_xi", "rms_xi_last_2s", "max_e_track",
                                     "rms_e_track")):  # fmt: skip
        assert float(cell) == pytest.approx(s[key] * 1e3, rel=5e-3), key
    assert int(cells[8]) == s["det_Jvs_sign_changes"]
    assert float(cells[9]) == pytest.approx(s["max_abs_dq_cmd"], rel=5e-3)
