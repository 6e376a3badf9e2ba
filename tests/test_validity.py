"""Tests of run validity (trep_pin.validity): the status word and one test per warning code.

Trajectories are built by hand on TREP-R (a straight arm at rest, then each
test puts in the one thing its warning is about), so that each warning is
shown to appear exactly when its criterion is broken, and not otherwise.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import Q0, make_trep_r

from trep_pin.exceptions import TrepPinError
from trep_pin.trajectory import Status, Trajectory
from trep_pin.validity import (
    STATUSES,
    WARNING_CODES,
    RunWarning,
    ValidityCriteria,
    assess,
    is_clean,
    status_label,
)

DT, STEPS = 1e-3, 2001  # 2 s


@pytest.fixture(scope="module")
def robot():
    return make_trep_r()


def quiet(robot) -> Trajectory:
    """A completed 2 s run in which nothing happens: no warning."""
    tr = Trajectory.allocate(robot, STEPS)
    tr.count = STEPS
    tr.t[:] = DT * np.arange(STEPS)
    tr.q[:] = Q0
    tr.dq[:] = 0.0
    tr.dq_cmd[:] = 0.1
    tr.dq_cmd[-1] = np.nan  # the last row has no command
    tr.p[:] = tr.pd[:] = 0.1
    tr.e[:] = 0.0
    tr.xi[:] = tr.xi_eq[:] = 0.0
    tr.end(Status.COMPLETED)
    return tr


def codes(tr, criteria=None) -> list[str]:
    return [w.code for w in assess(tr, criteria)]


def test_a_quiet_run_is_clean(robot):
    tr = quiet(robot)
    assert tr.status == "completed"
    assert codes(tr) == []
    assert is_clean("completed", []) and not is_clean("diverged", [])
    assert not is_clean("completed", [RunWarning("joint_limit", "x")])


@pytest.mark.parametrize("flag", ["diverged", "interrupted", "failed"])
def test_status_word(robot, flag):
    tr = quiet(robot)
    tr.end(Status(flag), "why")
    assert tr.status == flag and flag in STATUSES and getattr(tr, flag)
    assert [s.value for s in Status] == list(STATUSES)
    label = status_label(tr.status, [{"code": "tracking_lost"}])
    assert label == f"{flag} (tracking_lost)"


# ------------------------------------------------------------ tracking_lost
@pytest.mark.parametrize(
    ("seconds", "error", "warned"),
    [(0.15, 0.02, True), (0.05, 0.02, False), (0.15, 0.009, False), (0.101, 0.011, True)],
)
def test_tracking_lost_needs_both_size_and_duration(robot, seconds, error, warned):
    """Default: above 10 mm for longer than 0.1 s."""
    tr = quiet(robot)
    i0, n = 500, int(round(seconds / DT))
    tr.pd[i0 : i0 + n, 0] += error  # p stays: an error of `error` along x
    found = [w for w in assess(tr) if w.code == "tracking_lost"]
    assert bool(found) is warned
    if warned:
        (w,) = found
        assert w.figures["from_t"] == pytest.approx(i0 * DT)
        assert w.figures["max_error"] == pytest.approx(error)
        assert w.figures["longest_s"] == pytest.approx(n * DT)
        assert w.figures["error"] == "position"


def test_tracking_lost_thresholds_from_the_criteria(robot):
    tr = quiet(robot)
    tr.pd[100:400, 1] += 0.004  # 4 mm for 0.3 s
    assert "tracking_lost" not in codes(tr)
    assert "tracking_lost" in codes(tr, ValidityCriteria(tracking_error=0.003))
    assert "tracking_lost" not in codes(
        tr, ValidityCriteria(tracking_error=0.003, tracking_time=0.5)
    )


def test_tracking_lost_on_orientation():
    from conftest import TREP_R_URDF

    from trep_pin.robot import Robot
    from trep_pin.task import Task

    robot = Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x", "y", "rz")))
    tr = Trajectory.allocate(robot, STEPS)
    tr.count = STEPS
    tr.end(Status.COMPLETED)
    tr.t[:] = DT * np.arange(STEPS)
    tr.q[:], tr.dq_cmd[:], tr.p[:], tr.pd[:] = Q0, 0.0, 0.0, 0.0
    tr.e[:] = 0.0
    tr.e[:400, 2] = 0.08  # 0.08 rad about z for 0.4 s; position fine
    (w,) = assess(tr)
    assert w.code == "tracking_lost" and w.figures["error"] == "orientation"
    assert w.figures["max_error"] == pytest.approx(0.08)


# -------------------------------------------------------------- joint_limit
def test_joint_limit_time_per_joint(robot):
    tr = quiet(robot)
    hi = robot.q_max[1]
    tr.q[1000:1250, 1] = hi - 5e-4  # within the 1 mrad band for 0.25 s
    tr.q[1300:1310, 1] = hi - 2e-3  # outside it: not counted
    (w,) = assess(tr)
    assert w.code == "joint_limit"
    assert w.figures["seconds"] == {"joint2": pytest.approx(0.25)}
    assert w.figures["max_past_limit"] == 0.0
    # pressed into the end stop: counted, and how far past the limit is said
    tr.q[1300:1310, 1] = hi + 3e-5
    (w,) = assess(tr)
    assert w.figures["seconds"]["joint2"] == pytest.approx(0.26)
    assert w.figures["max_past_limit"] == pytest.approx(3e-5)
    assert "into the end stop" in w.message
    # a wider band counts more
    tr2 = quiet(robot)
    tr2.q[:100, 0] = robot.q_min[0] + 5e-3
    assert codes(tr2) == []
    assert codes(tr2, ValidityCriteria(limit_band=1e-2)) == ["joint_limit"]


def test_joint_limit_from_end_stop_contacts(robot):
    tr = quiet(robot)
    tr.in_contact[700:720, 2] = True  # the simulator's flag alone
    (w,) = assess(tr)
    assert w.code == "joint_limit" and w.figures["seconds"] == {"joint3": pytest.approx(0.02)}


# ------------------------------------------------------- command_saturated
def test_command_saturated_fraction(robot):
    tr = quiet(robot)
    vmax = robot.dq_max[0]
    tr.dq_cmd[:10, 0] = vmax  # 0.5 % of the steps: below the default 1 %
    assert codes(tr) == []
    assert codes(tr, ValidityCriteria(saturation_fraction=0.0)) == ["command_saturated"]
    tr.dq_cmd[:200, 0] = -2.0 * vmax  # 10 %
    (w,) = assess(tr)
    assert w.code == "command_saturated"
    assert w.figures["fraction"] == {"joint1": pytest.approx(200 / (STEPS - 1))}


def test_command_cut_by_the_limit_guard_counts(robot):
    tr = quiet(robot)
    tr.limited = np.zeros((STEPS, robot.n), dtype=bool)
    tr.limited[:300, 2] = True
    (w,) = assess(tr)
    assert w.code == "command_saturated" and set(w.figures["fraction"]) == {"joint3"}


# -------------------------------------------------------- torque_saturated
def test_torque_saturated_fraction(robot):
    tr = quiet(robot)
    tr.torque_saturated[:15, 0] = True  # 0.75 %
    assert codes(tr) == []
    tr.torque_saturated[:100, 1] = True  # 5 %
    (w,) = assess(tr)
    assert w.code == "torque_saturated"
    assert set(w.figures["fraction"]) == {"joint1", "joint2"}  # both named, one above
    assert w.figures["fraction"]["joint2"] == pytest.approx(100 / STEPS)


# -------------------------------------------------------------- the pieces
def test_warning_round_trip_and_codes():
    w = RunWarning("joint_limit", "at a limit", {"seconds": {"j": 1.0}})
    d = w.to_dict()
    assert d == {"code": "joint_limit", "message": "at a limit", "seconds": {"j": 1.0}}
    assert RunWarning.from_dict(d) == w
    assert set(WARNING_CODES) >= {"tracking_lost", "joint_limit", "not_converged"}


@pytest.mark.parametrize(
    "kwargs",
    [
        {"tracking_error": -1.0},
        {"tracking_error": math.nan},
        {"orientation_error": 0.0},
        {"tracking_time": math.inf},
        {"limit_band": "1"},
        {"saturation_fraction": 1.0},
        {"saturation_fraction": -0.1},
    ],
)
def test_criteria_refuse_bad_values(kwargs):
    key = next(iter(kwargs))
    with pytest.raises(TrepPinError, match=f"validity {key}"):
        ValidityCriteria(**kwargs)


def test_a_real_run_that_loses_the_path(robot):
    """The paper's start with a path that jumps 5 cm away: tracking is lost, and said."""
    from trep_pin.experiment import Experiment
    from trep_pin.paths import Hold
    from trep_pin.resolvers import make_resolver
    from trep_pin.run import simulate
    from trep_pin.simulation import Simulator

    p0 = robot.tip_position([0.0], Q0)

    class Jump(Hold):
        def sample(self, t):
            pd, vd = super().sample(t)
            return (pd + np.array([0.05, 0.0]) if t > 0.1 else pd), vd

    exp = Experiment(robot, Jump(p0, 1.0), make_resolver("pinv"), K=1.0, G_b=0.0, q0=Q0,
                     duration=0.6, simulator=Simulator(robot))  # fmt: skip
    tr = simulate(exp)
    assert tr.status == "completed"
    lost = [w for w in assess(tr, exp.validity) if w.code == "tracking_lost"]
    assert lost and lost[0].figures["from_t"] == pytest.approx(0.101, abs=2e-3)


def test_tracking_lost_when_the_error_oscillates_through_the_threshold(robot):
    """A vibrating tip: 20 mm amplitude at 5 Hz for 1 s; above 10 mm only in bursts of
    67 ms (shorter than 0.1 s), but never below it for 0.1 s: lost."""
    tr = quiet(robot)
    t = tr.t[500:1500]
    tr.pd[500:1500, 0] += 0.02 * np.abs(np.sin(2 * np.pi * 5.0 * (t - t[0])))
    (w,) = assess(tr)
    assert w.code == "tracking_lost"
    # from the first burst to the last: |sin| > 1/2 from t = 1/60 s to 1 - 1/60 s
    assert w.figures["longest_s"] == pytest.approx(1.0 - 2.0 / 60.0, abs=2e-3)
    # with gaps of 0.15 s between bursts it is not: spikes, not a lost path
    tr = quiet(robot)
    for start in range(200, 1800, 250):
        tr.pd[start : start + 60, 0] += 0.02
    assert codes(tr) == []
