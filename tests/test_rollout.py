"""Kinematic rollout: by hand, against the recipe's path and against simulated runs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import ROOT

from trep_pin.exceptions import ResolverError
from trep_pin.outputs import write_csv
from trep_pin.recipe import build_experiment, load_recipe
from trep_pin.resolvers import Pinv
from trep_pin.rollout import (
    RolloutError,
    RolloutResult,
    path_measures,
    read_run_path,
    rollout,
    sign_changes,
)
from trep_pin.run import simulate

DT = 1e-3  # the recipes' control period [s]


def experiment(name: str, duration: float):
    exp = build_experiment(load_recipe(ROOT / "recipes" / f"{name}.yaml"))
    exp.duration = duration
    return exp


def test_sign_changes_interpolate_linearly():
    t = np.linspace(0.0, 2.0, 201)
    x = np.cos(math.pi * t)  # zeros at 0.5 and 1.5
    np.testing.assert_allclose(sign_changes(t, x), [0.5, 1.5], atol=1e-5)
    # a linear series: exact; zeros and nan skipped, a touch of zero is no change
    np.testing.assert_allclose(sign_changes([0.0, 1.0], [-1.0, 3.0]), [0.25])
    assert sign_changes([0, 1, 2], [1.0, 0.0, 1.0]).size == 0
    np.testing.assert_allclose(sign_changes([0, 1, 2, 3], [1.0, np.nan, 0.0, -1.0]), [1.5])


def test_first_step_by_hand(trep_r, q0):
    """q1 = q0 + dt J⁺ (v_d + K (p_d - p)) for the pseudoinverse, base rigid."""
    exp = experiment("trep_r_pinv", 0.002)
    res = rollout(exp)
    assert isinstance(res, RolloutResult) and res.source == "rollout"
    np.testing.assert_allclose(res.t, [0.0, 0.001, 0.002])
    kin = trep_r.kinematics(np.zeros(1), q0)
    pd, vd = exp.path.sample(0.0)
    v_ref = vd + 10.0 * (pd - kin.p)
    np.testing.assert_allclose(res.q[1], q0 + DT * np.linalg.pinv(kin.J) @ v_ref, atol=1e-14)
    np.testing.assert_allclose(res.det_Jvs[0], kin.det_Jvs, rtol=1e-12)
    np.testing.assert_allclose(res.det_JJt[0], np.linalg.det(kin.J @ kin.J.T), rtol=1e-12)


def test_rollout_tracks_the_path():
    exp = experiment("trep_r_pinv", 8.0)
    res = rollout(exp)
    assert res.t.shape == (8001,) and res.q.shape == (8001, 3)
    pd = np.array([exp.path.sample(float(t))[0] for t in res.t])
    assert np.linalg.norm(pd - res.p, axis=1).max() < 5e-5  # rigid base, perfect servo


def test_rollout_saturates_like_the_servo():
    """The exact solution near its singularity: steps never faster than the URDF limit."""
    exp = experiment("trep_r_exact", 0.3)
    res = rollout(exp)
    speed = np.abs(np.diff(res.q, axis=0)) / DT
    vmax = exp.robot.dq_max
    assert np.all(speed <= vmax * (1 + 1e-9))
    assert np.any(speed >= vmax * (1 - 1e-9))  # and it does saturate there


def test_exp1_crossing_matches_the_simulated_run():
    """b_b = 0: the first sign change of det J_vs within 3 control periods of the run's."""
    exp = experiment("trep_r_pinv", 1.0)
    res = rollout(exp)
    tr = simulate(exp)
    assert tr.completed
    sim = sign_changes(tr.t, tr.det_Jvs)
    roll = res.crossings()
    assert len(sim) == len(roll) == 1
    assert 0.7 < sim[0] < 0.8
    assert abs(roll[0] - sim[0]) <= 3 * DT


def test_rollout_leaves_out_deflection_driven_self_motion():
    """Exp. 2 (pinv_sc): Δξ = 0 removes b_b n_b, so the rollout is the pseudoinverse's path,
    while the simulated run's start transient drives the arm across det J_vs = 0 at 0.125 s."""
    sc, pinv = experiment("trep_r_pinv_sc", 0.3), experiment("trep_r_pinv", 0.3)
    res = rollout(sc)
    np.testing.assert_array_equal(res.q, rollout(pinv).q)
    assert res.crossings().size == 0  # the pseudoinverse crosses only at 0.742 s
    tr = simulate(sc)
    sim = sign_changes(tr.t, tr.det_Jvs)
    assert sim.size == 1 and sim[0] == pytest.approx(0.125, abs=3 * DT)


