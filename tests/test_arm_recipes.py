"""The arm recipes: pinv, pinv_sc, exact and qp on a path near a kinematic singularity.

Each arm recipe lists the four resolvers in its ``compare.resolvers``
section (what ``trep-pin compare RECIPE`` runs).  Every recipe's path
passes near a kinematic singularity (full stretch); the tests assert what
the README reports:

* ``pinv_sc`` and ``qp`` reduce the base vibration against ``pinv`` alone,
  overall and over the last 2 s, and track at least as well;
* ``exact`` (:math:`J_{vs}^{-1}`) cancels the vibration while its commands
  stay within the joint speed limits, and its commands are unbounded near
  the singularities (the reason for the singularity-consistent form); the
  joint-limit guard cuts them to the limits, the run completes, but on the
  7-joint arms and the UR5 the tip leaves the path (``tracking_lost``).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PANDA_URI, ROOT, compare_runs, robot_data_file

from trep_pin.compare import recipe_resolvers
from trep_pin.metrics import summarize
from trep_pin.recipe import load_recipe
from trep_pin.validity import assess

#: arm -> an example-robot-data file it needs (None: a URDF of robots/)
ARMS = {
    "planar_4r": None,
    "panda": PANDA_URI,
    "ur5": "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf",
    "xarm7": "package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf",
}


@pytest.fixture(scope="module", params=list(ARMS))
def runs(request):
    """The recipe's four runs: {resolver name: trajectory}."""
    if ARMS[request.param] is not None:
        robot_data_file(ARMS[request.param])
    recipe = load_recipe(ROOT / "recipes" / f"{request.param}_pinv_sc.yaml")
    specs = recipe_resolvers(recipe)
    assert [s.name for s in specs] == ["pinv", "pinv_sc", "exact", "qp"]
    runs = compare_runs(request.param)  # shared with tests/test_readme_tables.py
    out = {spec.name: run.trajectory for spec, (_, run) in zip(specs, runs, strict=True)}
    out["arm"] = request.param
    return out


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(np.square(x), axis=1))))


def test_path_passes_near_a_kinematic_singularity(runs):
    """det(J J^T) drops to under a third of its start value on the way (full stretch)."""
    for name in ("pinv_sc", "qp"):
        tr = runs[name]
        assert np.min(tr.det_JJt[: tr.count]) < 0.33 * tr.det_JJt[0], name


def test_pinv_alone_vibrates(runs):
    s = summarize(runs["pinv"])
    # at least 1 cm (10 mrad for the xArm7's tilting base) at some time
    assert s.max_abs_xi > 0.01


def test_pinv_sc_reduces_vibration_against_pinv(runs):
    pinv, sc = summarize(runs["pinv"]), summarize(runs["pinv_sc"])
    assert runs["pinv_sc"].completed
    assert sc.max_abs_xi < 0.3 * pinv.max_abs_xi
    assert sc.rms_xi_last_2s < 0.01 * pinv.rms_xi_last_2s
    assert sc.max_e_track < pinv.max_e_track


def test_qp_reduces_vibration_against_pinv(runs):
    pinv, qp = summarize(runs["pinv"]), summarize(runs["qp"])
    assert runs["qp"].completed
    assert qp.max_abs_xi < 0.5 * pinv.max_abs_xi
    assert qp.rms_xi_last_2s < 0.25 * pinv.rms_xi_last_2s
    assert qp.max_e_track < pinv.max_e_track


def test_the_defaults_cut_the_late_vibration_tenfold_and_keep_the_path(runs):
    """The recipes give ``pinv_sc`` and ``qp`` no ``lam``, ``w_vs`` or ``epsilon``: the
    scale-free defaults (trep_pin.resolvers.scales) cut the late RMS deflection at least
    10x against ``pinv``, tracking within 5 mm (orientation 0.01 rad), no saturation."""
    recipe = load_recipe(ROOT / "recipes" / f"{runs['arm']}_pinv_sc.yaml")
    scaled = ("lam", "w_vs", "epsilon", "lam_rel", "epsilon_rel")
    assert not set(recipe.data["resolver"]["params"] or {}) & set(scaled)
    assert all(not set(s.params or {}) & set(scaled) for s in recipe_resolvers(recipe))
    pinv = summarize(runs["pinv"])
    for name in ("pinv_sc", "qp"):
        tr, s = runs[name], summarize(runs[name])
        assert tr.completed, name
        assert s.rms_xi_last_2s < 0.1 * pinv.rms_xi_last_2s, name
        assert s.max_e_track < 5e-3, name
        assert not s.max_e_rot > 0.01, name  # nan without orientation axes
        codes = {w.code for w in assess(tr)}
        assert not codes & {"command_saturated", "torque_saturated", "tracking_lost"}, name


def test_exact_cancels_vibration_until_its_commands_saturate(runs):
    """J_vs^-1 meets eq. (7) exactly, as long as the joints can follow its commands."""
    exact, pinv = runs["exact"], runs["pinv"]
    n = min(exact.count, pinv.count)
    over = (np.abs(exact.dq_res[:n]) > exact.robot.dq_max).any(axis=1)
    end = int(np.argmax(over)) if over.any() else n
    if runs["arm"] == "planar_4r":
        # the start is next to an algorithmic singularity: the commands saturate at once
        assert end <= 5
        return
    assert exact.t[end] > 0.5  # a stretch of the path long enough to mean something
    # measured: 0.3 % (Panda), 0.7 % (UR5), 2.3 % (xArm7, its tilting base under gravity;
    # 2.27 % with RK4 at 32 sub-steps too: the first-order step gave 1.7 %)
    bound = 0.03
    assert _rms(exact.dxi[:end]) < bound * _rms(pinv.dxi[:end])


def test_exact_commands_are_unbounded_near_singularities(runs):
    """Where det J_vs (or the measure) nears zero the exact solution asks for huge speeds;
    the guard sends at most the velocity limits, and where that cannot keep the path
    the run says so (measured: 58 mm Panda, 28 mm UR5, 76 mm xArm7; the 4R keeps it)."""
    tr = runs["exact"]
    exact, sc = summarize(tr), summarize(runs["pinv_sc"])
    assert exact.max_abs_dq_res > 100 * sc.max_abs_dq_res
    vmax = np.where(tr.robot.dq_max > 0, tr.robot.dq_max, np.inf)
    assert np.all(np.abs(tr.dq_cmd[:-1]) <= vmax + 1e-12)
    codes = [w.code for w in assess(tr)]
    assert "command_saturated" in codes
    if runs["arm"] == "planar_4r":
        assert tr.completed and exact.max_e_track < 5e-3
    else:
        assert exact.max_e_track > 5 * sc.max_e_track
        assert "tracking_lost" in codes


def test_no_joint_leaves_its_limits(runs):
    for name in ("pinv", "pinv_sc", "exact", "qp"):
        tr = runs[name]
        r = tr.robot
        assert np.all(tr.q <= r.q_max) and np.all(tr.q >= r.q_min), name
        assert not tr.in_contact.any(), name
