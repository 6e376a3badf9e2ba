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


def test_offsets_before_the_first_arm_joint_count_and_the_base_origin_is_the_origin(tmp_path):
    """TREP-R with its base joint placed at (0.2, 0.1, 0) in the world and joint 1 at
    (0, 0.03, 0) on the base: the origin is the base joint's, and the radius takes the
    3 cm offset, the three links and the base's travel — and no configuration passes it."""
    import xml.etree.ElementTree as ET

    root = ET.parse(ROOT / "robots" / "trep_r.urdf").getroot()
    for name, xyz in (("base_x", "0.2 0.1 0"), ("joint1", "0 0.03 0")):
        joint = next(j for j in root.iter("joint") if j.get("name") == name)
        joint.find("origin").set("xyz", xyz)
    path = tmp_path / "offset.urdf"
    path.write_text(ET.tostring(root, encoding="unicode"))
    r = Robot.from_urdf(path, ["base_x"], Task("tip", ("x", "y")))
    origin, radius = reach_bound(r)
    np.testing.assert_allclose(origin, [0.2, 0.1, 0.0], atol=1e-15)
    assert radius == pytest.approx(0.03 + 3 * LINK + r.xi_max[0], rel=1e-12)
    rng = np.random.default_rng(1)
    for _ in range(200):
        xi = rng.uniform(r.xi_min, r.xi_max)
        assert np.linalg.norm(r.tip_position(xi, random_arm_q(r, rng)) - origin[:2]) <= radius
