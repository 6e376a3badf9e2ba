"""The control loop (trep_pin.run) against what it must do, from outside.

What the controller measures under sensor noise (the deflection and the tip
position fed back in eq. 23), the divergence tests of each limit, the
recorded rows against the state and the reference.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import Q0, TREP_R_URDF, make_trep_r

from trep_pin.exceptions import DimensionError, ResolverError
from trep_pin.experiment import Experiment, Limits, SensorNoise
from trep_pin.paths import Arc, Hold, ReferencePath
from trep_pin.resolvers import Pinv, Resolution
from trep_pin.run import simulate
from trep_pin.simulation import Simulator

K = 10.0  # [1/s]
G_B = 10.0  # [N s/m]


class Watching(Pinv):
    """``J⁺ v_ref``, keeping what it is given each step."""

    def reset(self):
        super().reset()
        self.seen = []

    def solve(self, kin, v_ref, ref):
        self.seen.append((kin.xi.copy(), kin.dxi.copy(), kin.p.copy(), v_ref.copy(), ref))
        return Resolution(super().solve(kin, v_ref, ref).dq, {})


def experiment(duration=0.3, **kwargs) -> Experiment:
    robot = make_trep_r()
    path = kwargs.pop("path", None) or Arc.through(
        robot.tip_position(np.zeros(1), Q0), radius=0.08, duration=6.0
    )
    return Experiment(robot, path, kwargs.pop("resolver", Pinv()), K, G_B, Q0, duration,
                      Simulator(robot), **kwargs)  # fmt: skip


def test_sensor_noise_is_on_the_measured_deflection_and_the_fed_back_tip():
    sigma, seed = 2e-4, 7
    res = Watching()
    exp = experiment(resolver=res, sensor_noise=SensorNoise(sigma, seed))
    tr = simulate(exp)
    assert tr.completed and len(res.seen) == tr.count - 1
    # the noise is the seeded generator's sequence, one draw of k values per step
    rng = np.random.default_rng(seed)
    robot = exp.robot
    for i, (xi, dxi, p, v_ref, ref) in enumerate(res.seen):
        w = rng.normal(0.0, sigma, robot.k)
        np.testing.assert_allclose(xi, tr.xi[i] + w, rtol=0, atol=1e-15)
        np.testing.assert_allclose(dxi, tr.dxi[i] + w, rtol=0, atol=1e-15)
        # the tip the controller sees moves with the measured base: p + J_base w
        J_base = robot.kinematics(tr.xi[i], tr.q[i]).J_base
        np.testing.assert_allclose(p, tr.p[i] + J_base @ w, rtol=0, atol=1e-15)
        assert np.linalg.norm(p - tr.p[i]) > 0.0 or not w.any()
        # eq. (23) from the measured tip; the trajectory records the true error
        np.testing.assert_allclose(v_ref, ref.v_d + K * (ref.p_d - p), rtol=0, atol=1e-14)
        np.testing.assert_allclose(tr.e[i], ref.p_d - tr.p[i], rtol=0, atol=1e-15)
    # on TREP-R the base moves the tip along x one for one
    np.testing.assert_allclose(J_base, [[1.0], [0.0]], atol=1e-15)


def test_without_noise_the_controller_measures_the_state():
    res = Watching()
    tr = simulate(experiment(resolver=res, duration=0.05))
    for i, (xi, dxi, p, v_ref, ref) in enumerate(res.seen):
        assert np.array_equal(xi, tr.xi[i]) and np.array_equal(p, tr.p[i])
        assert np.array_equal(dxi, tr.dxi[i])
        np.testing.assert_allclose(v_ref, ref.v_d + K * (ref.p_d - tr.p[i]), atol=1e-15)


def test_a_joint_faster_than_the_factor_times_its_limit_diverges():
    # 0.2 x 6 rad/s = 1.2 rad/s, which joint 1 passes late on the circle (Exp. 1 reaches 1.84)
    tr = simulate(experiment(duration=6.0, limits=Limits(0.05, 0.2)))
    assert tr.status == "diverged"
    assert tr.reason.startswith("joint joint1 velocity -1.2")
    assert "rad/s beyond 1.2 rad/s (velocity limit x factor)" in tr.reason
    # the last row is the state past the limit, the step after which the run stopped
    assert np.abs(tr.dq[:-1]).max() <= 1.2 < np.abs(tr.dq[-1]).max()
    assert 5.0 < tr.t[-1] < 6.0


def test_a_deflection_beyond_the_limit_diverges():
    tr = simulate(experiment(duration=2.0, limits=Limits(2e-4, 3.0)))
    assert tr.status == "diverged" and tr.reason.startswith("base deflection")
    assert " mm beyond 0.2 mm" in tr.reason  # a prismatic base: in mm, not bare metres
    assert np.abs(tr.xi[:-1]).max() <= 2e-4 < np.abs(tr.xi).max() + 1e-3


@pytest.mark.parametrize("limits", [Limits(np.inf, np.inf), Limits()])
def test_within_the_limits_the_run_completes(limits):
    tr = simulate(experiment(duration=0.5, limits=limits))
    assert tr.completed and tr.count == 501


def test_the_reported_joint_is_the_one_past_its_limit():
    # 0.1 x 6 rad/s: joint 3 passes 0.6 rad/s first, in the start transient
    tr = simulate(experiment(duration=0.5, limits=Limits(0.05, 0.1)))
    assert tr.status == "diverged" and tr.reason.startswith("joint joint3 velocity 0.6")
    assert np.abs(tr.dq[-1, 2]) > 0.6 >= np.abs(tr.dq[-1, :2]).max()


class Scripted(Pinv):
    """``J⁺ v_ref``, then what ``action(i, dq)`` makes of the step-``i`` command."""

    def __init__(self, action):
        self.action = action

    def reset(self):
        super().reset()
        self.i = 0

    def solve(self, kin, v_ref, ref):
        dq = super().solve(kin, v_ref, ref).dq
        self.i += 1
        return Resolution(self.action(self.i - 1, dq), {"step": float(self.i - 1)})


def test_progress_is_reported_every_so_many_steps_and_at_the_end():
    calls = []
    tr = simulate(experiment(duration=0.25), lambda i, n: calls.append((i, n)), 100)
    assert tr.completed and tr.count == 251
    assert calls == [(100, 250), (200, 250), (250, 250)]
    calls.clear()
    simulate(experiment(duration=0.25), lambda i, n: calls.append((i, n)))  # every 100 steps
    assert calls == [(100, 250), (200, 250), (250, 250)]


def test_an_interrupted_run_says_when_and_keeps_its_rows():
    def stop(i, dq):
        if i == 37:
            raise KeyboardInterrupt
        return dq

    t0 = time.perf_counter()
    tr = simulate(experiment(resolver=Scripted(stop), duration=0.1))
    assert tr.status == "interrupted" and tr.reason == "interrupted by the user at t = 0.037 s"
    assert tr.count == 37 and 0.0 < tr.wall_time_s <= time.perf_counter() - t0


def test_a_failing_resolver_hands_back_the_rows_and_the_time():
    def fail(i, dq):
        if i == 12:
            raise ValueError("a bug")
        return dq

    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="a bug") as info:
        simulate(experiment(resolver=Scripted(fail), duration=0.1))
    tr = info.value.trajectory
    assert tr.status == "failed" and tr.reason == "ValueError at t = 0.012 s: a bug"
    assert tr.count == 12 and 0.0 < tr.wall_time_s <= time.perf_counter() - t0


@pytest.mark.parametrize("shape", [(4,), (2,), (3, 1)])
def test_a_command_of_the_wrong_shape_is_refused(shape):
    res = Scripted(lambda i, dq: np.zeros(shape))
    with pytest.raises(DimensionError, match=rf"returned a command of shape \({shape[0]},"):
        simulate(experiment(resolver=res, duration=0.01))


class AfterTwenty(Pinv):
    """``J⁺ v_ref`` for 20 steps, then what :meth:`after` makes of each step."""

    def reset(self):
        super().reset()
        self.i = 0

    def solve(self, kin, v_ref, ref):
        res = super().solve(kin, v_ref, ref)
        self.i += 1
        return res if self.i <= 20 else self.after(res, kin, ref, v_ref)


class Returning(AfterTwenty):
    """``what(dq)`` as what ``solve()`` returns after 20 steps."""

    def __init__(self, what):
        self.what = what

    def after(self, res, kin, ref, v_ref):
        return self.what(res.dq)


@pytest.mark.parametrize(
    "what, message",
    [
        (lambda dq: None, r"Returning\.solve\(\) returned NoneType; expected a trep_pin\.Resolution"),
        (lambda dq: dq, r"Returning\.solve\(\) returned ndarray; expected a trep_pin\.Resolution"),
        (lambda dq: (dq, {}), r"returned tuple; expected a trep_pin\.Resolution \(dq, diagnostics\)"),
        (lambda dq: Resolution(["a", "b", "c"]), r"a Resolution whose dq is not 3 numbers"),
        (lambda dq: Resolution(np.array(["1", "0", "0"])), r"dq is not 3 numbers: .*dtype <U1"),
        (lambda dq: Resolution(dq > 0), r"dq is not 3 numbers: .*dtype bool"),
        (lambda dq: Resolution(dq + 0j), r"dq is not 3 numbers: .*dtype complex128"),
        (lambda dq: Resolution([0.1, None, 0.0]), r"dq is not 3 numbers: .*dtype object"),
        (lambda dq: Resolution(dq, {"limit_scale": 7.0}), r"'limit_scale': the name of the joint-limit guard's"),
        (lambda dq: Resolution(dq, [1.0]), r"diagnostics of type list; expected a dict"),
        (lambda dq: Resolution(dq, {"v": dq}), r"the diagnostic 'v' = array\(.*ndarray.*real number"),
        (lambda dq: Resolution(dq, {"v": "x"}), r"the diagnostic 'v' = 'x' \(str\)"),
    ],
)  # fmt: skip
def test_what_is_not_a_command_fails_the_run_with_what_it_recorded(what, message):
    with pytest.raises(ResolverError, match=message) as info:
        simulate(experiment(resolver=Returning(what), duration=0.05))
    tr = info.value.trajectory
    assert tr.status == "failed" and tr.count == 20
    assert tr.reason.startswith("ResolverError at t = 0.020 s: resolver Returning.solve()")


class Changing(AfterTwenty):
    """After 20 steps, ``change(self, kin, ref, v_ref)``: an array it is given changed in
    place."""

    def __init__(self, change):
        self.change = change

    def after(self, res, kin, ref, v_ref):
        self.change(self, kin, ref, v_ref)
        return res


def _sub(a, b):
    a -= b


@pytest.mark.parametrize(
    "change",
    [
        lambda self, kin, ref, v: _sub(ref.p_d, kin.p),  # p = ref.p_d; p -= kin.p
        lambda self, kin, ref, v: kin.q.fill(0.0),
        lambda self, kin, ref, v: kin.J.__setitem__((0, 0), 0.0),
        lambda self, kin, ref, v: kin.H_m.__setitem__((0, 0), 1.0),
        lambda self, kin, ref, v: kin.K_b.__setitem__((0, 0), 0.0),
        lambda self, kin, ref, v: v.fill(0.0),
        lambda self, kin, ref, v: self.gains.G_b.fill(0.0),
    ],
)
def test_a_resolver_cannot_change_what_it_is_given(change):
    """The loop records the kinematics and reference a resolver is given and takes the
    servo's gains from them: changed in place they would change the record (a path error
    of 279 mm for a 2 mm run) and the physics, silently; the run fails instead."""
    exp = experiment(resolver=Changing(change), duration=0.05)
    G_b, K_b = exp.G_b.copy(), exp.robot.K_b.copy()
    with pytest.raises(ValueError, match="read-only") as info:
        simulate(exp)
    assert any("copy one before changing it" in note for note in info.value.__notes__)
    tr = info.value.trajectory
    assert tr.status == "failed" and tr.count == 20
    clean = simulate(experiment(resolver=Pinv(), duration=0.05))
    for name in ("q", "p", "pd", "e", "xi", "dq_cmd"):
        np.testing.assert_array_equal(getattr(tr, name), getattr(clean, name)[:20], err_msg=name)
    np.testing.assert_array_equal(exp.G_b, G_b)
    np.testing.assert_array_equal(exp.robot.K_b, K_b)


def test_a_resolver_set_up_by_its_recipe_has_read_only_gains_too(tmp_path):
    """A recipe sets its resolver up (build_resolver) with the gains it built: they were
    writable there, and the run, finding it set up, left them so — ``self.gains.G_b *= 3``
    tripled the run's gain (and the experiment's, for the next run) silently."""
    from conftest import ROOT

    from trep_pin.recipe import build_experiment, load_recipe

    (tmp_path / "mine.py").write_text(
        "from trep_pin.resolvers import Pinv\n"
        "class Triple(Pinv):\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        self.gains.G_b[...] *= 3.0\n"
        "        return super().solve(kin, v_ref, ref)\n"
    )
    text = (ROOT / "recipes" / "trep_r_pinv.yaml").read_text()
    text = text.replace("urdf: ../robots/", f"urdf: {ROOT}/robots/")
    text = text.replace("name: pinv", "name: mine.py:Triple").replace(
        "duration: 8.0", "duration: 0.05"
    )
    (tmp_path / "triple.yaml").write_text(text)
    exp = build_experiment(load_recipe(tmp_path / "triple.yaml"))
    G_b = exp.G_b.copy()
    with pytest.raises(ValueError, match="read-only"):
        simulate(exp)
    np.testing.assert_array_equal(exp.G_b, G_b)


def test_a_shipped_resolver_is_given_writable_arrays_a_path_its_own():
    """Only a resolver of one's own pays for read-only arrays; a path of one's own that
    writes each reference into the array it returned keeps doing so."""
    from trep_pin.paths import Reference, ReferencePath
    from trep_pin.resolvers.command import solve_step

    class Buffered(ReferencePath):
        def __init__(self, p0):
            self.p0, self.duration, self.out = p0, 0.05, np.zeros(2)

        def sample(self, t):
            self.out[:] = self.p0  # the same array every time
            return self.out, np.zeros(2)

    base = experiment(duration=0.05)
    p0 = base.robot.tip_position(base.xi0, base.q0)
    own = Scripted(lambda i, dq: dq)
    tr = simulate(experiment(resolver=own, duration=0.05, path=Buffered(p0)))
    held = simulate(experiment(resolver=Scripted(lambda i, dq: dq), duration=0.05,
                               path=Hold(p0, 0.05)))  # fmt: skip
    assert tr.completed
    np.testing.assert_array_equal(tr.dq_cmd, held.dq_cmd)
    kin = base.robot.kinematics(base.xi0, base.q0)
    solve_step(Pinv(), kin, np.zeros(2), Reference(0.0, p0, np.zeros(2)), 3)
    assert kin.q.flags.writeable and kin.J.flags.writeable


def test_diagnostics_of_numpy_scalars_are_numbers():
    diag = {"f": np.float32(0.5), "i": np.int64(2), "b": True, "a": np.array(1.5)}
    tr = simulate(experiment(resolver=Returning(lambda dq: Resolution(dq, diag)), duration=0.03))
    assert tr.completed
    for key, value in (("f", 0.5), ("i", 2.0), ("b", 1.0), ("a", 1.5)):
        assert np.all(tr.diagnostics[key][20:30] == value), key


@pytest.mark.parametrize("name", ["", "  ", 3])
def test_a_diagnostic_without_a_name_is_refused_saying_so(name):
    """A diagnostic named '' made a CSV column 'diag_' and an unnamed plot; 3 a column
    '3': refused at the first step, naming what was returned."""
    res = Returning(lambda dq: Resolution(dq, {name: 1.0}))
    with pytest.raises(ResolverError, match=rf"returned a diagnostic named {name!r}; expected"):
        simulate(experiment(resolver=res, duration=0.03))


def test_a_run_without_the_guard_sends_the_resolver_s_command():
    tr = simulate(experiment(duration=0.05, limit_guard=None))
    assert tr.completed and "limit_scale" not in tr.diagnostics
    assert np.array_equal(tr.dq_cmd[:-1], tr.dq_res[:-1]) and not tr.limited.any()


def test_the_guard_marks_exactly_the_joints_it_changed():
    def fast(i, dq):  # joint 1 past its 6 rad/s every other step
        return dq + np.array([8.0, 0.0, 0.0]) * (i % 2)

    tr = simulate(experiment(resolver=Scripted(fast), duration=0.05))
    rows = slice(0, tr.count - 1)
    changed = tr.dq_cmd[rows] != tr.dq_res[rows]
    assert changed[1::2].any(axis=1).all() and not changed[0::2].any()
    np.testing.assert_array_equal(tr.limited[rows], changed)
    assert np.all(np.abs(tr.dq_cmd[rows]) <= 6.0)


@pytest.mark.parametrize("duration", [0.051, 0.052])
def test_diagnostics_have_a_value_per_row(duration):
    tr = simulate(experiment(resolver=Scripted(lambda i, dq: dq), duration=duration))
    steps = round(duration / 1e-3)
    assert tr.count == steps + 1
    for name in ("step", "limit_scale"):
        assert tr.diagnostics[name].shape == (steps + 1,)
        assert np.isnan(tr.diagnostics[name][-1])  # the final state has no command
    np.testing.assert_array_equal(tr.diagnostics["step"][:-1], np.arange(steps))


@pytest.mark.parametrize("noise", [SensorNoise(), SensorNoise(1e-5, 1)])
def test_an_orientation_task_gets_its_rotation_reference_every_step(noise):
    import pinocchio as pin

    from trep_pin.paths import Hold, OrientationHold, TaskPath
    from trep_pin.robot import Robot
    from trep_pin.task import Task

    robot = Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x", "y", "rz")))
    xi0 = np.zeros(1)
    R_d = pin.exp3(np.array([0.0, 0.0, 0.02])) @ robot.tip_rotation(xi0, Q0)
    path = TaskPath(robot.task, Hold(robot.tip_position(xi0, Q0)[:2], 0.1), OrientationHold(R_d))
    exp = Experiment(robot, path, Pinv(), K, G_B, Q0, 0.1, Simulator(robot), start_tolerance=0.1,
                     sensor_noise=noise)  # fmt: skip
    tr = simulate(exp)
    assert tr.completed
    for i in (0, 50, tr.count - 1):
        p_d, _, R = path.reference(tr.t[i])
        np.testing.assert_allclose(tr.pd[i], p_d, atol=1e-15)
        assert tr.e_rot[i] == pytest.approx(np.linalg.norm(pin.log3(R @ tr_rotation(tr, i).T)))
    assert tr.e_rot[0] == pytest.approx(0.02) and tr.e_rot[-1] < 0.02 * np.exp(-0.9)


def tr_rotation(tr, i):
    return tr.robot.tip_rotation(tr.xi[i], tr.q[i])


def test_a_non_finite_command_stops_the_run_on_its_row():
    def nan_at_5(i, dq):
        return dq * np.nan if i == 5 else dq

    tr = simulate(experiment(resolver=Scripted(nan_at_5), duration=0.05))
    assert tr.status == "diverged"
    assert tr.reason == "resolver returned a non-finite command at t = 0.005 s"
    # no final-state row: the step was not taken, its row is the last
    assert tr.count == 6 and tr.t[-1] == pytest.approx(0.005) and np.all(np.diff(tr.t) > 0)
    assert np.isnan(tr.dq_res[-1]).all()


class DuckPath:
    """A path that is no :class:`~trep_pin.paths.ReferencePath`: asked one time at a time."""

    def __init__(self, arc):
        self.arc, self.duration = arc, arc.duration
        self.asked = []

    def sample(self, t):
        self.asked.append(t)
        return self.arc.sample(t)

    def reference(self, t):
        p, v = self.arc.sample(t)
        return p, v, None


def test_a_path_of_one_s_own_is_asked_every_step_in_order():
    exp = experiment(duration=0.45)
    path = DuckPath(exp.path)
    robot = exp.robot
    tr = simulate(Experiment(robot, path, Pinv(), K, G_B, Q0, 0.45, Simulator(robot)))
    assert tr.completed and tr.count == 451
    steps = 450  # three batches of 200: 200, 200, 50
    assert path.asked[-steps:] == [i * 1e-3 for i in range(steps)]  # after the start checks
    for i in (0, 199, 200, 449):
        np.testing.assert_array_equal(tr.pd[i], exp.path.sample(i * 1e-3)[0])


def test_the_equilibrium_follows_the_arm_under_gravity():
    """A base tilting about y under the arm's weight: ξ_eq is tracked every step (one Newton
    step from the last), and Δξ is measured from it."""
    from conftest import ROOT

    from trep_pin.equilibrium import static_equilibrium
    from trep_pin.mount import Mount, mount
    from trep_pin.paths import Line
    from trep_pin.task import Task

    base = Mount(("ry",), stiffness=[300.0], damping=[1.0], mass=1.0, com=[0.05, 0.0, 0.05],
                 inertia=[1e-3] * 3)  # fmt: skip
    robot = mount(ROOT / "robots" / "planar_4r.urdf", base, Task("tip", ("x", "y")))
    q0 = np.radians([117.0, -40.0, -35.0, -25.0])
    xi0 = static_equilibrium(robot, q0).xi
    p0 = robot.tip_position(xi0, q0)
    path = Line(p0, p0 + np.array([-0.05, 0.03]), 0.3)
    tr = simulate(Experiment(robot, path, Pinv(), K, 1.0, q0, 0.3, Simulator(robot)))
    assert tr.completed
    assert np.ptp(tr.xi_eq[:, 0]) > 1e-4  # it moves with the arm
    for i in (0, 150, tr.count - 1):
        exact = static_equilibrium(robot, tr.q[i]).xi
        np.testing.assert_allclose(tr.xi_eq[i], exact, rtol=0, atol=1e-9)
    np.testing.assert_allclose(tr.dxi, tr.xi - tr.xi_eq, atol=1e-15)


def test_sensor_noise_on_a_two_axis_base():
    """k = 2: one draw of two values per step; the trajectory keeps the true error."""
    from conftest import ROOT

    from trep_pin.mount import Mount, mount
    from trep_pin.paths import Hold
    from trep_pin.task import Task

    base = Mount(("x", "y"), stiffness=[200.0, 300.0], damping=[0.4, 0.5], mass=0.5,
                 inertia=[1e-3] * 3)  # fmt: skip
    robot = mount(ROOT / "robots" / "planar_4r.urdf", base, Task("tip", ("x", "y")))
    q0 = np.radians([117.0, -40.0, -35.0, -25.0])
    hold = Hold(robot.tip_position(np.zeros(2), q0), 0.02)
    res = Watching()
    exp = Experiment(robot, hold, res, K, np.eye(2), q0, 0.02, Simulator(robot),
                     sensor_noise=SensorNoise(1e-4, 3))  # fmt: skip
    tr = simulate(exp)
    rng = np.random.default_rng(3)
    for i, (_, dxi, p, _, ref) in enumerate(res.seen):
        w = rng.normal(0.0, 1e-4, 2)
        np.testing.assert_allclose(dxi - tr.dxi[i], w, rtol=0, atol=1e-15)
        np.testing.assert_allclose(tr.e[i], ref.p_d - tr.p[i], rtol=0, atol=1e-15)
        assert np.abs(p - tr.p[i]).max() > 0.0


def test_velocity_divergence_against_each_joint_s_own_limit(tmp_path):
    """joint1 without a velocity limit (0 in the URDF) is never diverged for speed; joint3,
    limited to 0.5 rad/s with a factor of 1, is as soon as its servo overshoots a 0.5 rad/s
    command (13.5 % for ζ_s = 1)."""
    import xml.etree.ElementTree as ET

    from trep_pin.robot import Robot
    from trep_pin.task import Task

    root = ET.parse(TREP_R_URDF).getroot()
    for j in root.iter("joint"):
        if j.get("name") in ("joint1", "joint3"):
            j.find("limit").set("velocity", "0" if j.get("name") == "joint1" else "0.5")
    path = tmp_path / "limits.urdf"
    path.write_text(ET.tostring(root, encoding="unicode"))
    robot = Robot.from_urdf(path, ["base_x"], Task("tip", ("x", "y")))
    np.testing.assert_array_equal(robot.dq_max, [0.0, 6.0, 0.5])
    hold = Hold(robot.tip_position(np.zeros(1), Q0), 0.05)

    def run(cmd, factor):
        res = Scripted(lambda i, dq: np.asarray(cmd, float))
        exp = Experiment(robot, hold, res, K, G_B, Q0, 0.05, Simulator(robot),
                         limits=Limits(0.05, factor), start_tolerance=1.0)  # fmt: skip
        return simulate(exp)

    fast = run([5.0, 0.0, 0.0], 3.0)
    assert fast.completed and np.abs(fast.dq[:, 0]).max() > 4.5
    over = run([0.0, 0.0, 0.5], 1.0)
    assert over.status == "diverged" and over.reason.startswith("joint joint3 velocity 0.5")


def test_a_path_that_changes_sample_only_is_asked_one_time_at_a_time():
    """A subclass of a built-in path that overrides ``sample`` but not ``sample_many``: the
    batch form of its parent would not agree with it."""

    class Shifted(Arc):
        def sample(self, t):
            p, v = super().sample(t)
            return p + np.array([0.0, 1e-4 * t]), v

    base = experiment().path
    path = Shifted(base.centre, base.radius, base.start_angle, base.sweep, base.direction,
                   base.duration)  # fmt: skip
    robot = make_trep_r()
    tr = simulate(Experiment(robot, path, Pinv(), K, G_B, Q0, 0.25, Simulator(robot)))
    for i in (0, 100, 249):
        np.testing.assert_array_equal(tr.pd[i], path.sample(i * 1e-3)[0])
    assert tr.pd[249, 1] != base.sample(0.249)[0][1]


@pytest.mark.parametrize("axes", [("x", "y", "rz"), ("x", "y")])
def test_sensor_noise_turns_the_measured_rotation_of_a_rotating_base(axes):
    """On a base that turns about z the noise w of the measured deflection turns the
    measured tip rotation by J_base w about the task's orientation axes (here rz), to first
    order; without orientation axes the rotation is the true one."""
    import pinocchio as pin
    from conftest import ROOT

    from trep_pin.mount import Mount, mount
    from trep_pin.run import measurement
    from trep_pin.task import Task

    base = Mount(("rz",), stiffness=50.0, damping=0.1, mass=1.0, inertia=[1e-2] * 3)
    robot = mount(ROOT / "robots" / "planar_4r.urdf", base, Task("tip", axes))
    kin = robot.kinematics(np.zeros(1), np.radians([30.0, -40.0, 20.0, 10.0]))
    sigma, seed = 2e-3, 11
    meas = measurement(robot, SensorNoise(sigma, seed))(kin)
    w = np.random.default_rng(seed).normal(0.0, sigma, 1)  # the noise drawn, independently
    np.testing.assert_allclose(meas.xi, kin.xi + w, rtol=0, atol=1e-15)
    np.testing.assert_allclose(meas.p, kin.p + kin.J_base @ w, rtol=0, atol=1e-15)
    if "rz" in axes:
        turn = (kin.J_base @ w)[axes.index("rz")]
        assert turn == pytest.approx(w[0], rel=1e-9)  # the base turns the tip about z
        np.testing.assert_allclose(meas.R, pin.exp3(np.array([0.0, 0.0, turn])) @ kin.R,
                                   rtol=0, atol=1e-14)  # fmt: skip
        assert np.abs(meas.R - kin.R).max() > 0.5 * abs(w[0]) > 0
    else:
        np.testing.assert_array_equal(meas.R, kin.R)


def test_an_error_in_a_path_of_one_s_own_ends_the_run_at_the_step_that_asked():
    """The loop asks a path for its references 200 at a time; an exception raised at
    t = 0.0105 s reaches the run at step 11, with the ten steps before it recorded (not
    at step 0 with the batch lost)."""
    from trep_pin.paths import ReferencePath

    start = experiment().path

    class Broken(ReferencePath):
        duration = 6.0

        def sample(self, t):
            if t > 0.0105:
                raise RuntimeError(f"no reference at t = {t:.4f} s")
            return start.sample(t)

    with pytest.raises(RuntimeError, match="no reference at t = 0.0110 s") as info:
        simulate(experiment(path=Broken(), duration=0.05))
    tr = info.value.trajectory
    assert tr.failed and tr.count >= 11
    np.testing.assert_allclose(tr.t[:11], np.arange(11) * 1e-3, rtol=0, atol=1e-15)
    assert np.isfinite(tr.dq_cmd[:11]).all()


def test_the_guard_marks_only_the_joints_it_changed_when_one_keeps_its_command():
    """With the last two links in line (q3 = 0) the self-motion n_b leaves joint 1 still
    (its cofactor vanishes): a command too fast along n_b is brought within the limits by
    changing joints 2 and 3 alone, and only they are marked."""

    class Kicked(Pinv):
        def solve(self, kin, v_ref, ref):
            dq = super().solve(kin, v_ref, ref).dq
            if ref.t == 0.0:
                dq = dq + 8.0 * kin.n_b / np.abs(kin.n_b).max()  # joint 3 past its 6 rad/s
            return Resolution(dq)

    robot = make_trep_r()
    q0 = np.array([0.5, 1.0, 0.0])
    path = Arc.through(robot.tip_position(np.zeros(1), q0), radius=0.05, duration=6.0)
    exp = Experiment(robot, path, Kicked(), K, G_B, q0, 0.003, Simulator(robot))
    tr = simulate(exp)
    assert robot.kinematics(tr.xi[0], tr.q[0]).n_b[0] == 0.0
    changed = tr.dq_cmd[0] != tr.dq_res[0]
    assert changed.tolist() == [False, True, True]
    np.testing.assert_array_equal(tr.limited[0], changed)


@pytest.mark.parametrize(
    "change, field, words",
    [
        ({"K": -10.0}, "gains.K", "positive semi-definite"),
        ({"K": np.nan}, "gains.K", "finite"),
        ({"G_b": -10.0}, "gains.g_b", "positive semi-definite"),
        ({"G_b": [[np.inf]]}, "gains.g_b", "finite"),
        ({"q0": [np.nan, 0.0, 0.0]}, "initial.q_deg", "finite joint positions"),
        ({"sensor_noise": lambda: SensorNoise(seed=-1)}, "simulation.sensor_noise.seed", "seed"),
        ({"sensor_noise": lambda: SensorNoise(seed=1.5)}, "simulation.sensor_noise.seed", "seed"),
        ({"sensor_noise": lambda: SensorNoise(seed=True)}, "simulation.sensor_noise.seed", "seed"),
        ({"limits": lambda: Limits(max_deflection=np.nan)}, "simulation.limits.max_deflection", "> 0"),
        ({"limits": lambda: Limits(max_velocity_factor=0.0)}, "simulation.limits.max_velocity_factor", "> 0"),
        ({"path": lambda: Hold([np.nan, 0.2], 1.0)}, "path", "start is not finite"),
        ({"sensor_noise": lambda: SensorNoise("1e-4")}, "simulation.sensor_noise.deflection", "standard deviation"),
        ({"limits": lambda: Limits(max_deflection=True)}, "simulation.limits.max_deflection", "> 0"),
        ({"K": "10"}, "gains.K", "expected numbers"),
        ({"q0": np.array([2.43, -0.93, -1.05])}, None, None),  # a copy, checked: not aliased
    ],
)  # fmt: skip
def test_an_experiment_refuses_what_a_recipe_refuses(change, field, words):
    """Made in Python, an experiment is checked as a recipe is: a negative or nan gain, a
    nan start, a seed that is not a natural number, a nan threshold, a nan path once ran
    (a nan path as a divergence blamed on the resolver)."""
    from trep_pin.exceptions import TrepPinError

    ((key, value),) = change.items()
    kwargs = {}
    if words is None:  # accepted: the experiment's own copy, read-only
        exp = experiment(duration=0.1, start_tolerance=10.0)
        assert not np.shares_memory(exp.q0, Q0) and not exp.q0.flags.writeable
        return
    with pytest.raises(TrepPinError, match=words) as info:
        value = value() if callable(value) else value
        if key in ("K", "G_b", "q0"):
            robot = make_trep_r()
            args = {"K": K, "G_b": G_B, "q0": Q0, key: value}
            path = Arc.through(robot.tip_position(np.zeros(1), Q0), radius=0.08, duration=6.0)
            Experiment(robot, path, Pinv(), args["K"], args["G_b"], args["q0"], 0.1,
                       Simulator(robot), start_tolerance=10.0)  # fmt: skip
        else:
            kwargs[key] = value
            experiment(duration=0.1, start_tolerance=10.0, **kwargs)
    assert info.value.field == field


@pytest.mark.parametrize(
    "change, field, words",
    [
        ({"resolver": Pinv}, "resolver.name", r"the class itself: write Pinv\(\)"),
        ({"sensor_noise": {"deflection": 1e-4}}, "simulation.sensor_noise", "expected a SensorNoise"),
        ({"limits": {"max_deflection": 0.01}}, "simulation.limits", "expected a Limits"),
        ({"validity": {"tracking_error": 0.1}}, "validity", "expected a ValidityCriteria"),
        ({"duration": float("inf")}, "simulation.duration", "finite number > 0"),
        ({"duration": "1"}, "simulation.duration", "finite number > 0"),
        ({"duration": 0.0004}, "simulation.duration", "shorter than one control period"),
        ({"duration": 1.0006}, "simulation.duration", r"1000.6 control periods .* e.g. 1 or 1.001 s"),
        ({"start_tolerance": -1.0}, "simulation.start_tolerance", "distance >= 0"),
        ({"start_tolerance": float("nan")}, "simulation.start_tolerance", "distance >= 0"),
        ({"name": 3}, "name", "expected a string"),
        ({"simulator": "other"}, "simulation", "built for another Robot object"),
    ],
)  # fmt: skip
def test_an_experiment_names_the_part_given_wrong(change, field, words):
    """A part of another kind (a resolver class, a dict for a dataclass), a duration that is
    not a whole number of periods (1.0006 s ran 1001 steps, to 1.001 s, unsaid) or shorter
    than one (0 rows, completed and clean), a negative tolerance, and a simulator built for
    another robot (the physics that one's, the controller this one's: clean, and wrong) are
    refused, each naming its key; before, raw TypeErrors and AttributeErrors."""
    from trep_pin.exceptions import TrepPinError

    ((key, value),) = change.items()
    robot = make_trep_r()
    path = Arc.through(robot.tip_position(np.zeros(1), Q0), radius=0.08, duration=6.0)
    args = {"resolver": Pinv(), "duration": 0.1, "simulator": Simulator(robot), key: value}
    if key == "simulator":
        args[key] = Simulator(make_trep_r())  # the same URDF, another Robot
    with pytest.raises(TrepPinError, match=words) as info:
        Experiment(
            robot, path, args.pop("resolver"), K, G_B, Q0, **{"start_tolerance": 10.0, **args}
        )
    assert info.value.field == field


def test_an_experiment_keeps_copies_of_the_arrays_it_is_given():
    """Three experiments made in a loop over one gain array each keep their own gain (they
    all ran with the last one's), and an edit of the caller's arrays after the checks
    changes nothing (a negative K, a start off the path ran)."""
    robot = make_trep_r()
    path = Arc.through(robot.tip_position(np.zeros(1), Q0), radius=0.08, duration=6.0)
    G, k, q0 = np.array([[1.0]]), np.diag([10.0, 10.0]), Q0.copy()
    made = []
    for g in (1.0, 10.0, 100.0):
        G[0, 0] = g
        made.append(Experiment(robot, path, Pinv(), k, G, q0, 0.1, Simulator(robot)))
    k[:] = -10.0
    q0[0] += 0.3
    assert [e.G_b[0, 0] for e in made] == [1.0, 10.0, 100.0]
    assert all((e.K == np.diag([10.0, 10.0])).all() and (e.q0 == Q0).all() for e in made)
    for key in ("q0", "K", "G_b", "xi0", "xi_rate0", "xi_offset", "xi_eq"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(made[0], key)[...] = 0.0


class OwnPath(ReferencePath):
    """The experiment's path, with ``change(t, p, v)`` made of its rows, one at a time."""

    def __init__(self, inner, change):
        self.inner, self.change, self.duration = inner, change, inner.duration

    def sample(self, t):
        p, v = self.inner.sample(t)
        return self.change(t, p, v)


class OwnManyPath(OwnPath):
    """:class:`OwnPath` with a ``sample_many`` (asked 200 rows at a time), a row short from
    0.2 s on if ``short``."""

    short = False

    def sample_many(self, t):
        rows = [self.sample(float(ti)) for ti in t]
        p, v = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
        return (p[:-1], v[:-1]) if self.short and t[0] > 0.1 else (p, v)


@pytest.mark.parametrize(
    "change, at, error, words, many",
    [
        (lambda t, p, v: (list(p), list(v)), None, None, None, False),  # lists: numbers alike
        (lambda t, p, v: (p, v * np.nan) if t >= 0.05 else (p, v), 50, "SimulationError",
         "gave a reference that is not finite at t = 0.050 s", False),
        (lambda t, p, v: (p, v * np.nan) if t >= 0.05 else (p, v), 50, "SimulationError",
         "gave a reference that is not finite at t = 0.050 s", True),
        (lambda t, p, v: (np.append(p, 0.0), v) if t >= 0.03 else (p, v), 30, "DimensionError",
         r"positions of shape \(1, 3\)", False),  # one at a time: another size from 0.03 s
        (lambda t, p, v: p if t >= 0.04 else (p, v), 40, "DimensionError",
         r"OwnPath.sample\(0.04\) returned array\(\[.*expected a pair", False),  # p_d alone
    ],
)  # fmt: skip
def test_a_path_of_ones_own_that_gives_bad_rows_fails_the_run_where_it_does(
    change, at, error, words, many
):
    """Rows of another size or non-finite ones from a path of one's own: the run fails at
    their step (a sample_many's chunk: at its first), saying what the path gave; lists are
    numbers like arrays."""
    base = experiment(duration=0.3)
    exp = experiment(duration=0.3, path=(OwnManyPath if many else OwnPath)(base.path, change))
    if at is None:
        tr = simulate(exp)
        np.testing.assert_array_equal(tr.dq_cmd, simulate(base).dq_cmd)
        return
    with pytest.raises(Exception, match=words) as info:
        simulate(exp)
    tr = info.value.trajectory
    step = 0 if many else at  # sample_many: its chunk of steps 0 to 199 is refused at its first
    assert tr.status == "failed" and tr.count == step
    assert tr.reason.startswith(
        f"{error} at t = {step * 1e-3:.3f} s: path: {type(exp.path).__name__}"
    )


def test_a_sample_many_a_row_short_fails_the_run_at_its_chunk():
    base = experiment(duration=0.3)
    path = OwnManyPath(base.path, lambda t, p, v: (p, v))
    path.short = True
    exp = experiment(duration=0.3, path=path)
    with pytest.raises(
        DimensionError, match=r"shape \(99, 2\) .* for 100 time\(s\) from t = 0.200 s"
    ):
        simulate(exp)


def test_a_path_whose_sample_gives_the_position_alone_says_what_it_must_give():
    """``sample()`` returning ``p_d`` only was unpacked into two scalars: 'path: has ()
    coordinates (its velocity ())'."""
    from trep_pin.exceptions import DimensionError
    from trep_pin.paths import ReferencePath

    class PositionOnly(ReferencePath):
        duration = 1.0

        def sample(self, t):
            return make_trep_r().tip_position(np.zeros(1), Q0)

    with pytest.raises(DimensionError, match=r"PositionOnly.sample\(0\) returned .*expected "
                                             r"a pair \(p_d, v_d\), 2 values each"):  # fmt: skip
        experiment(path=PositionOnly())
