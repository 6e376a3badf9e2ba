"""The paper's experiments on TREP-R, as the shipped recipes run them.

These are the claims the README reports; each run is the full 8 s recipe.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from trep_pin import build_experiment, load_recipe, simulate
from trep_pin.metrics import summarize
from trep_pin.validity import assess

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
    # the QP holds joint 2 on its -150 deg limit for 0.39 s near 4.7-5.1 s and gives up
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


def _rms(tr, a, b):
    m = (tr.t >= a) & (tr.t < b)
    return float(np.sqrt(np.mean(tr.dxi[m, 0] ** 2)))


def test_readme_statements_about_the_trep_r_runs(runs):
    """The figures the README's text gives for each run, to the digits it gives them."""
    readme = (ROOT / "README.md").read_text()
    pinv, sc, cst, ex, qp, user = (runs[k][0] for k in
                                   ("pinv", "pinv_sc", "pinv_sc_constant", "exact", "qp",
                                    "user_resolver"))  # fmt: skip
    # Exp. 1: "slight vibration (1.7 mm)", "closest at 1.8 s, 4.45 mm", diverges "at 6.1 s"
    assert "(1.7 mm)" in readme and "closest at 1.8 s, 4.45 mm" in readme
    assert f"{window(pinv, 0.0, 0.5) * 1e3:.2g}" == "1.7"
    t_ks = pinv.t[np.argmin(pinv.det_JJt)]
    assert f"{t_ks:.1f}" == "1.8" and f"{window(pinv, t_ks - 0.5, t_ks + 0.5) * 1e3:.3g}" == "4.45"
    assert f"{pinv.t[-1]:.1f}" == "6.1"
    # Exp. 2: "0.08 mm RMS over 4–6 s against 14 mm for Exp. 1", "damped to 7 µm by 7.5 s
    # and 1.4 µm at 8 s", "0.52 mm at 1.5–2 s", "1.02 mm, is the start transient at 0.33 s"
    assert "0.08 mm RMS over 4–6 s against\n  14 mm for Exp. 1" in readme
    assert (
        f"{_rms(sc, 4.0, 6.0) * 1e3:.1g}" == "0.08" and f"{_rms(pinv, 4.0, 6.0) * 1e3:.2g}" == "14"
    )
    assert f"{window(sc, 6.0, 8.01) * 1e3:.1g}" == "0.9"
    assert f"{np.abs(sc.dxi[(sc.t >= 7.5), 0]).max() * 1e6:.1g}" == "7"
    assert f"{abs(sc.dxi[-1, 0]) * 1e6:.2g}" == "1.4"
    assert f"{window(sc, 1.5, 2.0) * 1e3:.2g}" == "0.52"
    i = int(np.argmax(np.abs(sc.dxi[:, 0])))
    assert f"{abs(sc.dxi[i, 0]) * 1e3:.3g}" == "1.02" and f"{sc.t[i]:.2f}" == "0.33"
    # constant b_b: "up to 8 mm in the first 2 s", "damped to 0.4 mm by 4.5 s", "diverges at 6.15 s"
    assert f"{window(cst, 0.0, 2.0) * 1e3:.1g}" == "8"
    assert f"{window(cst, 4.0, 4.5) * 1e3:.1g}" == "0.4"
    assert f"{cst.t[-1]:.2f}" == "6.15" and cst.diverged
    # exact: "up to 4·10⁴ rad/s", "3.1 mm at most", "joint 2 touches its −150° limit", 6 µm late
    assert f"{np.nanmax(np.abs(ex.dq_res)):.0e}" == "4e+04"
    assert f"{ex.e_track.max() * 1e3:.2g}" == "3.1"
    assert np.degrees(ex.q[:, 1].min()) == pytest.approx(-150.0, abs=0.1)
    # joint 1 "from 139° up to 184° (pinv), 218° (pinv_sc) and 223° (the transpose resolver)"
    for tr, top in ((pinv, 184), (sc, 218), (user, 223)):
        assert round(np.degrees(tr.q[:, 0].max())) == top
        assert round(np.degrees(tr.q[0, 0])) == 139
    # qp: "holds joint 2 on its −150° limit for 0.39 s near 4.7–5.1 s (`joint_limit`)",
    # "3.3 mm": the warning's seconds, within its 1 mrad band
    assert "for 0.39 s\n  near 4.7–5.1 s (`joint_limit`)" in readme
    (w,) = [w for w in assess(qp) if w.code == "joint_limit"]
    assert f"{w.figures['seconds']['joint2']:.2f}" == "0.39"
    at = qp.q[:, 1] <= qp.robot.q_min[1] + 1e-3
    assert f"{qp.t[at].min():.1f}" == "4.7" and f"{qp.t[at].max():.1f}" == "5.1"
    assert f"{qp.e_track.max() * 1e3:.2g}" == "3.3"
