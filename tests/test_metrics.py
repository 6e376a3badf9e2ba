"""Tests of trep_pin.metrics: the Summary, and metrics of one's own."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from trep_pin import Robot, Task
from trep_pin.metrics import (
    MetricError,
    Summary,
    available_metrics,
    metric_function,
    register_metric,
    summarize,
)
from trep_pin.trajectory import Status, Trajectory

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def tr():
    robot = Robot.from_urdf(ROOT / "robots" / "trep_r.urdf", ["base_x"], Task("tip", ("x", "y")))
    n = 3001
    tr = Trajectory.allocate(robot, n)
    tr.t[:] = 1e-3 * np.arange(n)
    tr.xi[:, 0] = 1e-3 * np.sin(12.0 * tr.t)
    tr.xi_eq[:] = 0.0
    tr.q[:], tr.dq[:], tr.dq_cmd[:], tr.dq_res[:], tr.tau[:] = 0.5, 0.1, 0.1, 0.1, 0.0
    tr.p[:], tr.pd[:], tr.e[:] = 0.0, 1e-4, 1e-4
    tr.det_JJt[:], tr.det_Jvs[:], tr.as_measure[:] = 1e-3, np.cos(tr.t), np.abs(np.cos(tr.t))
    tr.count = n
    tr.end(Status.COMPLETED)
    return tr


def test_summary_figures_against_closed_forms(tr):
    s = summarize(tr)
    assert s.max_abs_xi == pytest.approx(1e-3, rel=1e-6)
    # the last 2 s of a sine of amplitude A: RMS A / sqrt(2) (24 rad/s over 2 s: ~3.8 periods)
    assert s.rms_xi_last_2s == pytest.approx(1e-3 / math.sqrt(2.0), rel=2e-2)
    assert s.max_e_track == pytest.approx(math.sqrt(2.0) * 1e-4)
    assert s.det_Jvs_sign_changes == 1  # cos(t) on [0, 3] s crosses zero at pi/2
    assert math.isnan(s.max_e_rot)
    assert list(s.as_dict()) == list(Summary.names())
    with pytest.raises(AttributeError):
        s.max_abs_xi = 0.0  # frozen


def test_an_empty_trajectory_has_a_summary_of_nan(tr):
    empty = Trajectory.allocate(tr.robot, 0)
    s = summarize(empty)
    assert s.steps == 0 and s.t_end == 0.0 and math.isnan(s.max_abs_xi)
    assert s.det_Jvs_sign_changes is None  # shown '-' as the other figures are
    assert math.isnan(summarize(empty, [("peak", lambda tr: 1.0)]).extra["peak"])  # no rows
    extra = summarize(empty, [("a", lambda tr: 1.0), ("b", lambda tr: 2.0)]).extra
    assert list(extra) == ["a", "b"] and all(math.isnan(v) for v in extra.values())


def test_registered_metric_comes_after_the_built_ins(tr, monkeypatch):
    import trep_pin.metrics as metrics

    monkeypatch.setattr(metrics, "_METRICS", dict(metrics._METRICS))  # gone after the test

    @register_metric("test_peak_dq")
    def peak(trajectory):
        return float(np.abs(trajectory.dq).max())

    assert "test_peak_dq" in available_metrics()
    s = summarize(tr, ["test_peak_dq"])
    assert s.extra["test_peak_dq"] == pytest.approx(0.1)
    assert list(s.as_dict())[-1] == "test_peak_dq"
    assert list(s.as_dict())[: len(Summary.names())] == list(Summary.names())
    with pytest.raises(TypeError):
        s.extra["x"] = 1.0  # read-only
    with pytest.raises(MetricError, match="already registered"):
        register_metric("test_peak_dq")(lambda tr: 0.0)
    with pytest.raises(MetricError, match="built-in figure"):
        register_metric("max_abs_xi")(peak)
    with pytest.raises(MetricError, match="key of the run's summary"):
        register_metric("completed")(peak)


def test_no_metric_of_ones_own_can_overwrite_a_key_of_a_summary_or_a_sweep_row(tmp_path):
    """Every key ``summary.json``, a sweep's row and a comparison's rows give other things
    than figures is reserved (a metric ``status`` once overwrote the run's status, one named
    ``run`` every run's label in a comparison)."""
    import csv
    import json

    from trep_pin import job
    from trep_pin.cli import main
    from trep_pin.metrics import RESERVED_NAMES
    from trep_pin.recipe import load_recipe
    from trep_pin.sweep.worker import run_point

    (tmp_path / "peak.py").write_text(PEAK_TAU)
    recipe = load_recipe(_metrics_recipe(tmp_path, ["peak.py:peak_tau"]))
    job.run_recipe(recipe, tmp_path)
    summary = json.loads((tmp_path / "m" / "summary.json").read_text())
    row = run_point(
        {"id": 0, "recipe_text": recipe.text, "source": recipe.source, "overrides": {}, "files": []}
    )
    assert row["status"] == summary["status"] == "completed"
    recipe_path = _metrics_recipe(tmp_path, ["peak.py:peak_tau"])
    assert (
        main(["compare", str(recipe_path), "--resolvers", "pinv", "--out", str(tmp_path / "c")])
        == 0
    )
    with open(tmp_path / "c" / "comparison.csv", newline="") as f:
        columns = set(next(csv.reader(f)))
    others = (set(summary) | set(row) | columns) - set(Summary.names()) - {"peak_tau"}
    assert others and others <= RESERVED_NAMES, others - RESERVED_NAMES
    for name in sorted(RESERVED_NAMES):
        (tmp_path / f"{name}.py").write_text(f"def {name}(tr):\n    return 1.0\n")
        with pytest.raises(MetricError, match="key of the run's summary"):
            metric_function(f"{name}.py:{name}", tmp_path)


def test_functions_and_pairs_are_named_as_strictly_as_recipes(tr):
    """A function or a ``(name, function)`` pair was never name-checked: ``max_abs_xi``
    replaced the figure in ``as_dict()`` (the attribute kept the real one), ``steps`` the
    count, of two lambdas one was dropped; in an experiment's ``metrics``, ``status`` and
    ``diverged`` wrote a diverged run as ``"status": 1.0``."""

    def max_abs_xi(tr):
        return 0.0

    for metrics, words in [
        ([max_abs_xi], "'max_abs_xi' is a built-in figure"),
        ([("steps", lambda tr: -1.0)], "'steps' is a built-in figure"),
        ([("status", lambda tr: 1.0)], "'status' is a key of the run's summary"),
        ([lambda tr: 1.0, lambda tr: 2.0], "'<lambda>' given twice"),
        ([("a", lambda tr: 1.0), ("a", lambda tr: 2.0)], "'a' given twice"),
        ([(" ", lambda tr: 1.0)], "its name is blank"),
        ([("a", 1.0)], r"expected a pair \(name, function\)"),
        ([(1, lambda tr: 1.0)], r"expected a pair \(name, function\)"),
    ]:
        with pytest.raises(MetricError, match=words):
            summarize(tr, metrics)
    assert summarize(tr, [("a", lambda tr: 1.0), ("b", lambda tr: 2.0)]).extra == {
        "a": 1.0,
        "b": 2.0,
    }


def test_an_experiment_s_metric_named_as_a_summary_key_is_refused_before_the_run(tmp_path):
    from trep_pin import build_experiment, job
    from trep_pin.recipe import load_recipe

    recipe = load_recipe(ROOT / "recipes" / "trep_r_pinv.yaml")
    exp = build_experiment(recipe.with_overrides({"simulation.duration": 0.05}))
    exp.metrics = (("diverged", lambda tr: 0.0),)
    ran = []
    with pytest.raises(MetricError, match="'diverged' is a key of the run's summary"):
        job.run_recipe(recipe, tmp_path, experiment=exp, progress=lambda i, n: ran.append(i))
    assert not ran and not (tmp_path / recipe.name).exists()
    exp.metrics = ()
    job.run_recipe(recipe, tmp_path, experiment=exp, progress=lambda i, n: ran.append(i))
    assert ran and (tmp_path / recipe.name / "summary.json").is_file()


def test_a_metric_by_file_path(tmp_path, tr):
    (tmp_path / "mine.py").write_text("def late_mean(tr):\n    return float(tr.t[-1] / 2)\n")
    name, fn = metric_function("mine.py:late_mean", tmp_path)
    assert name == "late_mean" and fn(tr) == pytest.approx(1.5)
    with pytest.raises(MetricError, match=r"metric 'mine.py:nothing': module .* has no 'nothing'"):
        metric_function("mine.py:nothing", tmp_path)
    with pytest.raises(MetricError, match="unknown metric 'nope'"):
        metric_function("nope")
    (tmp_path / "bad.py").write_text("x = 1\n")
    with pytest.raises(MetricError, match="not a function"):
        metric_function("bad.py:x", tmp_path)


def test_a_failing_metric_gives_nan_and_a_warning_the_run_keeps_its_figures(tr):
    def broken(trajectory):
        raise ValueError("no such thing")

    with pytest.warns(
        RuntimeWarning, match=r"metric 'broken' failed: ValueError: no such thing"
    ) as rec:
        s = summarize(tr, [broken])
    assert math.isnan(s.extra["broken"]) and s.max_abs_xi == pytest.approx(1e-3, rel=1e-6)
    assert rec[0].filename == __file__  # the warning names the caller of summarize


@pytest.mark.parametrize("code", [0, 1])
def test_a_metric_that_calls_sys_exit_is_a_failed_metric_not_the_end_of_the_program(
    tmp_path, code, capsys
):
    """``sys.exit()`` in a metric ended ``trep-pin run`` silently (exit 0 or 1) after the
    run, its folder never written; it is a metric that failed, as in a resolver."""
    import json

    from conftest import ROOT

    from trep_pin.cli import main

    (tmp_path / "mine.py").write_text(f"def leave(tr):\n    raise SystemExit({code})\n")
    text = (ROOT / "recipes" / "trep_r_pinv_sc.yaml").read_text()
    text = text.replace("urdf: ../robots/", f"urdf: {ROOT}/robots/")
    text += "\nmetrics: [mine.py:leave]\n"
    recipe = tmp_path / "exits.yaml"
    recipe.write_text(text.replace("duration: 8.0", "duration: 0.2"))
    with pytest.warns(RuntimeWarning, match=rf"metric 'leave' raised SystemExit\({code}\)"):
        assert main(["run", str(recipe), "--out", str(tmp_path / "out"), "--no-recording"]) == 0
    summary = json.loads((tmp_path / "out" / "trep_r_pinv_sc" / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["leave"] is None  # nan
    assert "trep_r_pinv_sc" in capsys.readouterr().out


def test_a_resolver_whose_params_fail_is_still_named():
    """repr(resolver) is in every record of a run: a params() of one's own that raises
    (SystemExit too) lost the finished run; the name says what failed."""
    from trep_pin.resolvers import Resolver

    class Broken(Resolver):
        def solve(self, kin, v_ref, ref):
            return np.zeros(kin.q.shape[0])

        def params(self):
            raise SystemExit(3)

    assert repr(Broken()) == "Broken(<params() failed: SystemExit: 3>)"


def _short_run_with(tmp_path, extra: str, resolver: str | None = None) -> Path:
    from conftest import ROOT

    text = (ROOT / "recipes" / "trep_r_pinv_sc.yaml").read_text()
    text = text.replace("urdf: ../robots/", f"urdf: {ROOT}/robots/")
    if resolver:
        text = text.replace("name: pinv_sc", f"name: {resolver}", 1).replace("b_b:", "# b_b:")
    recipe = tmp_path / "r.yaml"
    recipe.write_text(text.replace("duration: 8.0", "duration: 0.2") + extra)
    return recipe


def test_a_metric_sees_the_rows_read_only(tmp_path):
    """A metric that wrote into the trajectory (tr.xi[:] = 0) made every figure and the CSV
    say the base never moved, in a clean run: its rows are read-only views, and the
    metric that tries fails (nan, a warning), the run's figures untouched."""
    import json

    from trep_pin.cli import main

    (tmp_path / "mine.py").write_text("def flat(tr):\n    tr.xi[:] = 0.0\n    return 1.0\n")
    recipe = _short_run_with(tmp_path, "\nmetrics: [mine.py:flat]\n")
    with pytest.warns(RuntimeWarning, match=r"metric 'flat' failed: ValueError: .*read-only"):
        assert main(["run", str(recipe), "--out", str(tmp_path / "out"), "--no-recording"]) == 0
    summary = json.loads((tmp_path / "out" / "trep_r_pinv_sc" / "summary.json").read_text())
    assert summary["flat"] is None and summary["max_abs_xi"] > 1e-4


def test_a_metric_that_raises_keyboard_interrupt_is_a_failed_metric(tmp_path):
    """raise KeyboardInterrupt in a metric (no signal: the stop signals are held there)
    ended the command as interrupted, exit 130, the finished run never written."""
    import json

    from trep_pin.cli import main

    (tmp_path / "mine.py").write_text("def stop(tr):\n    raise KeyboardInterrupt\n")
    recipe = _short_run_with(tmp_path, "\nmetrics: [mine.py:stop]\n")
    with pytest.warns(RuntimeWarning, match=r"metric 'stop' raised KeyboardInterrupt; a metric"):
        assert main(["run", str(recipe), "--out", str(tmp_path / "out"), "--no-recording"]) == 0
    summary = json.loads((tmp_path / "out" / "trep_r_pinv_sc" / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["stop"] is None


@pytest.mark.parametrize("method", ["__repr__", "resolved"])
def test_a_resolver_whose_repr_or_resolved_fails_keeps_its_run(tmp_path, method):
    """repr(resolver) and resolved() are written after the run: one of one's own that
    raised lost the finished run (and a comparison's runs before it), exit 1, a traceback.
    Now its name says what failed (resolved(): not recorded, a warning)."""
    import json

    from trep_pin.cli import main

    (tmp_path / "own.py").write_text(
        "from trep_pin.resolvers import PinvSC\n"
        "class Own(PinvSC):\n"
        f"    def {method}(self):\n"
        "        raise RuntimeError('oops')\n"
    )
    recipe = _short_run_with(tmp_path, "", resolver="own.py:Own")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        assert main(["run", str(recipe), "--out", str(tmp_path / "out"), "--no-recording"]) == 0
    summary = json.loads((tmp_path / "out" / "trep_r_pinv_sc" / "summary.json").read_text())
    assert summary["status"] == "completed"
    if method == "__repr__":
        assert summary["resolver"] == "Own(<__repr__() failed: RuntimeError: oops>)"
    else:
        assert summary["resolved_params"] == {}


@pytest.mark.parametrize("spec", [42, None, 1.5])
def test_a_metric_that_is_neither_a_name_a_path_nor_a_function_is_refused(spec):
    with pytest.raises(MetricError, match="unknown metric"):
        metric_function(spec)


def _robot_with_velocity_limits(tmp_path, limits: dict[str, str]) -> Robot:
    import xml.etree.ElementTree as ET

    root = ET.parse(ROOT / "robots" / "trep_r.urdf").getroot()
    for j in root.iter("joint"):
        if j.get("name") in limits:
            j.find("limit").set("velocity", limits[j.get("name")])
    path = tmp_path / "limits.urdf"
    path.write_text(ET.tostring(root, encoding="unicode"))
    return Robot.from_urdf(path, ["base_x"], Task("tip", ("x", "y")))


def _commanded(robot, dq_res) -> Trajectory:
    dq_res = np.asarray(dq_res, float)
    n = dq_res.shape[0]
    tr = Trajectory.allocate(robot, n)
    tr.t[:] = 1e-3 * np.arange(n)
    tr.xi[:], tr.xi_eq[:], tr.q[:], tr.p[:], tr.pd[:], tr.e[:] = 0.0, 0.0, 0.5, 0.0, 0.0, 0.0
    tr.det_JJt[:], tr.det_Jvs[:], tr.as_measure[:] = 1.0, 1.0, 1.0
    tr.dq_res[:], tr.dq_cmd[:] = dq_res, np.clip(dq_res, -0.5, 0.5)
    tr.count = n
    tr.end(Status.COMPLETED)
    return tr


def test_saturated_fraction_counts_commands_past_each_joint_s_own_limit(tmp_path):
    """joint1 without a velocity limit (0 in the URDF), joint2 limited to 0.5 rad/s, joint3 6:
    a step counts when the resolver asked some joint for more than its limit, not as much."""
    robot = _robot_with_velocity_limits(tmp_path, {"joint1": "0", "joint2": "0.5"})
    np.testing.assert_array_equal(robot.dq_max, [0.0, 0.5, 6.0])
    rows = [[100.0, 0.0, 0.0], [0.0, 0.5, 6.0], [0.0, 0.6, 0.0], [0.0, 0.0, -6.5]]
    s = summarize(_commanded(robot, rows))
    assert s.saturated_fraction == 0.5  # rows 3 and 4; joint1 has no limit, row 2 is at them
    assert s.max_abs_dq_res == 100.0 and s.max_abs_dq_cmd == 0.5


def test_a_run_without_a_finite_command_has_no_saturated_steps(tmp_path):
    tr = _commanded(make_trep_r_robot(), [[np.nan, np.nan, np.nan]])
    s = summarize(tr)
    assert s.saturated_fraction == 0.0 and math.isnan(s.max_abs_dq_cmd)
    assert math.isnan(s.max_abs_dq_res)


def make_trep_r_robot() -> Robot:
    return Robot.from_urdf(ROOT / "robots" / "trep_r.urdf", ["base_x"], Task("tip", ("x", "y")))


@pytest.mark.parametrize("name", ["my metric", "2fast", "", 3])
def test_a_metric_name_must_be_an_identifier(name):
    with pytest.raises(MetricError, match="expected a name like my_metric"):
        register_metric(name)(lambda tr: 0.0)


# --- the recipe's ``metrics`` list ---------------------------------------------------

PEAK_TAU = """
import numpy as np

def peak_tau(tr):
    return float(np.abs(tr.tau[: tr.count]).max())
"""


def _metrics_recipe(tmp_path: Path, metrics, sweep: dict | None = None) -> Path:
    """TREP-R's pinv_sc recipe for 0.3 s with ``metrics`` (and a ``sweep``)."""
    import yaml

    data = yaml.safe_load((ROOT / "recipes" / "trep_r_pinv_sc.yaml").read_text())
    data["name"] = "m"
    data["robot"]["urdf"] = str(ROOT / "robots" / "trep_r.urdf")
    data["simulation"]["duration"] = 0.3
    data["output"] = {"recording": False}
    data["metrics"] = metrics
    if sweep is not None:
        data["sweep"] = sweep
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_a_recipe_metric_is_in_summary_json_after_the_built_ins(tmp_path):
    import json

    from trep_pin import job
    from trep_pin.recipe import load_recipe

    (tmp_path / "peak.py").write_text(PEAK_TAU)
    result = job.run_recipe(load_recipe(_metrics_recipe(tmp_path, ["peak.py:peak_tau"])), tmp_path)
    summary = json.loads((tmp_path / "m" / "summary.json").read_text())
    tr = result.trajectory
    assert summary["peak_tau"] == float(np.abs(tr.tau[: tr.count]).max()) > 0.0
    keys = list(summary)
    assert keys.index("peak_tau") > max(keys.index(n) for n in Summary.names())


@pytest.mark.parametrize(
    ("metrics", "key", "words"),
    [
        ([3], "metrics[0]", "expected an import path"),
        (["peak.py:peak_tau", "peak.py:nope"], "metrics[1]", "defines no 'nope'"),
        (["missing.py:f"], "metrics[0]", "not found"),
        (["max_abs_xi"], "metrics[0]", "built-in figure"),
        (["peak.py:max_abs_xi"], "metrics[0]", "built-in figure"),
        (["peak.py:status"], "metrics[0]", "key of the run's summary"),
        (["peak.py:sim_wall_time_s"], "metrics[0]", "key of the run's summary"),
        (["peak.py:parameters"], "metrics[0]", "of a sweep's rows"),
        (["no_such_metric"], "metrics[0]", "unknown metric"),
        (["peak.py:peak_tau", "peak.py:peak_tau"], "metrics[1]", "already metrics[0]"),
    ],
)
def test_recipe_metrics_refused_naming_the_key(tmp_path, metrics, key, words):
    from trep_pin.exceptions import RecipeError
    from trep_pin.recipe import load_recipe

    (tmp_path / "peak.py").write_text(PEAK_TAU)
    path = _metrics_recipe(tmp_path, metrics)
    with pytest.raises(RecipeError) as info:
        load_recipe(path)
    assert info.value.key == key and info.value.source == str(path)
    assert words in str(info.value)


def test_check_reads_a_metric_file_without_running_it(tmp_path, capsys):
    from trep_pin import job
    from trep_pin.cli import main
    from trep_pin.recipe import load_recipe

    marker = tmp_path / "ran"
    (tmp_path / "peak.py").write_text(
        f"from pathlib import Path\nPath({str(marker)!r}).write_text('x')\n" + PEAK_TAU
    )
    path = _metrics_recipe(tmp_path, ["peak.py:peak_tau"])
    assert main(["check", str(path)]) == 0 and not marker.exists()
    job.run_recipe(load_recipe(path), tmp_path / "out")
    assert marker.exists()


def test_a_sweep_reports_and_colours_by_a_recipe_metric(tmp_path):
    import csv

    from trep_pin.exceptions import RecipeError
    from trep_pin.recipe import load_recipe
    from trep_pin.sweep import plan_sweep, run_sweep

    (tmp_path / "peak.py").write_text(PEAK_TAU)
    sweep = {"parameters": {"gains.g_b": {"values": [5.0, 10.0]}}, "metric": "peak_tau"}
    plan = plan_sweep(load_recipe(_metrics_recipe(tmp_path, ["peak.py:peak_tau"], sweep)))
    assert [f["key"] for f in plan.files] == ["robot.urdf", "metrics.0"]  # shipped to workers
    run_sweep(plan, tmp_path / "out", "local", progress=False, figure=False)
    with (tmp_path / "out" / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 and all(float(r["peak_tau"]) > 0.0 for r in rows)
    with pytest.raises(RecipeError, match="sweep.metric: unknown metric 'peak_tau'"):
        load_recipe(_metrics_recipe(tmp_path, [], sweep))
