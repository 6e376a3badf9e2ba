"""Figures of runs: panels, scales and labels."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from conftest import ROOT

from trep_pin.experiment import Experiment
from trep_pin.figures import comparison_figure
from trep_pin.figures.time_panels import deflection_is_log
from trep_pin.paths import Arc, Hold, OrientationHold, TaskPath
from trep_pin.resolvers import make_resolver
from trep_pin.robot import Robot
from trep_pin.run import simulate
from trep_pin.simulation import Simulator
from trep_pin.task import Task

URDF = ROOT / "robots" / "trep_r.urdf"
Q0 = np.deg2rad([139.0, -53.0, -60.0])


def _run(axes, resolver="pinv", params=None, duration=0.3):
    robot = Robot.from_urdf(URDF, ["base_x"], Task("tip", axes))
    kin = robot.kinematics(np.zeros(1), Q0)
    if "rz" in axes:
        path = TaskPath(robot.task, Hold(kin.p[:1], 6.0), OrientationHold(kin.R, 6.0))
    else:
        path = Arc.through(robot.tip_position(np.zeros(1), Q0), 0.08, 0.0, duration=6.0)
    exp = Experiment(
        robot, path, make_resolver(resolver, params or {}), 10.0, 10.0, Q0, duration,
        Simulator(robot), name=f"{resolver}_{''.join(axes)}",
    )  # fmt: skip
    return exp.name, simulate(exp), exp


def _titles(fig) -> list[str]:
    return [ax.get_title(loc="left") for ax in fig.axes]


def _fake(peak: float):
    t = np.linspace(0.0, 1.0, 101)
    dxi = (peak * np.sin(20 * t))[:, None]
    return ("r", SimpleNamespace(dxi=dxi, robot=SimpleNamespace(k=1)), None)


def test_the_deflection_is_on_a_log_axis_only_when_peaks_differ_by_more_than_20x():
    assert deflection_is_log([_fake(0.04), _fake(0.0004)])
    assert not deflection_is_log([_fake(0.04), _fake(0.01)])
    assert not deflection_is_log([_fake(0.04)])


def test_no_symlog_axis_and_a_clearly_labelled_log_deflection():
    small = _run(("x", "y"), "pinv_sc", {"mode": "damped", "lam": 3e-5})
    large = _run(("x", "y"))
    large[1].xi[:] *= 100.0  # a run whose deflection is 100 times larger
    fig = comparison_figure([large, small])
    assert all(ax.get_yscale() in ("linear", "log") for ax in fig.axes)
    (defl,) = [ax for ax in fig.axes if ax.get_title(loc="left").startswith("(b)")]
    assert defl.get_yscale() == "log" and "log" in defl.get_ylabel()
    assert "|\\Delta\\xi|" in defl.get_ylabel() and "[mm]" in defl.get_ylabel()


def test_a_run_without_deflection_beside_a_log_axis_is_said_not_drawn():
    """A resolver that held the arm still (its deflection exactly 0) beside two runs whose
    peaks differ by more than 20x: the axis's floor was taken from log10(0), and compare
    and report lost every run to the error."""
    small = _run(("x", "y"), "pinv_sc", {"mode": "damped", "lam": 3e-5})
    large = _run(("x", "y"))
    large[1].xi[:] *= 100.0
    still = _run(("x", "y"))
    still[1].xi[:] = still[1].xi_eq
    fig = comparison_figure([large, small, still])
    (defl,) = [ax for ax in fig.axes if ax.get_title(loc="left").startswith("(b)")]
    assert defl.get_yscale() == "log" and np.isfinite(defl.get_ylim()).all()
    assert defl.get_ylim()[0] > 0.0
    assert "a run without deflection (0) is not on it" in defl.get_title(loc="left")


def test_a_one_coordinate_base_beside_a_two_coordinate_one_is_drawn_unsigned():
    """TREP-R's signed deflection beside the planar 4R's (an x-y base) went below zero on an
    axis labelled as the norm; each run is drawn as its magnitude there, signed alone."""
    from trep_pin import build_experiment, load_recipe

    recipe = load_recipe(ROOT / "recipes" / "planar_4r_pinv_sc.yaml")
    exp4 = build_experiment(recipe.with_overrides({"simulation.duration": 0.3}))
    four = ("4r", simulate(exp4), exp4)
    trep = _run(("x", "y"))

    def deflection_lines(fig):
        (ax,) = [a for a in fig.axes if a.get_title(loc="left").startswith("(b)")]
        return ax, [ln.get_ydata() for ln in ax.get_lines() if len(ln.get_ydata()) > 2]

    ax, alone = deflection_lines(comparison_figure([trep]))
    assert alone[0].min() < 0.0 < alone[0].max()  # signed: the base swings both ways
    ax, mixed = deflection_lines(comparison_figure([trep, four]))
    assert ax.get_yscale() == "linear" and "\\|\\Delta\\xi\\|" in ax.get_ylabel()
    np.testing.assert_allclose(mixed[0], np.abs(alone[0]))
    assert all((y[np.isfinite(y)] >= 0.0).all() for y in mixed)


def test_a_pose_task_shows_its_orientation_error():
    fig = comparison_figure([_run(("x", "rz"))])
    titles = _titles(fig)
    assert any(t.endswith("Orientation error") for t in titles)
    (rot,) = [ax for ax in fig.axes if ax.get_title(loc="left").endswith("Orientation error")]
    assert "[mrad]" in rot.get_ylabel() and rot.get_yscale() == "log"
    assert fig.axes.index(rot) == len(fig.axes) - 1 and rot.get_xlabel() == "time [s]"


def test_a_position_task_has_no_orientation_panel():
    fig = comparison_figure([_run(("x", "y"))])
    assert not any("Orientation" in t for t in _titles(fig))
    assert any(t.endswith("Position error") for t in _titles(fig))


@pytest.mark.parametrize("axes", [("x", "y"), ("x", "rz")])
def test_every_time_panel_has_a_unit(axes):
    fig = comparison_figure([_run(axes)])
    for ax in fig.axes[1:]:
        assert "[" in ax.get_ylabel(), ax.get_title(loc="left")


def test_an_orientation_axis_is_never_drawn_as_a_path():
    fig = comparison_figure([_run(("x", "rz"))])
    path = fig.axes[0]
    assert path.get_xlabel() == "time [s]" and path.get_ylabel() == "x [m]"


def test_sweep_axes_have_units_and_their_true_spacing():
    from trep_pin.recipe import load_recipe
    from trep_pin.sweep import plan_sweep
    from trep_pin.sweep.axes import FigureAxis

    plan = plan_sweep(load_recipe(ROOT / "recipes" / "sweeps" / "trep_r_gains.yaml"))
    g_b, b_b = FigureAxis.of(plan, "gains.g_b"), FigureAxis.of(plan, "gains.b_b")
    assert g_b.label == "gains.g_b [N s/m]" and g_b.scale == "linear"
    np.testing.assert_allclose(g_b.pos, np.linspace(0.0, 35.0, 15))
    # unevenly spaced values of both signs: at their values, on a symmetric log axis
    assert b_b.to_scale and b_b.scale == "symlog" and b_b.linthresh == 3.0e6
    assert b_b.label == "gains.b_b [1/(kg·m³)²], symmetric log scale"
    np.testing.assert_allclose(b_b.pos, sorted(plan.sweep["parameters"]["gains.b_b"]["values"]))
    assert (
        np.all(np.diff(b_b.edges) > 0) and b_b.edges[0] < b_b.pos[0] < b_b.pos[-1] < b_b.edges[-1]
    )


def _legend_texts(fig) -> list[str]:
    return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


def test_the_legend_ends_with_the_note_and_keeps_to_the_path_panels_width():
    """A long label (a run's warnings) and the note are broken at spaces, so the legend
    does not squeeze the path panel; the note is its last line."""
    name, tr, exp = _run(("x", "y"))
    label = "exact\n(not clean: tracking_lost, command_saturated, torque_saturated)"
    fig = comparison_figure(
        [(label, tr, exp)], note="convergence not checked (--check-convergence)"
    )
    texts = _legend_texts(fig)
    assert texts[-1] == "convergence not checked (--check-convergence)"
    (run,) = [t for t in texts if t.startswith("exact")]
    assert run.split("\n")[1:] == [
        "(not clean: tracking_lost, command_saturated,",
        " torque_saturated)",
    ]
    assert not any("convergence" in t for t in _legend_texts(comparison_figure([(name, tr, exp)])))


def test_a_run_figures_title_says_a_completed_run_with_warnings_is_not_clean(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from trep_pin.figures import plot_run

    titles = []
    monkeypatch.setattr(
        Figure, "savefig", lambda fig, *a, **k: titles.append(fig.texts[-1].get_text())
    )
    name, tr, exp = _run(("x", "y"))
    plot_run(tmp_path / "a.png", name, tr, exp)
    plot_run(tmp_path / "b.png", name, tr, exp, ["joint_limit", "joint_limit", "torque_saturated"])
    assert titles == [
        f"{name}: completed",
        f"{name}: completed, not clean (joint_limit, torque_saturated)",
    ]


def test_a_run_that_failed_is_labelled_failed_not_diverged_nor_left_bare(tmp_path, monkeypatch):
    """A run its resolver stopped was labelled ``diverged at ...`` in the comparison's legend
    and the run figure's title; one stopped before its first step had its bare name, as a
    clean run has. Each now says how and when it stopped."""
    import copy

    from matplotlib.figure import Figure

    from trep_pin.figures import plot_run
    from trep_pin.trajectory import Status

    name, tr, exp = _run(("x", "y"))
    failed = copy.deepcopy(tr)
    failed.end(Status.FAILED, "ValueError at t = 0.300 s: a bug")
    empty = copy.deepcopy(failed)
    empty.count = 0
    empty.trim()
    assert empty.t.shape[0] == 0
    texts = _legend_texts(comparison_figure([("a", failed, exp), ("b", empty, exp)]))
    t_end = f"{failed.t[-1]:.3g}"
    assert f"a (failed at {t_end} s)" in texts and "b (failed before its first step)" in texts
    titles = []
    monkeypatch.setattr(
        Figure, "savefig", lambda fig, *a, **k: titles.append(fig.texts[-1].get_text())
    )
    plot_run(tmp_path / "a.png", name, failed, exp)
    assert titles == [f"{name}: failed at {t_end} s"]


def test_a_long_legend_makes_the_figure_taller_and_stays_inside_it():
    """Eight runs, each with three lines of warnings: the legend under the path panel would
    run past the figure's lower edge at its usual height."""
    name, tr, exp = _run(("x", "y"))
    label = "(not clean: tracking_lost, joint_limit, command_saturated, torque_saturated)"
    runs = [(f"run {i}\n{label}", tr, exp) for i in range(8)]
    usual = comparison_figure(runs[:1]).get_size_inches()
    fig = comparison_figure(runs, note="convergence not checked (--check-convergence)")
    assert fig.get_size_inches()[0] == usual[0] and fig.get_size_inches()[1] > usual[1] + 1.0
    fig.canvas.draw()
    (legend,) = [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    box = legend.get_window_extent()
    assert box.y0 >= 0.0 and box.y1 <= fig.bbox.height
    assert legend.get_texts()[-1].get_window_extent().y0 >= 0.0
