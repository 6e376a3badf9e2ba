"""The worked examples of examples/, one per extension point (resolver, path, metric), run."""

from __future__ import annotations

import importlib.util
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from trep_pin import Hold, Robot, Task
from trep_pin.references import _computes_many
from trep_pin.trajectory import Status, Trajectory

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_example_is_tested_here():
    source = Path(__file__).read_text()
    for file in EXAMPLES.glob("*.py"):
        assert f'"{file.stem}"' in source, f"examples/{file.name} is not run by this test"


@pytest.mark.parametrize("name", ["transpose_resolver", "settling_time", "figure_eight"])
def test_example_main_runs(name, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # the examples use the current API
        load(name).main()
    out = capsys.readouterr().out
    assert out.strip()
    if name == "figure_eight":  # the suppression keeps the base quiet along the eight
        line = next(x for x in out.splitlines() if x.startswith("pinv_sc:"))
        assert "completed" in line
    if name == "settling_time":
        sc = next(x for x in out.splitlines() if x.startswith("trep_r_pinv_sc:"))
        assert "settled at" in sc


# ---------------------------------------------------------------------- path
@pytest.fixture(scope="module")
def eight():
    return load("figure_eight").FigureEight(np.array([0.1, 0.2]), size=0.05, duration=6.0)


def test_figure_eight_velocity_is_the_derivative_of_its_position(eight):
    for t in np.linspace(0.05, 5.95, 25):
        h = 1e-6
        fd = (eight.sample(t + h)[0] - eight.sample(t - h)[0]) / (2 * h)
        np.testing.assert_allclose(eight.sample(t)[1], fd, rtol=1e-6, atol=1e-9)


def test_figure_eight_starts_and_ends_at_its_start_at_rest(eight):
    for t in (0.0, 6.0, 7.0):
        p, v = eight.sample(t)
        np.testing.assert_allclose(p, [0.1, 0.2], atol=1e-15)
        np.testing.assert_allclose(v, 0.0, atol=1e-15)
    p, _ = eight.sample(3.0)  # halfway: back through the start, the crossing
    np.testing.assert_allclose(p, [0.1, 0.2], atol=1e-12)


def test_figure_eight_many_rows_are_its_single_rows(eight):
    """The control loop asks it 200 rows at a time: the same numbers as one at a time."""
    assert _computes_many(type(eight), "sample", "sample_many")
    t = np.arange(0, 7000) * 1e-3
    P, V = eight.sample_many(t)
    for i in range(0, 7000, 97):
        p, v = eight.sample(float(t[i]))
        assert np.array_equal(P[i], p) and np.array_equal(V[i], v)


def test_a_path_that_changes_only_sample_is_asked_one_time_at_a_time():
    class Shifted(Hold):
        def sample(self, t):
            p, v = super().sample(t)
            return p + 1.0, v

    assert not _computes_many(Shifted, "sample", "sample_many")
    assert _computes_many(Hold, "sample", "sample_many")


# -------------------------------------------------------------------- metric
@pytest.fixture(scope="module")
def robot():
    return Robot.from_urdf(ROOT / "robots" / "trep_r.urdf", ["base_x"], Task("tip", ("x", "y")))


def decaying(robot, amplitude: float, rate: float, steps: int = 4001, dt: float = 1e-3):
    """A trajectory whose deflection is amplitude * exp(-rate t) * cos(12 t)."""
    tr = Trajectory.allocate(robot, steps)
    tr.t[:] = dt * np.arange(steps)
    tr.xi[:, 0] = amplitude * np.exp(-rate * tr.t) * np.cos(12.0 * tr.t)
    tr.xi_eq[:] = 0.0
    tr.count = steps
    tr.end(Status.COMPLETED)
    return tr


def test_settling_time_against_the_envelope(robot):
    """|dxi| <= A exp(-r t): it settles at the last time the envelope-bounded signal leaves
    the band, at most ln(A / band) / r and within one half period of it."""
    st = load("settling_time")
    A, r, band = 1e-3, 2.0, 0.1e-3
    tr = decaying(robot, A, r)
    t_env = math.log(A / band) / r
    t = st.settling_time(tr, band)
    assert t_env - math.pi / 12.0 <= t <= t_env + 1e-3
    assert st.settling_time(decaying(robot, 0.05e-3, r), band) == 0.0  # never outside
    assert math.isnan(st.settling_time(decaying(robot, A, 0.1), band))  # not settled by 4 s
