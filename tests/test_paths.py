"""Tests of the reference paths (trep_pin.paths)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trep_pin.exceptions import DimensionError, TrepPinError
from trep_pin.paths import (
    Arc,
    Hold,
    Line,
    OrientationHold,
    Slerp,
    TaskPath,
    rotation_from_rpy,
    time_law,
)
from trep_pin.task import Task

START = np.array([0.021, 0.209])  # [m], about TREP-R's start tip position
RADIUS = 0.08  # [m]


def fd_velocity(path, t, eps=1e-6):
    return (path.sample(t + eps)[0] - path.sample(t - eps)[0]) / (2.0 * eps)


def interior_times(duration, count=9):
    return np.linspace(0.0, duration, count + 2)[1:-1]


# ----------------------------------------------------------------------- arc


@pytest.mark.parametrize("start_angle", [0.0, 1.0, -2.5])
def test_arc_through_starts_at_start(start_angle):
    arc = Arc.through(START, RADIUS, start_angle)
    np.testing.assert_allclose(arc.sample(0.0)[0], START, atol=1e-15)
    expected_centre = START - RADIUS * np.array([math.cos(start_angle), math.sin(start_angle)])
    np.testing.assert_allclose(arc.centre, expected_centre, atol=1e-15)


def test_paper_circle_centre_is_to_minus_x():
    arc = Arc.through(START, RADIUS, 0.0)
    np.testing.assert_allclose(arc.centre, START - [RADIUS, 0.0], atol=1e-15)


@pytest.mark.parametrize("timing", ["linear", "smooth"])
@pytest.mark.parametrize("direction", ["ccw", "cw"])
def test_arc_radius_constant_and_closes(timing, direction):
    arc = Arc.through(START, RADIUS, 0.3, duration=6.0, direction=direction, timing=timing)
    for t in np.linspace(0.0, 6.0, 61):
        p, _ = arc.sample(t)
        assert np.linalg.norm(p - arc.centre) == pytest.approx(RADIUS, rel=1e-12)
    np.testing.assert_allclose(arc.sample(6.0)[0], START, atol=1e-12)


@pytest.mark.parametrize("timing", ["linear", "smooth"])
@pytest.mark.parametrize("direction", ["ccw", "cw"])
def test_arc_velocity_is_derivative_of_position(timing, direction):
    arc = Arc.through(START, RADIUS, 0.0, sweep=1.5 * math.pi, duration=4.0,
                      direction=direction, timing=timing)  # fmt: skip
    for t in interior_times(4.0):
        _, v = arc.sample(t)
        np.testing.assert_allclose(v, fd_velocity(arc, t), atol=1e-8)
        p, _ = arc.sample(t)
        assert abs(v @ (p - arc.centre)) < 1e-12  # tangent to the circle


def test_arc_linear_timing_constant_speed():
    arc = Arc.through(START, RADIUS, 0.0, duration=6.0, timing="linear")
    speed = 2.0 * math.pi * RADIUS / 6.0
    for t in interior_times(6.0):
        assert np.linalg.norm(arc.sample(t)[1]) == pytest.approx(speed, rel=1e-12)


def test_arc_direction():
    ccw = Arc.through(START, RADIUS, 0.0, direction="ccw")
    cw = Arc.through(START, RADIUS, 0.0, direction="cw")
    # at angle 0 the centre is to -x: ccw moves toward +y, cw toward -y
    assert ccw.sample(0.1)[1][1] > 0.0 and ccw.sample(0.1)[0][1] > START[1]
    assert cw.sample(0.1)[1][1] < 0.0 and cw.sample(0.1)[0][1] < START[1]
    # mirror images of each other about the x axis through the start
    for t in interior_times(6.0):
        a, b = ccw.sample(t)[0], cw.sample(t)[0]
        assert a[0] == pytest.approx(b[0], abs=1e-15)
        assert a[1] - START[1] == pytest.approx(START[1] - b[1], abs=1e-15)
    # a quarter of the ccw circle reaches the top of it
    np.testing.assert_allclose(ccw.sample(1.5)[0], ccw.centre + [0.0, RADIUS], atol=1e-12)


def test_arc_holds_end_after_duration():
    arc = Arc.through(START, RADIUS, 0.0, sweep=math.pi / 2, duration=2.0)
    end = arc.centre + [0.0, RADIUS]
    for t in (2.0, 2.5, 100.0):
        p, v = arc.sample(t)
        np.testing.assert_allclose(p, end, atol=1e-12)
        np.testing.assert_array_equal(v, 0.0)
    p, v = arc.sample(-1.0)  # before the start it holds the start
    np.testing.assert_allclose(p, START, atol=1e-15)
    np.testing.assert_array_equal(v, 0.0)


def test_arc_in_another_plane_keeps_other_coordinates():
    start = np.array([0.1, 0.2, 0.3])
    arc = Arc.through(start, RADIUS, 0.0, plane=(0, 2), duration=1.0)
    for t in interior_times(1.0):
        p, v = arc.sample(t)
        assert p[1] == 0.2 and v[1] == 0.0
        assert math.hypot(p[0] - arc.centre[0], p[2] - arc.centre[2]) == pytest.approx(RADIUS)


def test_arc_sample_returns_fresh_arrays():
    arc = Arc.through(START, RADIUS)
    p, _ = arc.sample(0.0)
    p += 1.0
    np.testing.assert_allclose(arc.sample(0.0)[0], START, atol=1e-15)


def test_arc_repr():
    r = repr(Arc.through(START, RADIUS, direction="cw"))
    assert r.startswith("Arc(") and "radius=0.08" in r and "'cw'" in r


# ---------------------------------------------------------------------- line


@pytest.mark.parametrize("timing", ["linear", "smooth"])
def test_line_endpoints_and_velocity(timing):
    a, b = np.array([0.0, 0.1]), np.array([0.2, -0.1])
    line = Line(a, b, duration=2.0, timing=timing)
    np.testing.assert_allclose(line.sample(0.0)[0], a, atol=1e-15)
    np.testing.assert_allclose(line.sample(2.0)[0], b, atol=1e-15)
    np.testing.assert_allclose(line.sample(5.0)[0], b, atol=1e-15)
    np.testing.assert_array_equal(line.sample(5.0)[1], 0.0)
    for t in interior_times(2.0):
        p, v = line.sample(t)
        np.testing.assert_allclose(v, fd_velocity(line, t), atol=1e-8)
        # on the segment
        d, e = p - a, b - a
        assert d[0] * e[1] - d[1] * e[0] == pytest.approx(0.0, abs=1e-15)
    if timing == "linear":
        np.testing.assert_allclose(line.sample(1.0)[1], (b - a) / 2.0, atol=1e-15)
    else:
        np.testing.assert_allclose(line.sample(0.0)[1], 0.0, atol=1e-15)
        np.testing.assert_allclose(line.sample(1.0)[0], (a + b) / 2.0, atol=1e-15)


def test_line_mismatched_ends():
    with pytest.raises(DimensionError, match="start has 2 coordinates, end 3"):
        Line([0.0, 0.0], [1.0, 1.0, 1.0], 1.0)


# ---------------------------------------------------------------------- hold


def test_hold_is_constant():
    hold = Hold([0.1, 0.2], duration=3.0)
    for t in (0.0, 1.0, 3.0, 10.0):
        p, v = hold.sample(t)
        np.testing.assert_array_equal(p, [0.1, 0.2])
        np.testing.assert_array_equal(v, [0.0, 0.0])
    assert hold.duration == 3.0


# ------------------------------------------------------------------ time law


def test_time_law_smooth():
    T = 3.0
    assert time_law(0.0, T, "smooth") == (0.0, 0.0)
    assert time_law(T, T, "smooth") == (1.0, 0.0)
    s_end, ds_end = time_law(T - 1e-9, T, "smooth")
    assert s_end == pytest.approx(1.0) and abs(ds_end) < 1e-12
    s_mid, ds_mid = time_law(T / 2, T, "smooth")
    assert s_mid == pytest.approx(0.5)
    assert ds_mid == pytest.approx(15.0 / 8.0 / T)  # peak rate of the quintic
    eps = 1e-6
    for t in interior_times(T):
        s_p, _ = time_law(t + eps, T, "smooth")
        s_m, _ = time_law(t - eps, T, "smooth")
        assert time_law(t, T, "smooth")[1] == pytest.approx((s_p - s_m) / (2 * eps), rel=1e-6)
    # zero acceleration at both ends: rate flat to second order
    h = 1e-3 * T
    assert time_law(h, T, "smooth")[1] < 1e-4 * (1.0 / T)
    assert time_law(T - h, T, "smooth")[1] < 1e-4 * (1.0 / T)


def test_time_law_linear():
    assert time_law(1.5, 3.0, "linear") == (0.5, pytest.approx(1.0 / 3.0))
    assert time_law(-1.0, 3.0, "linear") == (0.0, 0.0)
    assert time_law(4.0, 3.0, "linear") == (1.0, 0.0)


# -------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Arc([0, 0], -0.1), "arc radius: expected a positive length"),
        (lambda: Arc([0, 0], 0.0), "arc radius"),
        (lambda: Arc([0, 0], 0.1, duration=0.0), "path duration"),
        (lambda: Arc([0, 0], 0.1, duration=math.inf), "path duration"),
        (lambda: Arc([0, 0], 0.1, direction="up"), "arc direction: expected 'ccw' or 'cw'"),
        (lambda: Arc([0, 0], 0.1, timing="cubic"), r"path timing: expected one of \['linear'"),
        (lambda: Arc([0.0], 0.1), "at least two coordinates"),
        (lambda: Arc([0, 0], 0.1, plane=(0, 0)), "two distinct task coordinates"),
        (lambda: Arc([0, 0], 0.1, plane=(0, 2)), "two distinct task coordinates"),
        (lambda: Line([0, 0], [1, 1], duration=0.0), "path duration"),
        (lambda: Line([0, 0], [1, 1], duration=1.0, timing="fast"), "path timing"),
        (lambda: Hold([0, 0], duration=-1.0), "path duration"),
    ],
)
def test_invalid_paths(make, message):
    with pytest.raises(TrepPinError, match=message):
        make()


def test_sample_many_gives_the_numbers_of_sample():
    """Every path of the module, sampled in one call, gives sample()'s numbers bit for bit."""
    R0 = rotation_from_rpy([0.3, -0.2, 0.1])
    R1 = rotation_from_rpy([0.5, 0.4, -0.3])
    t = np.linspace(-0.5, 7.5, 801)  # before, during and after the paths
    paths = [
        Arc([0.1, 0.2], 0.08, 0.3, duration=6.0),
        Arc([0.1, 0.2, 0.3], 0.05, 1.0, plane=(0, 2), direction="cw", timing="smooth"),
        Line([0.0, 0.1, 0.2], [0.3, 0.2, 0.1], 5.0),
        Line([0.0, 0.1], [0.3, 0.2], 5.0, timing="linear"),
        Hold([0.1, 0.2, 0.3], 2.0),
    ]
    for path in paths:
        P, V = path.sample_many(t)
        for i, ti in enumerate(t):
            p, v = path.sample(float(ti))
            assert np.array_equal(P[i], p) and np.array_equal(V[i], v), (path, ti)
    task = Task("tip", ("x", "y", "z", "rx", "ry", "rz"))
    line = Line([0.0, 0.1, 0.2], [0.3, 0.2, 0.1], 5.0)
    for orientation in (OrientationHold(R0, 5.0), Slerp(R0, R1, 4.0)):
        path = TaskPath(task, line, orientation)
        P, V, R = path.reference_many(t)
        for i, ti in enumerate(t):
            p, v, r = path.reference(float(ti))
            assert np.array_equal(P[i], p) and np.array_equal(V[i], v) and np.array_equal(R[i], r)
