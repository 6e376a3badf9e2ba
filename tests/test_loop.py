"""The control loop (trep_pin.run) against what it must do, from outside.

What the controller measures under sensor noise (the deflection and the tip
position fed back in eq. 23), the divergence tests of each limit, the
recorded rows against the state and the reference.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import Q0, make_trep_r

from trep_pin.experiment import Experiment, Limits, SensorNoise
from trep_pin.paths import Arc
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
    path = Arc.through(robot.tip_position(np.zeros(1), Q0), radius=0.08, duration=6.0)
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
    assert "beyond 1.2 (velocity limit x factor)" in tr.reason
    # the last row is the state past the limit, the step after which the run stopped
    assert np.abs(tr.dq[:-1]).max() <= 1.2 < np.abs(tr.dq[-1]).max()
    assert 5.0 < tr.t[-1] < 6.0


def test_a_deflection_beyond_the_limit_diverges():
    tr = simulate(experiment(duration=2.0, limits=Limits(2e-4, 3.0)))
    assert tr.status == "diverged" and tr.reason.startswith("base deflection")
    assert "beyond 0.0002" in tr.reason
    assert np.abs(tr.xi[:-1]).max() <= 2e-4 < np.abs(tr.xi).max() + 1e-3


@pytest.mark.parametrize("limits", [Limits(np.inf, np.inf), Limits()])
def test_within_the_limits_the_run_completes(limits):
    tr = simulate(experiment(duration=0.5, limits=limits))
    assert tr.completed and tr.count == 501
