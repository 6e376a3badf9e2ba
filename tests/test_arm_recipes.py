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
  7-joint arms, the UR5, the Z1 and TALOS the tip leaves the path
  (``tracking_lost``), and on the Z1 joints reach their end stops (TALOS's their
  limits' band: ``joint_limit``).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PANDA_URI, ROOT, compare_runs, robot_data_file

from trep_pin.compare import recipe_resolvers
from trep_pin.metrics import summarize
from trep_pin.preview import NEAR_KINEMATIC
from trep_pin.recipe import load_recipe
from trep_pin.validity import assess

#: arm -> an example-robot-data file it needs (None: a URDF of robots/)
ARMS = {
    "planar_4r": None,
    "panda": PANDA_URI,
    "ur5": "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf",
    "xarm7": "package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf",
    "z1": "package://example-robot-data/robots/z1_description/urdf/z1.urdf",
    "kinova": "package://example-robot-data/robots/kinova_description/robots/kinova.urdf",
    "talos": "package://example-robot-data/robots/talos_data/robots/talos_reduced.urdf",
}
#: Arms on which ``exact`` asks for more than the speed limits before pinv's vibration has
#: built up: its commands pass the limits within this time [s] (the 4R's start is next to an
#: algorithmic singularity; TALOS's exact law cancels the tracking motion's momentum too).
EXACT_SATURATES_AT_ONCE = {"planar_4r": 0.005, "talos": 0.5}
#: Arms on which the guard's cut ``exact`` keeps the path (the others: ``tracking_lost``).
EXACT_KEEPS_THE_PATH = {"planar_4r", "kinova"}
#: Arms on which ``exact`` drives joints onto their end stops (``joint_limit``; TALOS did too
#: while its periods with a torque held at the limit were integrated at the coarse step).
EXACT_ON_END_STOPS = {"z1"}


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
    """sigma_min / sigma_max of J, the scale-free measure ``trep-pin preview`` warns on, falls
    below its threshold 0.1 on the way (full stretch; measured 0.020 Panda to 0.082 Jaco2),
    from half (Jaco2) to a thirteenth (Z1) of its start value (every 10 ms of the run)."""
    for name in ("pinv_sc", "qp"):
        tr = runs[name]
        ratio = [_inverse_condition(tr, i) for i in range(0, tr.count, 10)]
        assert min(ratio) < NEAR_KINEMATIC, name
        assert min(ratio) < 0.55 * ratio[0], name


def _inverse_condition(tr, i: int) -> float:
    s = np.linalg.svd(tr.robot.kinematics(tr.xi[i], tr.q[i]).J, compute_uv=False)
    return float(s[-1] / s[0])


def test_pinv_alone_vibrates(runs):
    s = summarize(runs["pinv"])
    # at least 1 cm (10 mrad for the tilting bases of the xArm7 and Z1, TALOS's torso)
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
    if runs["arm"] in EXACT_SATURATES_AT_ONCE:
        assert exact.t[end] < EXACT_SATURATES_AT_ONCE[runs["arm"]]  # measured 4R 1 ms, TALOS 0.36 s
        return
    assert exact.t[end] > 0.5  # a stretch of the path long enough to mean something
    # measured: 0.3 % (Panda), 0.7 % (UR5), 2.3 % (xArm7, its tilting base under gravity;
    # 2.27 % with RK4 at 32 sub-steps too: the first-order step gave 1.7 %), 1.7 % (Z1),
    # 0.1 % (Jaco2)
    bound = 0.03
    assert _rms(exact.dxi[:end]) < bound * _rms(pinv.dxi[:end])


def test_exact_commands_are_unbounded_near_singularities(runs):
    """Where det J_vs (or the measure) nears zero the exact solution asks for huge speeds;
    the guard sends at most the velocity limits, and where that cannot keep the path
    the run says so (measured: 58 mm Panda, 28 mm UR5, 76 mm xArm7, 57 mm Z1, 44 mm TALOS;
    the 4R and the Jaco2 keep it, within 2.7 and 1.5 mm)."""
    tr = runs["exact"]
    exact, sc = summarize(tr), summarize(runs["pinv_sc"])
    assert exact.max_abs_dq_res > 100 * sc.max_abs_dq_res
    vmax = np.where(tr.robot.dq_max > 0, tr.robot.dq_max, np.inf)
    assert np.all(np.abs(tr.dq_cmd[:-1]) <= vmax + 1e-12)
    codes = [w.code for w in assess(tr)]
    assert "command_saturated" in codes
    if runs["arm"] in EXACT_KEEPS_THE_PATH:
        assert tr.completed and exact.max_e_track < 5e-3
    else:
        assert exact.max_e_track > 5 * sc.max_e_track
        assert "tracking_lost" in codes


def test_no_joint_leaves_its_limits(runs):
    """But where ``exact`` drives joints onto their end stops (Z1, TALOS): it says so."""
    for name in ("pinv", "pinv_sc", "exact", "qp"):
        tr = runs[name]
        r = tr.robot
        if name == "exact" and runs["arm"] in EXACT_ON_END_STOPS:
            assert tr.in_contact.any() and "joint_limit" in {w.code for w in assess(tr)}
            continue
        assert np.all(tr.q <= r.q_max) and np.all(tr.q >= r.q_min), name
        assert not tr.in_contact.any(), name
