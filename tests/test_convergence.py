"""Tests of the convergence check (trep_pin.convergence, job.convergence_of, --check-convergence)."""

from __future__ import annotations

import csv
import json
import math
import signal
import time
import warnings

import pytest
from conftest import Q0, ROOT, make_trep_r

from trep_pin.cli import main
from trep_pin.convergence import (
    ConvergenceTolerances,
    compare_summaries,
    reference_simulator,
)
from trep_pin.exceptions import RecipeError, TrepPinError
from trep_pin.job import run_recipe
from trep_pin.recipe import load_recipe
from trep_pin.simulation import Simulator

RECIPE = ROOT / "recipes" / "trep_r_pinv_sc.yaml"


def summary(**figures) -> dict:
    base = {
        "status": "completed",
        "t_end": 8.0,
        "max_abs_xi": 1e-3,
        "max_e_track": 1e-3,
        "max_e_rot": math.nan,
        "rms_xi_last_2s": 1e-4,
    }
    return {**base, **figures}


# --------------------------------------------------------------- the comparison
def test_figures_within_their_tolerances_converge():
    report = compare_summaries(summary(max_abs_xi=1.019e-3, rms_xi_last_2s=1.09e-4), summary())
    assert report.converged and report.warning() is None
    assert set(report.figures) == {"max_abs_xi", "max_e_track", "rms_xi_last_2s"}  # no nan, t_end
    assert report.figures["max_abs_xi"]["relative"] == pytest.approx(0.019)


@pytest.mark.parametrize(
    ("figure", "value"),
    [("max_abs_xi", 1.021e-3), ("max_e_track", 0.97e-3), ("rms_xi_last_2s", 1.11e-4)],
)
def test_a_figure_past_its_tolerance_does_not(figure, value):
    report = compare_summaries(summary(**{figure: value}), summary())
    assert not report.converged
    w = report.warning()
    assert w.code == "not_converged" and set(w.figures["figures"]) == {figure}
    assert figure in w.message


def test_floor_status_and_missing_figures():
    # a late RMS of nanometres is rounding: 3 nm against 1 nm is not a difference
    assert compare_summaries(
        summary(rms_xi_last_2s=1.2e-9), summary(rms_xi_last_2s=0.4e-9)
    ).converged
    # one diverged, the other did not: not converged, whatever the figures; t_end compared
    r = compare_summaries(summary(status="diverged", t_end=6.08), summary())
    assert not r.converged and "t_end" in r.figures and "the run diverged" in r.warning().message
    # both diverged at the same time: converged
    both = compare_summaries(
        summary(status="diverged", t_end=6.08), summary(status="diverged", t_end=6.081)
    )
    assert both.converged
    # a figure finite in one run only
    assert not compare_summaries(summary(max_e_rot=0.01), summary()).converged


def test_tolerances_are_checked():
    with pytest.raises(TrepPinError, match="convergence tolerance max_abs_xi"):
        ConvergenceTolerances(max_abs_xi=-0.1)
    with pytest.raises(TrepPinError, match="convergence tolerance floor"):
        ConvergenceTolerances(floor=math.inf)
    tight = ConvergenceTolerances(max_abs_xi=0.001)
    assert not compare_summaries(summary(max_abs_xi=1.002e-3), summary(), tight).converged


# ------------------------------------------------------------ the reference
def test_reference_is_rk4_with_the_servo_resolved():
    robot = make_trep_r()
    sim = Simulator(robot)
    sim.reset([0.0], Q0)
    ref = reference_simulator(sim)
    assert ref.integrator == "rk4" and ref.control_period == sim.control_period
    assert ref.substeps >= 4 * sim.substeps
    ref.reset([0.0], Q0)
    assert ref.servo_stiffness() <= 0.25 + 1e-12  # the servo's stiffest mode resolved
    assert ref.end_stops == sim.end_stops and ref.servo == sim.servo


