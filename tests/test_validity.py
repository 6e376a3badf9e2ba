"""Tests of run validity (trep_pin.validity): the status word and one test per warning code.

Trajectories are built by hand on TREP-R (a straight arm at rest, then each
test puts in the one thing its warning is about), so that each warning is
shown to appear exactly when its criterion is broken, and not otherwise.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from conftest import Q0, ROOT, make_trep_r

from trep_pin.exceptions import TrepPinError
from trep_pin.task import Task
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


@pytest.mark.parametrize("status", ["completed", "diverged"])
def test_a_completed_run_that_ends_off_its_path_has_lost_it(robot, status):
    """Above 10 mm for the last 0.05 s only: shorter than tracking_time, so the stretch the
    end cuts off was never counted and a run that ended 20 mm off its path was clean. A
    completed run now warns; a diverged one says how it ended already."""
    tr = quiet(robot)
    tr.pd[-50:, 0] += 0.02
    tr.end(Status(status), "" if status == "completed" else "why")
    found = [w for w in assess(tr) if w.code == "tracking_lost"]
    if status == "diverged":
        assert found == []
        return
    (w,) = found
    assert w.figures["from_t"] == pytest.approx((STEPS - 50) * DT)
    assert w.figures["longest_s"] == pytest.approx(50 * DT)
    assert "to the end of the run" in w.message
    tr.pd[-1, 0] -= 0.02  # back on the path at the last row: not lost
    assert "tracking_lost" not in codes(tr)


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
    assert (
        w.message == "orientation error above 0.05 rad for 0.4 s from t = 0.000 s (up to 0.08 rad)"
    )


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


def test_a_command_on_the_resolver_s_own_bounds_counts(robot):
    """A QP with velocity_scale 0.5 rode its own bound (3 rad/s of 6) in 3.6 % of the steps
    of a run judged clean and converged: the guard's bounds are the URDF's; the QP's own
    (Resolver.command_bounds) count as well, at the recorded q."""
    from trep_pin.resolvers import QP

    tr = quiet(robot)
    tr.dq_cmd[:300, 1] = 0.5 * robot.dq_max[1]  # 15 %: on the QP's bound, far from the URDF's
    assert codes(tr) == []
    qp = QP(velocity_scale=0.5)
    (w,) = assess(tr, None, None, qp)
    assert w.code == "command_saturated" and set(w.figures["fraction"]) == {"joint2"}
    assert [x.code for x in assess(tr, None, None, QP(velocity_scale=0.8))] == []


# ---------------------------------------------------------- speed_exceeded
def test_speed_beyond_the_velocity_limit_fraction_and_peak(robot):
    """The measured velocity, not the command: a servo that overshoots a command at its
    limit moves the joint faster than the motor can (trep_r_exact: joint3 at 1.41x its
    6 rad/s in 2.6 % of the steps, the commands all within it)."""
    tr = quiet(robot)
    vmax = robot.dq_max[2]
    tr.dq[:, 2] = vmax  # at the limit exactly: allowed however long
    assert codes(tr) == []
    tr.dq[:15, 2] = -1.2 * vmax  # 0.75 %: below the default 1 %
    assert codes(tr) == []
    assert codes(tr, ValidityCriteria(saturation_fraction=0.0)) == ["speed_exceeded"]
    tr.dq[100:130, 2] = 1.5 * vmax  # 45 steps beyond in all: 2.2 %
    (w,) = assess(tr)
    assert w.code == "speed_exceeded"
    assert w.figures["fraction"] == {"joint3": pytest.approx(45 / STEPS)}
    assert w.figures["max_over_limit"] == {"joint3": pytest.approx(1.5)}
    assert "joint3 2.25 % of steps (up to 1.5x the limit)" in w.message
    tr.dq[:, 2] = vmax
    tr.dq[100:145, 2] = 1.0004 * vmax  # 1x, to three digits: said as the excess
    (w,) = assess(tr)
    assert "joint3 2.25 % of steps (up to 0.04 % above the limit)" in w.message


def test_speed_of_a_joint_without_a_velocity_limit_never_warns(robot):
    tr = quiet(_with_limits(robot, [0.0, *robot.dq_max[1:]]))
    tr.dq[:, 0] = 1e3  # no limit (0 in the URDF): any speed
    tr.dq[:500, 1] = np.nan  # a diverged state's rows count as not beyond
    assert codes(tr) == []
    tr.dq[:500, 1] = 2 * robot.dq_max[1]
    assert [w.figures["fraction"] for w in assess(tr)] == [{"joint2": pytest.approx(500 / STEPS)}]


def test_the_exact_recipe_rides_past_its_speed_limit():
    """End to end: the shipped ``trep_r_exact`` recipe's joint 3 overshoots its 6 rad/s,
    commanded at 6 rad/s at most, and the run says so."""
    from trep_pin.job import simulate_recipe
    from trep_pin.recipe import load_recipe

    run = simulate_recipe(load_recipe(ROOT / "recipes" / "trep_r_exact.yaml"))
    tr = run.trajectory
    assert np.nanmax(np.abs(tr.dq_cmd[: tr.count - 1, 2])) <= tr.robot.dq_max[2] * (1 + 1e-9)
    (w,) = [w for w in run.summary["warnings"] if w["code"] == "speed_exceeded"]
    assert "joint1" not in w["fraction"] and w["fraction"]["joint3"] > 0.01
    assert w["max_over_limit"]["joint3"] > 1.2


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


def test_torque_beyond_the_limit_unclipped_counts(robot):
    """A servo that does not clip (``saturate_torque: false``) sets no flag: the torque
    itself past the effort limit is what counts; at the limit exactly is a clipped one's."""
    tr = quiet(robot)
    limit = robot.tau_max[1]
    tr.tau[:100, 1] = limit  # what a clipping servo records (with its flags, not here)
    assert codes(tr) == []
    tr.tau[:100, 1] = -1.5 * limit  # 5 % of the steps, beyond, unflagged
    (w,) = assess(tr)
    assert w.code == "torque_saturated"
    assert w.figures["fraction"] == {"joint2": pytest.approx(100 / STEPS)}
    assert w.figures["max_over_limit"] == {"joint2": pytest.approx(1.5)}
    assert "beyond it: not clipped" in w.message
    # beyond it in one step: a torque the motor cannot give, however brief (at the limit a
    # clipping servo is allowed its 1 %; 1.93 N m against 0.5, in 0.04 % of the steps, was
    # a clean result)
    tr.tau[:100, 1] = 0.0
    tr.tau[50, 1] = 2 * limit
    (w,) = assess(tr)
    assert w.code == "torque_saturated" and w.figures["max_over_limit"] == {"joint2": 2.0}
    tr.tau[50, 1] = limit
    assert codes(tr) == []


