"""The paper's experiments on TREP-R, as the shipped recipes run them.

These are the claims the README reports; each run is the full 8 s recipe.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from trep_pin import build_experiment, load_recipe, simulate
from trep_pin.metrics import summarize

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in ("pinv", "pinv_sc", "pinv_sc_constant", "exact", "qp", "user_resolver"):
        tr = simulate(build_experiment(load_recipe(ROOT / "recipes" / f"trep_r_{name}.yaml")))
        out[name] = (tr, summarize(tr))
    return out


def window(tr, a, b):
    m = (tr.t >= a) & (tr.t < b)
    return np.abs(tr.dxi[m, 0]).max()


def test_exp1_pinv_does_not_suppress(runs):
    tr, s = runs["pinv"]
    # grows through the approach to the kinematic singularity (closest at ~1.8 s) ...
    assert np.argmin(tr.det_JJt) * 1e-3 == pytest.approx(1.8, abs=0.3)
    assert window(tr, 1.5, 2.0) > 2 * window(tr, 0.0, 0.5)
    # ... and is never suppressed: late vibration is larger than early
    assert window(tr, 4.5, 5.0) > 2 * window(tr, 1.5, 2.0)
    assert s.rms_xi_last_2s > 5e-3


def test_exp2_pinv_sc_suppresses_through_the_algorithmic_singularity(runs):
    tr, s = runs["pinv_sc"]
    assert tr.completed
    assert s.det_Jvs_sign_changes >= 1  # the algorithmic singularity is crossed
    first_crossing = tr.t[np.nonzero(np.diff(np.sign(tr.det_Jvs)))[0][0]]
    assert first_crossing < 0.5
    # deflects near the kinematic singularity, then is suppressed
    assert window(tr, 1.5, 2.0) > 2 * window(tr, 4.0, 5.5)
    assert s.max_abs_xi < 2e-3 and s.rms_xi_last_2s < 0.3e-3
    assert s.max_e_track < 2e-3
    pinv = runs["pinv"][1]
    assert s.rms_xi_last_2s < pinv.rms_xi_last_2s / 20


def test_exact_destabilises_near_the_algorithmic_singularity(runs):
    """The exact law asks for 1e4-1e5 rad/s next to the algorithmic singularity at the
    start; the joint-limit guard sends at most the 6 rad/s limit, keeping the path, so
    the run completes (without the guard, below, the tip leaves the path by cm)."""
    tr, s = runs["exact"]
    early = tr.t < 1.5
    vmax = tr.robot.dq_max
    assert np.nanmax(np.abs(tr.dq_res[early])) > 100 * vmax.max()  # the law's own command
    assert np.all(np.abs(tr.dq_cmd[:-1]) <= vmax + 1e-12)  # what the servos got
    assert tr.limited[early].any(axis=1).sum() > 100  # the guard acted, many times
    assert np.abs(tr.det_Jvs[early]).min() < 1e-6  # it sits on the singularity
    assert tr.completed and s.max_e_track < 5e-3
    # away from the singularity it damps exactly (3 um late RMS)
    assert s.rms_xi_last_2s < 20e-6


def test_exact_without_the_guard_leaves_the_path():
    recipe = load_recipe(ROOT / "recipes" / "trep_r_exact.yaml").with_overrides(
        {"resolver.joint_limits": False, "simulation.duration": 1.5}
    )
    tr = simulate(build_experiment(recipe))
    assert np.nanmax(np.abs(tr.dq_cmd)) > 100 * tr.robot.dq_max.max()
    assert tr.e_track.max() > 0.02  # the tip leaves the path by centimetres


def test_constant_b_b_pumps_where_det_Jvs_changes_sign(runs):
    tr, s = runs["pinv_sc_constant"]
    assert s.det_Jvs_sign_changes > 1
    assert tr.diverged  # documented in the README: the paper's constant b_b fails here


@pytest.mark.parametrize("name", ["qp", "user_resolver"])
def test_other_suppressors(runs, name):
    tr, s = runs[name]
    assert tr.completed
    assert s.rms_xi_last_2s < 0.2e-3
    # the QP holds joint 2 on its -150 deg limit for 0.44 s near 4.6-5.1 s and gives up
    # some tracking there (3.3 mm); elsewhere it tracks within 1.2 mm
    at = (tr.q <= tr.robot.q_min + 1e-3) | (tr.q >= tr.robot.q_max - 1e-3)
    near = np.convolve(at.any(axis=1), np.ones(601), mode="same") > 0  # within 0.3 s
    assert bool(near.any()) == (name == "qp")
    assert tr.e_track[~near].max() < (1.2e-3 if name == "qp" else 2.1e-3)
    assert s.max_e_track < 5e-3


def test_no_joint_leaves_its_limits(runs):
    """In every TREP-R run every joint stays within its URDF limits (the guard keeps a
    0.5 mrad margin; the end stops are never touched)."""
    for name, (tr, _) in runs.items():
        r = tr.robot
        assert np.all(tr.q <= r.q_max) and np.all(tr.q >= r.q_min), name
        assert not tr.in_contact.any(), name


def readme_table(begin: str = "<!-- results:begin -->") -> list[dict[str, str]]:
    """The rows of one of the README's generated tables, cells by column heading."""
    text = (ROOT / "README.md").read_text()
    block = text.split(begin)[1].split("<!-- ")[0].strip().splitlines()
    split = [[c.strip() for c in line.strip().strip("|").split(" | ")] for line in block]
    return [dict(zip(split[0], row)) for row in split[2:]]


FIGURES = {  # README column -> (summary figure, convergence tolerance key, scale)
    "max \\|Δξ\\| [mm]": ("max_abs_xi", "max_abs_xi", 1e-3),
    "rms Δξ last 2 s [mm]": ("rms_xi_last_2s", "rms_xi_last_2s", 1e-3),
    "max e [mm]": ("max_e_track", "max_e_track", 1e-3),
    "rms e [mm]": ("rms_e_track", "max_e_track", 1e-3),
    "t_end [s]": ("t_end", "t_end", 1.0),
}


@pytest.mark.parametrize("name", ["pinv", "pinv_sc", "pinv_sc_constant", "qp", "user_resolver"])
def test_figures_within_the_integration_error_of_the_readme(runs, name):
    """Two-sided bounds on each figure of the README's table.

    The tolerance of a figure is the convergence check's (``validity.convergence``:
    2 % for the peaks and the end time, 10 % for the late RMS): what may move between the
    default step and the RK4 reference without the run being flagged (measured: within
    0.3 % for these recipes), plus the 0.5 % of the table's three digits. A figure
    outside moved by more than the integration error allows: the physics or a figure's
    definition changed. (``trep_r_exact`` is not converged and is not bounded here.)
    """
    tr, s = runs[name]
    recipe = load_recipe(ROOT / "recipes" / f"trep_r_{name}.yaml")
    tol = recipe.data["validity"]["convergence"]
    row = next(r for r in readme_table() if r["recipe"] == f"trep_r_{name}")
    for column, (figure, key, scale) in FIGURES.items():
        readme = float(row[column]) * scale
        value = getattr(s, figure)
        rel = tol[key] + 5e-3
        assert readme * (1 - rel) <= value <= readme * (1 + rel), (column, value, readme)
    assert s.det_Jvs_sign_changes == int(row["AS sign changes"])
    assert float(row["max \\|q̇_cmd\\| [rad/s]"]) == pytest.approx(s.max_abs_dq_cmd, rel=5e-3)
