r"""The closed loop against its linearised closed form.

Holding the tip still, the base's momentum balance along x is

.. math:: \frac{d}{dt}(H_b \dot\xi + H_{bm}\dot q) = -k_b \xi - d_b \dot\xi.

The tip feedback of eq. (23) sees the deflection: with
:math:`z = p_{arm,x} - p_{d,x}`, the pseudoinverse part gives
:math:`\dot z = -K(z + \Delta\xi)` and :math:`H_{bm}\dot q = c\,\dot z + g\,\Delta\xi`,
where :math:`c = H_{bm} J^+ e_x` and :math:`g` is the damping the resolver's
null-space part injects (0 for ``pinv``, :math:`b_b\det J_{vs}\,g_b` for
``pinv_sc``).  Eliminating :math:`z`:

.. math:: (H_b s^2 + (d_b + g) s + k_b)(s + K) - c K s^2 = 0.

``exact`` makes :math:`H_{bm}\dot q = g_b\Delta\xi` whatever the tracking
does, so :math:`H_b s^2 + (d_b + g_b)s + k_b = 0`.  The simulated envelope
must grow or decay at the real part of the oscillatory roots: a check of the
paper's claim that eq. (7) injects the damping :math:`G_b`, of the
destabilising effect of the deflection feedback, and of the whole loop
(resolver, feedback, servo, ABA) at once.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from trep_pin import Experiment, Hold, Robot, Simulator, Task, make_resolver, simulate
from trep_pin.resolvers import pinv_apply

ROOT = Path(__file__).resolve().parents[1]
Q = np.radians([90.0, -60.0, -60.0])  # regular: det J_vs = 4.0e-4, far from both singularities
XI0 = 1.0e-3  # [m]


def envelope_rate(t, x, t0=0.2):
    """Exponential rate [1/s] of the peaks of |x(t)| after t0 (log-linear fit)."""
    a = np.abs(x)
    i = np.nonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:]) & (t[1:-1] > t0))[0] + 1
    assert i.size >= 4, "too few peaks to fit"
    return np.polyfit(t[i], np.log(a[i]), 1)[0]


def hold_run(resolver, duration, K=10.0, g_b=10.0):
    robot = Robot.from_urdf(ROOT / "robots" / "trep_r.urdf", ["base_x"], Task("tip", ("x", "y")))
    p_d = robot.tip_position(np.zeros(1), Q)  # hold the tip where it is with the base at rest
    exp = Experiment(
        robot, Hold(p_d, duration), resolver, K, g_b, Q, duration, Simulator(robot),
        xi0=[XI0], start_tolerance=2 * XI0,
    )  # fmt: skip
    kin = robot.kinematics(np.zeros(1), Q)
    c = float((kin.H_bm @ pinv_apply(kin.J, np.array([1.0, 0.0])))[0])
    return simulate(exp), kin, c, robot


def expected_rate(robot, kin, c, K, injected):
    """Real part of the oscillatory root pair of the linearised closed loop."""
    d, k, m = robot.D_b[0, 0], robot.K_b[0, 0], kin.H_b[0, 0]
    base = np.array([m, d + injected, k])
    poly = np.polyadd(np.polymul(base, [1.0, K]), [-c * K, 0.0, 0.0])
    roots = np.roots(poly)
    return float(roots[np.argmax(np.abs(roots.imag))].real)


def test_pinv_feedback_of_the_deflected_tip_pumps_the_base():
    tr, kin, c, robot = hold_run(make_resolver("pinv"), 1.5)
    sigma = expected_rate(robot, kin, c, 10.0, 0.0)
    assert sigma > 1.0  # the lagged feedback K c = 5.7 N s/m outweighs d_b = 0.33 N s/m
    assert envelope_rate(tr.t, tr.dxi[:, 0]) == pytest.approx(sigma, rel=0.04)


def test_without_feedback_pinv_leaves_the_natural_damping():
    tr, kin, c, robot = hold_run(make_resolver("pinv"), 3.0, K=0.0)
    sigma = expected_rate(robot, kin, c, 0.0, 0.0)  # -0.139 1/s: zeta = 0.011
    assert envelope_rate(tr.t, tr.dxi[:, 0]) == pytest.approx(sigma, rel=0.04)


def test_exact_injects_g_b():
    tr, kin, c, robot = hold_run(make_resolver("exact"), 1.0)
    # H_bm dq = g_b dxi exactly (eq. 9): the feedback term K c cancels out
    sigma = expected_rate(robot, kin, 0.0, 0.0, 10.0)
    assert envelope_rate(tr.t, tr.dxi[:, 0]) == pytest.approx(sigma, rel=0.04)


@pytest.mark.parametrize("b_b", [2500.0, 5000.0])
def test_pinv_sc_constant_injects_b_b_det_g_b(b_b):
    tr, kin, c, robot = hold_run(make_resolver("pinv_sc", {"mode": "constant", "b_b": b_b}), 1.5)
    injected = b_b * kin.det_Jvs * 10.0  # [N s/m]
    sigma = expected_rate(robot, kin, c, 10.0, injected)
    assert envelope_rate(tr.t, tr.dxi[:, 0]) == pytest.approx(sigma, rel=0.04)


def test_pinv_sc_with_the_wrong_sign_of_b_b_excites():
    tr, kin, c, robot = hold_run(
        make_resolver("pinv_sc", {"mode": "constant", "b_b": -1000.0}), 1.2
    )
    injected = -1000.0 * kin.det_Jvs * 10.0
    sigma = expected_rate(robot, kin, c, 10.0, injected)
    assert sigma > 2.0
    assert envelope_rate(tr.t, tr.dxi[:, 0]) == pytest.approx(sigma, rel=0.04)