def test_a_run_with_an_unclipped_servo_past_its_effort_limit_warns():
    """End to end: TREP-R with 0.05 N m effort limits and a servo that does not clip runs
    its circle with torques many times the limit, and is not a clean result."""
    from trep_pin.experiment import Experiment
    from trep_pin.paths import Arc
    from trep_pin.resolvers import make_resolver
    from trep_pin.run import simulate
    from trep_pin.servo import Servo
    from trep_pin.simulation import Simulator

    weak = make_trep_r()
    weak.tau_max = np.full(weak.n, 0.05)
    sims = {clip: Simulator(weak, servo=Servo(saturate_torque=clip)) for clip in (False, True)}
    runs = {}
    for clip, sim in sims.items():
        path = Arc.through(weak.tip_position([0.0], Q0), 0.04, duration=1.0)
        exp = Experiment(weak, path, make_resolver("pinv_sc"), K=10.0, G_b=10.0, q0=Q0,
                         duration=0.4, simulator=sim)  # fmt: skip
        runs[clip] = simulate(exp)
    free = runs[False]
    assert not free.torque_saturated.any()  # nothing clipped: no flag
    assert np.abs(free.tau[: free.count]).max() > 2 * 0.05
    (w,) = [w for w in assess(free) if w.code == "torque_saturated"]
    assert max(w.figures["max_over_limit"].values()) > 2.0
    assert "torque_saturated" in codes(runs[True])


