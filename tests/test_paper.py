"""The paper's experiments on TREP-R, as the shipped recipes run them.

These are the claims the README reports; each run is the full 8 s recipe,
without the joint-limit guard (``resolver.joint_limits: false``): the paper's
experiments have no joint limits.  ``tests/test_limits.py`` runs them with it.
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
        recipe = load_recipe(ROOT / "recipes" / f"trep_r_{name}.yaml")
        tr = simulate(build_experiment(recipe.with_overrides({"resolver.joint_limits": False})))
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
    assert s["rms_xi_last_2s"] > 5e-3


def test_exp2_pinv_sc_suppresses_through_the_algorithmic_singularity(runs):
    tr, s = runs["pinv_sc"]
    assert tr.completed
    assert s["det_Jvs_sign_changes"] >= 1  # the algorithmic singularity is crossed
    first_crossing = tr.t[np.nonzero(np.diff(np.sign(tr.det_Jvs)))[0][0]]
    assert first_crossing < 0.5
    # deflects near the kinematic singularity, then is suppressed
    assert window(tr, 1.5, 2.0) > 2 * window(tr, 4.0, 5.5)
    assert s["max_abs_xi"] < 2e-3 and s["rms_xi_last_2s"] < 0.3e-3
    assert s["max_e_track"] < 2e-3
    pinv = runs["pinv"][1]
    assert s["rms_xi_last_2s"] < pinv["rms_xi_last_2s"] / 20


def test_exact_destabilises_near_the_algorithmic_singularity(runs):
    tr, s = runs["exact"]
    early = tr.t < 1.5
    vmax = tr.robot.dq_max
    assert np.nanmax(np.abs(tr.dq_cmd[early])) > 100 * vmax.max()
    assert np.abs(tr.det_Jvs[early]).min() < 1e-6  # it sits on the singularity
    assert tr.e_track[early].max() > 0.02  # the tip leaves the path by centimetres
    # away from the singularity it tracks and damps exactly
    late = tr.t > 3.0
    assert tr.e_track[late].max() < 1e-3


def test_constant_b_b_pumps_where_det_Jvs_changes_sign(runs):
    tr, s = runs["pinv_sc_constant"]
    assert s["det_Jvs_sign_changes"] > 1
    assert tr.diverged  # documented in the README: the paper's constant b_b fails here


@pytest.mark.parametrize("name", ["qp", "user_resolver"])
def test_other_suppressors(runs, name):
    tr, s = runs[name]
    assert tr.completed
    assert s["rms_xi_last_2s"] < 0.2e-3 and s["max_e_track"] < 3e-3