# ------------------------------------------------------------------ runs
def short(tmp_path, **sim):
    """The paper's recipe, 1.2 s, with simulation settings replaced."""
    r = load_recipe(RECIPE).with_overrides(
        {
            "simulation.duration": 1.2,
            "output.recording": False,
            **{f"simulation.{k}": v for k, v in sim.items()},
        }
    )
    return r


def test_the_default_step_is_converged(tmp_path):
    res = run_recipe(short(tmp_path), tmp_path, check_convergence=True)
    check = res.summary["convergence"]
    assert check["converged"], check
    assert "not_converged" not in [w["code"] for w in res.summary["warnings"]]
    assert check["reference"].startswith("Simulator(") and "'rk4'" in check["reference"]
    on_disk = json.loads((res.out_dir / "summary.json").read_text())
    assert on_disk["convergence"]["converged"] is True


def test_a_coarse_step_is_caught(tmp_path):
    """The explicit step with one sub-step per 1 ms, past its servo stability limit
    (h max eig(M^-1 K_d) = 2.7 > 2): the servo chatters and the tracking error is 3x the
    reference's (measured +220 %, the deflection -3 %, the late RMS -10 %); the run says so.
    (Two sub-steps, or the default, are converged: +-0.2 %, +-0.03 %.)"""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the instability warning at the start
        res = run_recipe(short(tmp_path, integrator="semi_implicit_euler", substeps=1), tmp_path,
                         check_convergence=True)  # fmt: skip
    codes = [w["code"] for w in res.summary["warnings"]]
    assert "not_converged" in codes
    assert res.summary["convergence"]["converged"] is False
    bad = res.summary["convergence"]["figures"]["max_e_track"]
    assert not bad["converged"] and bad["relative"] > 1.0
    # without the check nothing is said (the check is what finds it)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = run_recipe(short(tmp_path, integrator="semi_implicit_euler", substeps=1),
                           tmp_path / "b")  # fmt: skip
    assert plain.summary["convergence"] is None
    assert "not_converged" not in [w["code"] for w in plain.summary["warnings"]]


def test_check_convergence_from_the_command_line(tmp_path, capsys):
    text = RECIPE.read_text().replace("duration: 8.0", "duration: 1.0")
    text = text.replace("../robots/", f"{ROOT / 'robots'}/")
    path = tmp_path / "r.yaml"
    path.write_text(text)
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--no-recording",
                 "--check-convergence"])  # fmt: skip
    assert code == 0
    out = capsys.readouterr().out
    assert "converged: every figure within its tolerance" in out
    assert "convergence not checked" not in out
    # without the check, the line under the table says the figures were not checked
    assert main(["run", str(path), "--out", str(tmp_path / "plain"), "--no-recording"]) == 0
    out = capsys.readouterr().out
    assert "converged:" not in out
    assert out.rstrip().splitlines()[-1] == (
        "convergence not checked: --check-convergence runs each again with a reference "
        "integration (5-40x its time)"
    )


@pytest.mark.parametrize(
    ("key", "value", "expect"),
    [
        ("validity.convergence.max_abs_xi", -0.02, "expected a finite relative tolerance > 0"),
        ("validity.convergence.rms_xi_last_2s", math.nan, "expected a finite number"),
        ("validity.convergence.check", "yes", "expected true or false"),
        ("validity.tracking_error", 0.0, "expected a finite number > 0"),
        ("validity.tracking_time", math.inf, "expected a finite number"),
        ("validity.saturation_fraction", 1.5, r"expected a share of steps in \[0, 1\)"),
        ("validity.limit_band", "1 mm", "expected a number"),
    ],
)
def test_bad_validity_keys_name_file_and_key(key, value, expect):
    with pytest.raises(RecipeError, match=expect) as err:
        load_recipe(RECIPE).with_overrides({key: value})
    assert err.value.key == key and err.value.source == str(RECIPE)