def test_an_unclipped_torque_past_the_limit_between_two_rows_warns():
    """The paper's circle at a 50 ms control period with a servo that does not clip: within
    a period the torque rose to 2.44 N m against 2, while the rows (each period's last
    sub-step) held at most 0.05 N m: clean, and converged. Each period's largest torque
    (tau_peak) counts; the sub-steps' torques are checked against it."""
    from trep_pin.job import simulate_recipe
    from trep_pin.recipe import load_recipe

    recipe = load_recipe(ROOT / "recipes" / "trep_r_pinv_sc.yaml").with_overrides(
        {"simulation.control_period": 0.05, "simulation.servo.saturate_torque": False}
    )
    run = simulate_recipe(recipe)
    tr, tmax = run.trajectory, run.trajectory.robot.tau_max
    assert np.abs(tr.tau[: tr.count]).max() < tmax.min()  # no row past the limit
    # row i's peak is of its step's period (as its flags), whose last torque is row i + 1's
    c = tr.count
    assert tr.tau_peak is not None and (tr.tau_peak[: c - 1] >= np.abs(tr.tau[1:c])).all()
    assert tr.tau_peak.max() > 1.1 * tmax.max()
    (w,) = [w for w in run.summary["warnings"] if w["code"] == "torque_saturated"]
    assert max(w["max_over_limit"].values()) == pytest.approx((tr.tau_peak / tmax).max())
    # a servo that clips keeps no peak: its flags say it
    clipped = simulate_recipe(
        recipe.with_overrides({"simulation.servo.saturate_torque": True})
    ).trajectory
    assert clipped.tau_peak is None and clipped.torque_saturated.any()


def test_a_joint_speed_past_the_limit_between_two_rows_warns(tmp_path):
    """The paper's circle at a 50 ms control period (17 sub-steps a period), joint 3's
    velocity limit 3.8 rad/s: every command and every row stays below it (3.16 rad/s at
    most), while within periods the joint reached 4.4 rad/s, and the run was clean. Each
    period of sub-steps keeps its largest speed (dq_peak), which speed_exceeded counts."""
    import re

    from trep_pin.job import simulate_recipe
    from trep_pin.recipe import load_recipe

    text = (ROOT / "robots" / "trep_r.urdf").read_text()
    joint3 = re.findall(r"<limit[^>]*>", text)[3]
    assert 'velocity="6.0"' in joint3
    urdf = tmp_path / "trep_r_slow3.urdf"
    urdf.write_text(text.replace(joint3, joint3.replace('velocity="6.0"', 'velocity="3.8"')))
    recipe = load_recipe(ROOT / "recipes" / "trep_r_pinv_sc.yaml").with_overrides(
        {"simulation.control_period": 0.05, "robot.urdf": str(urdf)}
    )
    run = simulate_recipe(recipe)
    tr, c = run.trajectory, run.trajectory.count
    assert run.experiment.simulator.substeps > 1
    assert np.nanmax(np.abs(tr.dq_cmd[:c, 2])) < 3.8 and np.abs(tr.dq[:c, 2]).max() < 3.8
    # row i's peak is of its step's period: the next row's speed among its sub-steps' ends
    assert tr.dq_peak is not None and (tr.dq_peak[: c - 1] >= np.abs(tr.dq[1:c]) - 1e-12).all()
    beyond = tr.dq_peak[:, 2] > 3.8
    assert beyond.sum() / c > 0.01
    (w,) = [w for w in run.warnings if w.code == "speed_exceeded"]
    assert w.figures["fraction"] == {"joint3": pytest.approx(beyond.sum() / c)}
    assert w.figures["max_over_limit"]["joint3"] == pytest.approx(tr.dq_peak[:, 2].max() / 3.8)
    # at one sub-step a period (the recipe's 1 ms), the rows are every sub-step's end
    fine = simulate_recipe(recipe.with_overrides({"simulation.control_period": 0.001}))
    assert fine.experiment.simulator.substeps == 1 and fine.trajectory.dq_peak is None


