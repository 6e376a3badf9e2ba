r"""Free vibration of the compliant base with the arm held still.

The paper identifies its base from a damped free response (logarithmic
decrement): natural frequency 12.66 rad/s, damping ratio 0.011.
:func:`free_response` simulates that experiment on a model and
:func:`damped_oscillation` reads frequency and damping off the signal, the
same way.
"""

from __future__ import annotations

import math

import numpy as np

from .equilibrium import static_equilibrium
from .robot import Robot
from .simulation import Simulator


def free_response(
    robot: Robot, q: np.ndarray, xi0: float = 5e-3, duration: float = 5.0, **simulator
) -> tuple[np.ndarray, np.ndarray]:
    """Base coordinate 0 released ``xi0`` [m or rad] from its static equilibrium, arm held.

    Returns:
        Time [s] and deflection of the first base coordinate, one sample per
        control period.
    """
    sim = Simulator(robot, **simulator)
    q = robot.check_arm(q)
    xi_eq = static_equilibrium(robot, q).xi  # under gravity the base sags: release about that
    xi = xi_eq.copy()
    xi[0] += xi0
    sim.reset(xi, q)
    steps = int(round(duration / sim.control_period))
    x = np.empty(steps + 1)
    x[0] = xi0
    hold = np.zeros(robot.n)
    for i in range(steps):
        sim.step(hold)
        x[i + 1] = sim.xi[0] - xi_eq[0]
    return sim.control_period * np.arange(steps + 1), x


def damped_oscillation(t: np.ndarray, x: np.ndarray) -> tuple[float, float]:
    r"""Damped angular frequency [rad/s] and damping ratio of a free decay.

    Frequency from the zero crossings (linear interpolation), damping ratio
    from the logarithmic decrement :math:`\delta` of the positive peaks
    (parabolic refinement): :math:`\zeta = \delta/\sqrt{4\pi^2 + \delta^2}`.
    """
    s = np.sign(x)
    i = np.flatnonzero(s[:-1] * s[1:] < 0)
    if i.size < 3:
        raise ValueError("too few zero crossings to measure a frequency")
    tz = t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])
    omega_d = math.pi * (tz.size - 1) / (tz[-1] - tz[0])
    k = np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]) & (x[1:-1] > 0)) + 1
    if k.size < 2:
        raise ValueError("too few peaks to measure a damping ratio")
    y0, y1, y2 = x[k - 1], x[k], x[k + 1]
    peaks = y1 + (y0 - y2) ** 2 / (8.0 * (2 * y1 - y0 - y2))
    delta = math.log(peaks[0] / peaks[-1]) / (peaks.size - 1)
    return omega_d, delta / math.sqrt(4 * math.pi**2 + delta**2)