# ------------------------------------------------- a check that does not finish
def cut_reference(monkeypatch, exc_type, at=0.2):
    """Make the reference run raise ``exc_type`` (KeyboardInterrupt: a Ctrl-C) at ``at``."""
    import trep_pin.job as job

    def reference(sim):
        ref = reference_simulator(sim)
        step = ref.step

        def step_or_raise(*args, **kwargs):
            if ref.t >= at:
                raise exc_type("in the reference")
            return step(*args, **kwargs)

        ref.step = step_or_raise
        return ref

    monkeypatch.setattr(job, "reference_simulator", reference)


@pytest.mark.parametrize("exc_type", [KeyboardInterrupt, RuntimeError])
def test_a_check_cut_short_is_no_check_and_keeps_the_run(tmp_path, monkeypatch, exc_type):
    """A Ctrl-C in the reference run (or an error of its code) leaves the run as it ran,
    its files the run's own, and the check unmade, saying why: not converged, not
    unconverged (no ``not_converged``); the Ctrl-C is the job's stop signal."""
    plain = run_recipe(short(tmp_path), tmp_path / "plain")
    cut_reference(monkeypatch, exc_type)
    res = run_recipe(short(tmp_path), tmp_path / "cut", check_convergence=True)
    assert res.summary["status"] == "completed" and res.trajectory.count == plain.trajectory.count
    assert (res.trajectory.q == plain.trajectory.q).all()
    check = res.summary["convergence"]
    assert check["converged"] is None and check["figures"] == {}
    why = "interrupted by the user" if exc_type is KeyboardInterrupt else "RuntimeError"
    assert check["status"][1] == ("interrupted" if exc_type is KeyboardInterrupt else "failed")
    assert why in check["reason"] and "t = 0.2" in check["reason"]
    assert "not_converged" not in [w["code"] for w in res.summary["warnings"]]
    assert res.stop_signal == (signal.SIGINT if exc_type is KeyboardInterrupt else None)
    on_disk = json.loads((res.out_dir / "summary.json").read_text())
    assert on_disk["convergence"]["converged"] is None


def test_ctrl_c_in_a_check_starts_no_further_run(tmp_path, monkeypatch, capsys):
    """``trep-pin run A B --check-convergence``: a Ctrl-C in A's reference run stops there
    (exit 130), says the check was not made, and B does not start."""
    text = RECIPE.read_text().replace("duration: 8.0", "duration: 0.5")
    text = text.replace("../robots/", f"{ROOT / 'robots'}/")
    paths = []
    for name in ("a", "b"):
        paths.append(tmp_path / f"{name}.yaml")
        paths[-1].write_text(text.replace("name: trep_r_pinv_sc", f"name: {name}"))
    cut_reference(monkeypatch, KeyboardInterrupt)
    code = main(["run", *map(str, paths), "--out", str(tmp_path / "out"), "--no-recording",
                 "--check-convergence"])  # fmt: skip
    assert code == 130
    out = capsys.readouterr().out
    assert "convergence not checked: the reference run was interrupted by the user" in out
    assert (tmp_path / "out" / "a" / "summary.json").exists()
    assert not (tmp_path / "out" / "b").exists()
    assert "1 run(s)" in out