# -------------------------------------------------------- base_unresolved
def test_base_unresolved_above_the_control_rates_nyquist_frequency():
    """TREP-R's base at 1e8 N/m: sqrt(k / m) = 1.46 kHz with the arm held (m the whole
    mass), past the 500 Hz of a 1 ms control period; at 0.1 ms (5 kHz), or on the
    paper's 191 N/m, no warning."""
    stiff = make_trep_r(stiffness=[1e8])
    tr = quiet(stiff)
    (w,) = assess(tr)
    m = stiff.kinematics([0.0], Q0).H_b[0, 0]
    assert w.code == "base_unresolved"
    assert w.figures["frequency_hz"] == pytest.approx(math.sqrt(1e8 / m) / (2 * math.pi))
    assert w.figures["nyquist_hz"] == pytest.approx(500.0)
    assert "1459 Hz with the arm held" in w.message
    tr.t[:] = 1e-4 * np.arange(STEPS)
    assert codes(tr) == []
    assert codes(quiet(make_trep_r())) == []


@pytest.mark.parametrize("shape", [(STEPS - 5, 3), (STEPS,), (STEPS, 3, 1), (STEPS, 4), (STEPS, 2)])
def test_torque_flags_of_another_shape_are_not_taken(robot, shape):
    tr = quiet(robot)
    tr.torque_saturated = np.ones(shape, dtype=bool)
    assert assess(tr) == []


def test_torque_flags_of_a_run_that_stopped_early_are_counted(robot):
    """A run that stopped at row 1000 of its 2001: its flags are counted over its rows."""
    tr = quiet(robot)
    tr.count = 1000
    tr.torque_saturated[:100, 0] = True  # 10 % of the rows it ran
    (w,) = assess(tr)
    assert w.code == "torque_saturated" and w.figures["fraction"] == {"joint1": 0.1}


def test_a_joint_without_an_effort_limit_is_never_beyond_it(robot):
    import copy

    r = copy.copy(robot)
    r.tau_max = np.array([0.0, 2.0, 2.0])  # 0: no limit
    tr = quiet(r)
    tr.tau[:, 0] = 50.0
    assert assess(tr) == []


def test_a_torque_a_rounding_above_its_limit_is_not_beyond_it(robot):
    """A clipped torque recorded a rounding above its limit (0.5 N m) is not past it."""
    import copy

    r = copy.copy(robot)
    r.tau_max = np.full(3, 0.5)
    tr = quiet(r)
    tr.tau[:200, 1] = 0.5 * (1 + 1e-10)
    assert assess(tr) == []
    tr.tau[:200, 1] = 0.5 * (1 + 1e-8)
    assert codes(tr) == ["torque_saturated"]


def test_base_unresolved_at_the_start_of_a_base_whose_inertia_moves_with_the_arm(tmp_path):
    """The planar 4R on a base that turns about z: folded at the start, stretched after,
    with a stiffness between the two Nyquist stiffnesses: the start's mode is the one."""
    from trep_pin.mount import Mount, mount

    def inertia(robot, q):
        return float(robot.kinematics(np.zeros(1), q).H_b[0, 0])

    probe = mount(ROOT / "robots" / "planar_4r.urdf", Mount(("rz",), 1.0, mass=1.0),
                  Task("tip", ("x", "y")), directory=tmp_path)  # fmt: skip
    folded, stretched = np.array([0.0, 2.5, -2.5, 2.5]), np.zeros(4)
    i_f, i_s = inertia(probe, folded), inertia(probe, stretched)
    assert i_s > 1.5 * i_f
    k = (math.pi / DT) ** 2 * math.sqrt(i_f * i_s)  # the folded arm's mode above, the other's below
    r = mount(ROOT / "robots" / "planar_4r.urdf", Mount(("rz",), k, mass=1.0),
              Task("tip", ("x", "y")), directory=tmp_path)  # fmt: skip
    tr = Trajectory.allocate(r, STEPS)
    tr.count = STEPS
    tr.t[:] = DT * np.arange(STEPS)
    tr.q[:] = stretched
    tr.q[0] = folded
    tr.dq[:] = tr.e[:] = tr.xi[:] = tr.xi_eq[:] = 0.0
    tr.dq_cmd[:] = 0.0
    tr.p[:] = tr.pd[:] = 0.1
    tr.end(Status.COMPLETED)
    assert codes(tr) == ["base_unresolved"]
    tr.q[0] = stretched
    assert codes(tr) == []
    # folded later on (at 1.2 s of 2): unresolved from there, though resolved at the start
    # (a run whose arm folded on the way was clean, its first row the only one checked)
    tr.q[1200:] = folded
    (w,) = assess(tr)
    assert w.code == "base_unresolved" and w.figures["from_t"] == pytest.approx(1.2, abs=0.04)
    assert w.figures["share_of_rows"] == pytest.approx(0.4, abs=0.03)
    assert "from t = 1.2" in w.message


