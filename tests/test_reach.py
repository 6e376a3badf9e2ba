"""Tests of the reach bound (trep_pin.reach) and of the path check built on it."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import LINK, Q0, ROOT, make_trep_r, random_arm_q

from trep_pin.exceptions import SimulationError
from trep_pin.experiment import Experiment
from trep_pin.paths import Arc
from trep_pin.reach import reach_bound
from trep_pin.resolvers import make_resolver
from trep_pin.robot import Robot
from trep_pin.simulation import Simulator
from trep_pin.task import Task


def test_trep_r_reaches_its_three_links_and_the_base_travel():
    r = make_trep_r()
    origin, radius = reach_bound(r)
    np.testing.assert_array_equal(origin, np.zeros(3))
    assert radius == pytest.approx(3 * LINK + r.xi_max[0], rel=1e-12)


@pytest.mark.parametrize(("urdf", "axes"), [("trep_r.urdf", "xy"), ("vertical_3r.urdf", "xz")])
def test_no_configuration_puts_the_frame_beyond_the_bound(urdf, axes, rng):
    """At random configurations and base positions (within their limits) the task frame is
    within the bound, and the stretched arm at the end of the base's travel comes close."""
    r = Robot.from_urdf(ROOT / "robots" / urdf, ["base_x"], Task("tip", tuple(axes)))
    origin, radius = reach_bound(r)
    origin = origin[r.task.rows]
    far = 0.0
    for _ in range(300):
        xi = rng.uniform(r.xi_min, r.xi_max)
        d = np.linalg.norm(r.tip_position(xi, random_arm_q(r, rng)) - origin)
        assert d <= radius * (1 + 1e-12)
        far = max(far, d)
    stretched = np.linalg.norm(r.tip_position(r.xi_max, np.zeros(r.n)) - origin)
    assert stretched == pytest.approx(radius, rel=0.05) and far > 0.7 * radius


def test_a_path_beyond_reach_is_refused_and_one_within_runs():
    r = make_trep_r()
    p0 = r.tip_position([0.0], Q0)

    def experiment(radius):
        path = Arc.through(p0, radius, duration=1.0)
        return Experiment(r, path, make_resolver("pinv"), K=1.0, G_b=0.0, q0=Q0, duration=1.0,
                          simulator=Simulator(r))  # fmt: skip

    experiment(0.08)
    with pytest.raises(SimulationError, match=r"unreachable path: at t = .* 0\.35 m") as info:
        experiment(0.25)
    assert info.value.field == "path"