def test_ctrl_c_in_a_check_ends_a_comparison(tmp_path, monkeypatch, capsys):
    """``trep-pin compare --check-convergence``: a Ctrl-C in the first run's reference run
    ends the comparison there (exit 130), with that run, unchecked, and says so."""
    text = RECIPE.read_text().replace("duration: 8.0", "duration: 0.5")
    path = tmp_path / "r.yaml"
    path.write_text(text.replace("../robots/", f"{ROOT / 'robots'}/"))
    cut_reference(monkeypatch, KeyboardInterrupt)
    out = tmp_path / "cmp"
    code = main(["compare", str(path), "--resolvers", "pinv,pinv_sc", "--out", str(out),
                 "--check-convergence"])  # fmt: skip
    assert code == 130
    printed = capsys.readouterr().out
    assert "convergence not checked: the reference run was interrupted by the user" in printed
    assert "stopped during the last run's convergence check: no further run started" in printed
    assert "convergence not checked: --check-convergence" not in printed  # it was asked for
    with (out / "comparison.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [row["resolver"] for row in rows] == ["Pinv()"] and rows[0]["converged"] == ""


def test_a_converged_run_says_so_in_a_comparison_and_the_time_counts_its_check(tmp_path, capsys):
    """``trep-pin compare --check-convergence`` says "converged" as ``run`` does, and its
    wall time is the command's, the reference runs in it."""
    text = RECIPE.read_text().replace("duration: 8.0", "duration: 0.3")
    path = tmp_path / "r.yaml"
    path.write_text(text.replace("../robots/", f"{ROOT / 'robots'}/"))
    t0 = time.perf_counter()
    assert main(["compare", str(path), "--resolvers", "pinv_sc", "--out", str(tmp_path / "c"),
                 "--check-convergence"]) == 0  # fmt: skip
    elapsed = time.perf_counter() - t0
    printed = capsys.readouterr().out
    line = next(x for x in printed.splitlines() if x.startswith("    converged: "))
    assert "integrator='rk4'" in line and "the same control period" in line
    assert "convergence not checked" not in printed
    footer = next(x for x in printed.splitlines() if x.startswith("1 run(s), 0.3 s simulated"))
    wall = float(footer.split(" in ")[1].split(" s of wall time")[0])
    assert 0.5 * elapsed <= wall <= elapsed + 0.05, (wall, elapsed)
    # without the check, the footer says the runs were not checked
    assert main(["compare", str(path), "--resolvers", "pinv_sc", "--out", str(tmp_path / "d")]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[-1].startswith("convergence not checked: --check-convergence runs each again")


# ---------------------------------------------------------------- in a sweep
COARSE = {"simulation.integrator": "semi_implicit_euler", "simulation.substeps": 1}


@pytest.mark.parametrize("batched", [False, True], ids=["one-point-tasks", "a-batch"])
def test_a_sweep_checks_the_points_whose_recipe_asks(tmp_path, batched):
    """``validity.convergence.check: true`` in a sweep's recipe is honoured by its worker,
    point by point and in a batch: a point whose figures move with the step says
    ``not_converged`` (as ``trep-pin run`` says it), the default step's points do not."""
    from trep_pin.sweep.worker import run_point

    text = RECIPE.read_text().replace("duration: 8.0", "duration: 0.3")
    text = text.replace("../robots/", f"{ROOT / 'robots'}/")
    text += "validity:\n  convergence:\n    check: true\n"
    points = [COARSE] + [{"gains.K": 10.0 + i} for i in range(4 if batched else 1)]
    tasks = [
        {"id": str(i), "recipe_text": text, "source": str(tmp_path / "r.yaml"),
         "overrides": o, "files": []}
        for i, o in enumerate(points)
    ]  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the explicit step's instability, the lone rk4
        rows = run_point({"batch": tasks})["rows"] if batched else [run_point(t) for t in tasks]
    codes = {row["id"]: row["warnings"] for row in rows}
    assert "not_converged" in codes["0"]
    assert all("not_converged" not in codes[str(i)] for i in range(1, len(points)))
    assert all(row["status"] == "completed" for row in rows)


def test_a_warning_one_integration_gives_and_the_other_not_is_no_convergence():
    """The warnings compared as the figures are: a clean run whose reference saturates a
    torque (or the other way round) was 'converged' with every figure within tolerance."""
    from trep_pin.convergence import compare_summaries

    base = {"status": "completed", "max_abs_xi": 1e-3, "max_e_track": 1e-3}
    same = compare_summaries({**base, "warnings": ["joint_limit"]},
                             {**base, "warnings": ["joint_limit", "not_converged"]})  # fmt: skip
    assert same.converged is True and same.warnings == {}
    moved = compare_summaries({**base, "warnings": []}, {**base, "warnings": ["torque_saturated"]})
    assert moved.converged is False
    assert moved.warnings == {"torque_saturated": {"run": False, "reference": True}}
    w = moved.warning()
    assert "torque_saturated: the run does not, the reference warns" in w.message
    assert moved.to_dict()["warnings"] == moved.warnings
    assert compare_summaries(base, base).converged is True  # no codes given: figures only


def test_a_clean_run_whose_reference_saturates_its_torque_is_not_converged(tmp_path):
    """TREP-R with joint 2's effort limit at 0.4 N m and g_b 40: the run is at the limit
    on 4 of 2000 steps (clean), its RK4 reference on 26 (torque_saturated)."""
    import yaml

    from trep_pin.job import simulate_recipe

    urdf = (ROOT / "robots" / "trep_r.urdf").read_text()
    joint2 = urdf.index('<joint name="joint2"')
    end = urdf.index("</joint>", joint2)
    block = urdf[joint2:end]
    effort = block[block.index('effort="') :].split('"')[1]
    (tmp_path / "weak.urdf").write_text(
        urdf[:joint2] + block.replace(f'effort="{effort}"', 'effort="0.4"') + urdf[end:]
    )
    data = yaml.safe_load((ROOT / "recipes" / "trep_r_pinv_sc.yaml").read_text())
    data["robot"]["urdf"] = str(tmp_path / "weak.urdf")
    data["gains"]["g_b"] = 40.0
    data["simulation"]["duration"] = 2.0
    (tmp_path / "weak.yaml").write_text(yaml.safe_dump(data))
    run = simulate_recipe(load_recipe(tmp_path / "weak.yaml"), check_convergence=True)
    codes = [w["code"] for w in run.summary["warnings"]]
    assert codes == ["not_converged"], run.summary["warnings"]
    check = run.summary["convergence"]
    assert check["warnings"] == {"torque_saturated": {"run": False, "reference": True}}
    assert all(f["converged"] for f in check["figures"].values())  # the figures did converge


@pytest.mark.parametrize(
    ("figure", "run", "reference", "converged"),
    [
        ("max_abs_dq_cmd", 1.021, 1.0, False),  # a command spike one step makes
        ("max_abs_dq_cmd", 1.019, 1.0, True),
        ("det_Jvs_sign_changes", 45, 3, False),  # chattering at an algorithmic singularity
        ("det_Jvs_sign_changes", 4, 3, False),  # one crossing more: below 10, any difference
        ("det_Jvs_sign_changes", 1, 0, False),
        ("det_Jvs_sign_changes", 3, 3, True),
        ("det_Jvs_sign_changes", 105, 100, True),  # within 10 % of many
        # the RMS errors: semi-implicit Euler at 2 sub-steps, 37 % off while max e was 0.1 %
        ("rms_e_track", 1.37e-3, 1.0e-3, False),
        ("rms_e_track", 1.04e-3, 1.0e-3, True),
        ("rms_e_rot", 0.94e-3, 1.0e-3, False),
    ],
)
def test_the_command_peak_and_the_singularity_crossings_are_compared(
    figure, run, reference, converged
):
    report = compare_summaries(summary(**{figure: run}), summary(**{figure: reference}))
    assert report.figures[figure]["converged"] is converged
    assert report.converged is converged
    if not converged:
        assert figure in report.warning().message


def test_no_square_j_vs_has_no_crossings_to_compare():
    # det_Jvs_sign_changes is None without a square J_vs (n != m + k): skipped, not failed
    report = compare_summaries(
        summary(det_Jvs_sign_changes=None), summary(det_Jvs_sign_changes=None)
    )
    assert report.converged and "det_Jvs_sign_changes" not in report.figures