def test_a_base_past_its_joint_range_is_at_a_joint_limit(robot):
    """A base's range is the beam's: TREP-R's base_x swung to 81 mm against its +-50 mm in
    a clean run whose max_deflection was raised to 0.2 m. The last row of a diverged run
    is its divergence (said by its status), not counted."""
    tr = quiet(robot)
    assert robot.xi_max[0] == pytest.approx(0.05)
    tr.xi[:, 0] = 0.05  # on the range's edge: allowed
    assert codes(tr) == []
    tr.xi[100:600, 0] = -0.081
    (w,) = assess(tr)
    assert w.code == "joint_limit" and w.figures["seconds"] == {}
    assert w.figures["base_seconds"] == {"base_x": pytest.approx(0.5)}
    assert w.figures["base_max_past_range"] == {"base_x": pytest.approx(0.031)}
    assert w.message == "base past its joint range: base_x 0.5 s (up to 31.0 mm past it)"
    tr.xi[:, 0] = 0.0
    tr.xi[-1, 0] = 0.0501
    tr.status = Status.DIVERGED
    assert codes(tr) == []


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
        {"tracking_error": True},  # a bool is no number (True was 1 m)
        {"saturation_fraction": False},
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


# ------------------------------------------------ the pieces, each against its definition
@pytest.mark.parametrize(
    ("mask", "expect"),
    [
        ([], (0, -1)),
        ([0, 0, 0], (0, -1)),
        ([1, 1, 0, 1, 1, 1, 0], (3, 3)),
        ([0, 1, 1, 0, 1], (2, 1)),  # the first of the longest
        ([1], (1, 0)),
        ([0, 0, 1, 1, 1, 1], (4, 2)),
        ([0, 1, 1, 1, 0, 0, 0, 0, 0, 0, 1, 1, 0], (3, 1)),  # lengths, not ends ^ starts
        ([0, 1, 0, 0, 0, 0, 1, 1, 1, 0], (3, 6)),  # nor ends // starts
    ],
)
def test_longest_run_is_its_length_and_start(mask, expect):
    from trep_pin.validity.tracking import _longest_run

    assert _longest_run(np.array(mask, dtype=bool)) == expect


@pytest.mark.parametrize(
    ("mask", "gap", "expect"),
    [
        ("0101100", 2, "0111100"),  # a gap of 1 < 2 between two: filled
        ("0100100", 2, "0100100"),  # a gap of 2 is not shorter than 2
        ("0100100", 3, "0111100"),
        ("1001", 3, "1111"),  # at the ends of the mask too
        ("0010", 5, "0010"),  # before the first and after the last: never
        ("000", 5, "000"),
    ],
)
def test_bridged_fills_only_short_gaps_between_two_trues(mask, gap, expect):
    from trep_pin.validity.tracking import _bridged

    def bits(s):
        return np.array([c == "1" for c in s])

    np.testing.assert_array_equal(_bridged(bits(mask), gap), bits(expect))