def test_path_measures_of_a_run_are_its_recorded_measures(tmp_path):
    """TREP-R's base slides along x: J and H_bm, so both determinants, do not depend on it."""
    exp = experiment("trep_r_pinv_sc", 0.2)
    tr = simulate(exp)
    res = path_measures(exp.robot, tr.t, tr.q, source="run")
    assert res.source == "run"
    np.testing.assert_allclose(res.det_Jvs, tr.det_Jvs, rtol=1e-10, atol=0.0)
    np.testing.assert_allclose(res.det_JJt, tr.det_JJt, rtol=1e-10, atol=0.0)
    # the same path read back from a run's timeseries.csv
    write_csv(tmp_path / "timeseries.csv", tr)
    t, q = read_run_path(exp.robot, tmp_path)
    np.testing.assert_allclose(t, tr.t, atol=1e-12)
    np.testing.assert_allclose(q, tr.q, rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize(
    "header, have",
    [
        ("t,q_joint1,q_joint2,q_joint3,q_joint4", "joint columns ['q_joint1', 'q_joint2', "
         "'q_joint3', 'q_joint4']"),
        ("t,q_joint1,q_joint2,q_elbow", "joint columns ['q_joint1', 'q_joint2', 'q_elbow']"),
        ("t,x,y", "no joint columns (q_*)"),
        ("q_joint1,q_joint2,q_joint3", "no time column t"),
    ],
)  # fmt: skip
def test_a_run_of_another_robot_is_refused(tmp_path, trep_r, header, have):
    """Its joint columns must be those of the robot's arm joints, names and count: a 4R's
    run holds TREP-R's three and one more."""
    path = tmp_path / "timeseries.csv"
    path.write_text(header + "\n" + ",".join(["0"] * len(header.split(","))) + "\n")
    with pytest.raises(RolloutError) as err:
        read_run_path(trep_r, tmp_path)
    assert str(err.value) == (
        f"{path}: {have}; expected t and the 3 arm joints of the recipe's robot "
        "(trep_r.urdf): ['q_joint1', 'q_joint2', 'q_joint3']; is it a run of another robot?"
    )


@pytest.mark.parametrize("body", ["", "\n\n", "nan,nan,nan,nan\n"])
def test_a_table_without_rows_is_one_line_and_no_warning(tmp_path, trep_r, body, recwarn):
    path = tmp_path / "timeseries.csv"
    path.write_text("t,q_joint1,q_joint2,q_joint3\n" + body)
    with pytest.raises(RolloutError) as err:
        read_run_path(trep_r, tmp_path)
    assert str(err.value) == (
        f"{path}: no rows of values below the header: expected one row per control step"
    )
    assert [str(w.message) for w in recwarn] == []


def test_bad_paths(tmp_path, trep_r):
    with pytest.raises(RolloutError, match="expected a run folder with a timeseries.csv"):
        read_run_path(trep_r, tmp_path)
    (tmp_path / "timeseries.csv").write_text("t,q_joint1,q_joint2\n0,0,0\n")
    with pytest.raises(
        RolloutError, match=r"joint columns \['q_joint1', 'q_joint2'\]; expec"
    ) as err:
        read_run_path(trep_r, tmp_path)
    assert err.value.source == str(tmp_path / "timeseries.csv")
    with pytest.raises(RolloutError, match="expected 2 rows of 3 joint values"):
        path_measures(trep_r, [0.0, 1.0], np.zeros((2, 2)))


class ReturnsNone(Pinv):
    """Pinv that returns None from t = 0.1 s on."""

    def solve(self, kin, v_ref, ref):
        res = super().solve(kin, v_ref, ref)
        return None if ref.t >= 0.1 else res


def test_a_solve_that_returns_no_resolution_is_refused_as_in_a_run():
    exp = experiment("trep_r_pinv", 0.2)
    exp.resolver = ReturnsNone()
    message = (
        r"^resolver ReturnsNone\.solve\(\) returned NoneType; expected a trep_pin\.Resolution "
        r"\(dq, diagnostics\)$"
    )
    with pytest.raises(ResolverError, match=message):
        rollout(exp)
    with pytest.raises(ResolverError, match=message):
        simulate(exp)
