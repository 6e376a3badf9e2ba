r"""A reference path of one's own, outside the trep-pin package: a figure eight.

The lemniscate of Gerono through the start point :math:`p_0`, traced once in
``duration`` seconds with the quintic time law :math:`s(t)` (zero velocity
and acceleration at both ends),

.. math:: p_d = p_0 + \big(a \sin\theta,\; \tfrac a2 \sin 2\theta\big),
          \qquad \theta = 2\pi s(t),

so the tip leaves :math:`p_0` and comes back to it, crossing it once on the
way.  A path implements :meth:`~trep_pin.paths.ReferencePath.sample`
(:math:`p_d`, :math:`v_d`) and, to be sampled many steps at a time, may
implement ``sample_many`` with the same numbers (the control loop then asks
for 200 rows at once).

Use it from Python (``Experiment(robot, FigureEight(p0, 0.05, 6.0), ...)``);
run this file to see TREP-R follow it with the paper's vibration suppression.
"""

from __future__ import annotations

import math

import numpy as np

from trep_pin import ReferencePath
from trep_pin.paths import check_timing, time_law, time_law_many


class FigureEight(ReferencePath):
    """A figure eight of half-width ``size`` [m] through ``start``, in the x-y plane.

    Args:
        start: Start (and end) point, task coordinates (2-D or 3-D) [m].
        size: Half-width :math:`a` [m].
        duration: Time to trace it once [s].
    """

    def __init__(self, start, size: float, duration: float):
        check_timing(duration, "smooth")
        self.start = np.asarray(start, dtype=float).reshape(-1)
        self.size = float(size)
        self.duration = float(duration)

    def sample(self, t):
        s, ds = time_law(t, self.duration, "smooth")
        th, dth = 2.0 * math.pi * s, 2.0 * math.pi * ds
        a = self.size
        p, v = self.start.copy(), np.zeros_like(self.start)
        p[0] += a * math.sin(th)
        p[1] += 0.5 * a * math.sin(2.0 * th)
        v[0] = a * math.cos(th) * dth
        v[1] = a * math.cos(2.0 * th) * dth
        return p, v

    def sample_many(self, t):
        s, ds = time_law_many(t, self.duration, "smooth")
        th, dth = 2.0 * math.pi * s, 2.0 * math.pi * ds
        a = self.size
        p = np.tile(self.start, (th.shape[0], 1))
        v = np.zeros_like(p)
        # math.sin and math.cos per element, as sample() does: the same numbers
        sin, cos = np.array([math.sin(x) for x in th]), np.array([math.cos(x) for x in th])
        sin2 = np.array([math.sin(2.0 * x) for x in th])
        cos2 = np.array([math.cos(2.0 * x) for x in th])
        p[:, 0] += a * sin
        p[:, 1] += 0.5 * a * sin2
        v[:, 0] = a * cos * dth
        v[:, 1] = a * cos2 * dth
        return p, v

    def __repr__(self):
        return f"FigureEight(start={self.start.round(6).tolist()}, size={self.size}, duration={self.duration})"


def main() -> None:
    from pathlib import Path

    from trep_pin import Experiment, Robot, Simulator, Task, make_resolver, simulate, summarize

    root = Path(__file__).resolve().parents[1]
    robot = Robot.from_urdf(root / "robots" / "trep_r.urdf", ["base_x"], Task("tip", ("x", "y")))
    q0 = np.radians([139.0, -53.0, -60.0])
    path = FigureEight(robot.tip_position([0.0], q0), size=0.05, duration=6.0)
    for name, params in (("pinv", {}), ("pinv_sc", {"mode": "damped", "lam": 3e-5})):
        exp = Experiment(robot, path, make_resolver(name, params), K=10.0, G_b=10.0, q0=q0,
                         duration=8.0, simulator=Simulator(robot))  # fmt: skip
        tr = simulate(exp)
        s = summarize(tr)
        print(
            f"{name}: {tr.status}, max |dxi| {s.max_abs_xi * 1e3:.2f} mm, late RMS "
            f"{s.rms_xi_last_2s * 1e3:.3f} mm, max tracking error {s.max_e_track * 1e3:.2f} mm"
        )


if __name__ == "__main__":
    main()