def test_the_criteria_and_warnings_are_frozen():
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        ValidityCriteria().limit_band = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        RunWarning("joint_limit", "x").code = "other"


@pytest.mark.parametrize("f", [1.5, 2.0])
def test_criteria_refuse_a_saturation_fraction_above_one(f):
    with pytest.raises(TrepPinError, match="saturation_fraction"):
        ValidityCriteria(saturation_fraction=f)


def test_is_clean_compares_the_status_by_value():
    assert is_clean("".join(["comp", "leted"]), [])


def _short(robot, rows, t0=0.0) -> Trajectory:
    tr = quiet(robot)
    tr.count = rows
    tr.trim()
    tr.t[:] = t0 + DT * np.arange(rows)
    return tr


def test_a_run_of_one_row_has_no_warnings_and_of_two_it_has(robot):
    tr = _short(robot, 1)
    tr.q[:, 1] = robot.q_max[1]
    assert assess(tr) == []
    tr = _short(robot, 2)
    tr.q[:, 1] = robot.q_max[1]
    (w,) = assess(tr)
    assert w.figures["seconds"] == {"joint2": pytest.approx(2 * DT)}


def test_the_time_step_is_taken_from_the_rows_not_from_zero(robot):
    tr = _short(robot, 101, t0=5.0)  # a run that starts at t = 5 s
    tr.q[:40, 0] = robot.q_min[0]
    (w,) = assess(tr)
    assert w.figures["seconds"] == {"joint1": pytest.approx(40 * DT)}


def test_a_joint_exactly_at_the_band_edge_is_at_its_limit(robot):
    c = ValidityCriteria()
    for j, value in ((0, robot.q_max[0] - c.limit_band), (1, robot.q_min[1] + c.limit_band)):
        tr = quiet(robot)
        tr.q[:30, j] = value
        (w,) = assess(tr, c)
        assert w.figures["seconds"] == {robot.arm_joints[j]: pytest.approx(30 * DT)}


def test_a_joint_in_the_band_but_not_past_says_no_end_stop(robot):
    tr = quiet(robot)
    tr.q[:30, 2] = robot.q_min[2] + 5e-4
    (w,) = assess(tr)
    assert w.message == "at a joint position limit: joint3 0.03 s"
    assert w.figures["max_past_limit"] == 0.0
    tr.q[:30, 2] = robot.q_min[2] - 0.01  # pressed past the lower limit
    (w,) = assess(tr)
    assert (
        w.message
        == "at a joint position limit: joint3 0.03 s (pressed 0.01 past it, into the end stop)"
    )
    assert w.figures["max_past_limit"] == pytest.approx(0.01)


@pytest.mark.parametrize("rows", [5, STEPS + 5])
def test_flags_of_another_shape_are_not_taken(robot, rows):
    """A hand-built trajectory's contact or limited flags that do not fit its rows."""
    tr = quiet(robot)
    tr.in_contact = np.ones((rows, robot.n), dtype=bool)
    tr.limited = np.ones((rows, robot.n), dtype=bool)
    assert assess(tr) == []


def test_a_command_a_rounding_below_its_limit_is_at_it(robot):
    tr = quiet(robot)
    tr.dq_cmd[:500, 0] = robot.dq_max[0] * (1 - 1e-10)
    assert codes(tr) == ["command_saturated"]


def test_a_run_without_a_finite_command_has_no_saturation(robot):
    tr = quiet(robot)
    tr.dq_cmd[:] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # not a 0/0 either
        assert codes(tr) == []


def test_a_trajectory_without_torque_flags(robot):
    tr = quiet(robot)
    tr.torque_saturated = None
    assert assess(tr) == []


def _with_limits(robot, dq_max):
    import copy

    r = copy.copy(robot)
    r.dq_max = np.asarray(dq_max, dtype=float)
    return r


def test_command_at_a_slow_limit_and_a_joint_without_one(robot):
    """A limit below 1 rad/s counts; a joint with no limit (0) is never at it."""
    tr = quiet(_with_limits(robot, [0.5, 0.0, 3.0]))
    tr.dq_cmd[:-1] = [0.4, 50.0, 0.0]
    assert codes(tr) == []
    tr.dq_cmd[:1000, 0] = 0.5
    (w,) = assess(tr)
    assert w.message == (
        "command at its limit (the velocity limit, or the joint-limit guard's bound): "
        "joint1 50 % of steps"
    )
    assert w.figures["fraction"] == {"joint1": pytest.approx(0.5)}


def test_a_command_on_the_guards_bound_is_saturated_whoever_put_it_there(robot):
    """A joint near its limit, its command exactly the guard's bound there (as the QP's
    constraints or a resolver calling the guard leave it, the guard changing nothing):
    saturated with the run's guard, as a command the guard cut is; not without a guard,
    nor a command just inside the bound."""
    from trep_pin.limits import LimitGuard

    guard = LimitGuard().for_robot(robot)
    tr = quiet(robot)
    tr.q[:, 2] = robot.q_max[2] - 0.01  # 10 mrad from its upper limit
    lb, ub = guard.bounds(tr.q[0])
    assert 0.0 < ub[2] < robot.dq_max[2]  # the position's bound, tighter than the speed's
    tr.dq_cmd[:-1] = 0.0
    tr.dq_cmd[:300, 2] = ub[2]  # 15 % of the steps on the bound
    assert codes(tr) == []  # no guard: no bound to be on
    (w,) = assess(tr, guard=guard)
    assert w.code == "command_saturated"
    assert w.figures["fraction"] == {"joint3": pytest.approx(0.15)}
    tr.dq_cmd[:300, 2] = ub[2] * (1.0 - 1e-5)  # inside it, by more than the solver's tolerance
    assert assess(tr, guard=guard) == []


def test_command_fraction_of_a_run_with_one_command(robot):
    tr = _short(robot, 2)
    tr.dq_cmd[1] = np.nan  # the final row: no command
    tr.dq_cmd[0, 1] = robot.dq_max[1]
    (w,) = assess(tr)
    assert w.figures["fraction"] == {"joint2": 1.0}


def test_saturation_exactly_at_the_allowed_fraction_does_not_warn(robot):
    tr = quiet(robot)  # 2000 commands, 2001 rows of torque flags
    tr.dq_cmd[:20, 0] = robot.dq_max[0]  # 1 % exactly
    assert codes(tr) == []
    tr.dq_cmd[:21, 0] = robot.dq_max[0]
    assert codes(tr) == ["command_saturated"]


def test_torque_saturation_message(robot):
    tr = quiet(robot)
    tr.torque_saturated[:1000, 2] = True
    (w,) = assess(tr)
    assert (
        w.message == f"servo torque at the effort limit: joint3 {100 * 1000 / STEPS:.3g} % of steps"
    )


@pytest.mark.parametrize(
    ("time", "steps"),
    [(0.1, 100), (0.3, 300), (0.101, 101)],  # the default; 300 steps of 1 ms to rounding; odd
)
def test_tracking_lost_needs_more_rows_than_the_tracking_time(robot, time, steps):
    """Beyond the threshold on ``steps`` rows (one interval short of the tracking time
    between the first and the last): not lost; on one row more, spanning it: lost."""
    c = ValidityCriteria(tracking_time=time)
    for rows, lost in ((steps, False), (steps + 1, True)):
        tr = quiet(robot)
        tr.pd[500 : 500 + rows, 0] += 0.02  # p stays: a 20 mm error along x
        assert codes(tr, c) == (["tracking_lost"] if lost else []), rows


def test_tracking_lost_message_and_an_error_exactly_at_the_threshold(robot):
    tr = quiet(robot)
    tr.p[:] = 0.0
    tr.pd[:] = 0.0
    tr.pd[:, 0] = 0.01  # exactly 10 mm everywhere: not beyond it
    assert codes(tr) == []
    tr.pd[500:800, 0] = 0.025
    (w,) = assess(tr)
    assert w.message == "position error above 10 mm for 0.3 s from t = 0.500 s (up to 25 mm)"
