"""`trep-pin report`: verdicts from numeric criteria, on hand-built trajectories and real runs."""

from __future__ import annotations

import dataclasses
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import make_trep_r

from trep_pin import report as rp
from trep_pin.cli import main
from trep_pin.job import JobResult
from trep_pin.report import CRITERIA, Check, Criteria, verdict_of
from trep_pin.trajectory import Status, Trajectory

ROOT = Path(__file__).resolve().parents[1]
DT = 1e-3
END = 6.0  # the circle's duration [s]
T_KS = 1.8  # closest approach to the kinematic singularity in the hand-built runs [s]
ROBOT = make_trep_r()


def traj(t, d, *, det_Jvs=None, dq_cmd=None, e=None, stop=None) -> Trajectory:
    """A trajectory built by hand: deflection ``d`` [m] at times ``t``, det JJᵀ smallest at T_KS.

    ``stop``: the run diverged there (rows after it dropped).
    """
    t, d = np.asarray(t, float), np.asarray(d, float)
    if stop is not None:
        keep = t <= stop + 1e-12
        t, d = t[keep], d[keep]
    n = t.size
    z2, z3 = np.zeros((n, 2)), np.zeros((n, 3))
    pd = z2.copy()
    if e is not None:
        pd[:, 0] = np.asarray(e, float)[:n]
    return Trajectory(
        ROBOT,
        t=t,
        xi=d[:, None],
        xi_rate=np.zeros((n, 1)),
        q=z3,
        dq=z3,
        dq_cmd=z3 if dq_cmd is None else np.asarray(dq_cmd, float)[:n],
        tau=z3,
        p=z2,
        pd=pd,
        det_JJt=1e-5 + (t - T_KS) ** 2,
        det_Jvs=np.full(n, 1e-4) if det_Jvs is None else np.asarray(det_Jvs, float)[:n],
        as_measure=np.full(n, 1e-4),
        diagnostics={},
        e=np.column_stack((pd[:, 0], np.zeros(n))),
        count=n,
        status=Status.COMPLETED if stop is None else Status.DIVERGED,
        reason="" if stop is None else f"base deflection 50 mm beyond 50 mm at t = {stop:.3f} s",
        xi_eq=np.zeros((n, 1)),
    )


T = np.arange(0.0, 8.0 + DT / 2, DT)
WAVE = np.sin(2 * np.pi * 2.0 * T)  # the base's ~2 Hz vibration


def burst(t0: float, width: float = 0.3) -> np.ndarray:
    """A bump of height 1 at t0."""
    return np.exp(-(((T - t0) / width) ** 2))


def exp1_like(start=1e-3, near=4e-3, after=3e-3, stop=None, growth=0.0) -> Trajectory:
    """Slight start, a burst near the singularity, then a bounded (or growing) vibration."""
    env = start * burst(0.2, 0.2) + near * burst(T_KS, 0.25)
    env = np.maximum(env, np.where(T > T_KS, after, 0.0)) * np.exp(growth * np.maximum(T - 2, 0))
    return traj(T, env * WAVE, stop=stop)


def exp2_like(start=2e-4, near=2.5e-3, late=5e-5) -> Trajectory:
    env = start * burst(0.2, 0.2) + near * burst(T_KS, 0.25) + late
    return traj(T, env * WAVE)


# ------------------------------------------------------------ verdict rules
def check(ok: bool, gate: bool = False) -> Check:
    return Check("c", "m", ok, gate)


@pytest.mark.parametrize(
    "checks, verdict",
    [
        ([check(True), check(True)], "agrees"),
        ([check(True), check(False)], "partly"),
        ([check(False), check(False)], "differs"),
        ([check(False, gate=True), check(True), check(True)], "differs"),
        ([check(True, gate=True), check(True), check(False)], "partly"),
        ([check(True, gate=True), check(False)], "differs"),
        ([check(True, gate=True)], "agrees"),
    ],
)
def test_verdict_rules(checks, verdict):
    assert verdict_of(checks) == verdict


def test_headline_counts_each_verdict():
    def claim(v):
        checks = {"agrees": [check(True)], "partly": [check(True), check(False)],
                  "differs": [check(False)]}[v]  # fmt: skip
        return rp.Claim("s", "c", "m", tuple(checks))

    claims = [claim(v) for v in ["agrees"] * 5 + ["partly"] + ["differs"] * 2]
    assert rp.headline(claims) == "5 agree, 1 partly, 2 differ"
    assert rp.headline([claim("agrees"), claim("differs")]) == "1 agrees, 0 partly, 1 differs"


def test_every_criterion_is_documented():
    """The module docstring and the report's table name every threshold with its value."""
    table = CRITERIA.table()
    for f in dataclasses.fields(Criteria):
        value = getattr(CRITERIA, f.name)
        documented = re.search(rf"``{f.name}``\s+([0-9.e+-]+)", rp.__doc__)
        assert documented and float(documented.group(1)) == value, f.name
        assert f"| `{f.name}` | {value:g}" in table


# ------------------------------------------------------------ the claims on hand-built runs
def test_free_vibration():
    assert rp.free_vibration(12.66, 0.011).verdict == "agrees"
    assert rp.free_vibration(12.66 * 1.004, 0.011 * 0.96).verdict == "agrees"
    assert rp.free_vibration(12.66 * 1.01, 0.011).verdict == "partly"
    assert rp.free_vibration(12.66 * 1.01, 0.011 * 1.1).verdict == "differs"


def test_exp1_as_the_paper_shows_it_agrees():
    e1 = exp1_like()
    assert rp.exp1_vibrations(e1, END).verdict == "agrees"
    assert rp.exp1_not_suppressed(e1, END).verdict == "agrees"


def test_a_diverged_exp1_differs():
    """Growing until it leaves the beam's range at 6.08 s: not the bounded run of Fig. 6."""
    e1 = exp1_like(growth=1.2, stop=6.08)
    assert e1.diverged and not e1.completed
    c = rp.exp1_not_suppressed(e1, END)
    assert c.verdict == "differs"
    gate = next(k for k in c.checks if k.gate)
    assert not gate.passed and "diverged at 6.08 s" in gate.measured
    # the late vibration is large, so that check alone would pass: the gate decides
    assert all(k.passed for k in c.checks if not k.gate)
    # the largest deflection is far from the singularity: large near it only partly
    v = rp.exp1_vibrations(e1, END)
    assert v.verdict == "partly"
    assert "largest |Δξ| of the run" in v.measured and "at t = 6.08 s" in v.measured


def test_exp1_without_a_rise_near_the_singularity_differs():
    flat = traj(T, 2e-3 * WAVE)  # the same vibration from the start on
    assert rp.exp1_vibrations(flat, END).verdict == "differs"


@pytest.mark.parametrize("ratio, passed", [(0.4, True), (0.6, False)])
def test_slight_is_a_fraction_of_the_peak_near_the_singularity(ratio, passed):
    """Start peak / near peak on either side of CRITERIA.slight (0.5) flips the check."""
    d = np.where(T < 0.5, ratio * 4e-3, 0.0) + 4e-3 * burst(T_KS, 0.2)
    c = rp.exp1_vibrations(traj(T, d), END)
    assert c.checks[0].passed is passed
    assert c.verdict == ("agrees" if passed else "partly")
    # a looser threshold passes what the default fails
    assert rp.exp1_vibrations(traj(T, d), END, Criteria(slight=0.7)).checks[0].passed


def test_exp2_near_the_singularity():
    e1 = exp1_like()
    assert rp.exp2_near_singularity(exp2_like(), e1, END).verdict == "agrees"
    # a start transient larger than the peak near the singularity, which is small besides
    c = rp.exp2_near_singularity(exp2_like(start=1e-3, near=5e-4), e1, END)
    assert [k.passed for k in c.checks] == [False, True, False] and c.verdict == "partly"
    assert "(the start transient)" in c.measured


def test_exp2_suppression_is_compared_on_the_same_window():
    e1 = exp1_like(growth=1.2, stop=6.08)
    c = rp.exp2_suppressed(exp2_like(), e1, END)
    assert c.verdict == "agrees"
    assert "over 4.00–6.00 s (the same window in both runs" in c.measured
    # Exp. 1 stopped at 5.5 s: the window both runs have ends there, and the row says so
    short = exp1_like(growth=1.2, stop=5.5)
    c = rp.exp2_suppressed(exp2_like(), short, END)
    assert "over 3.50–5.50 s" in c.measured and "Exp. 1 stopped at 5.50 s" in c.measured
    late = rp.rms(exp2_like(), 3.5, 5.5)
    assert f"{late * 1e3:.3g} mm" in c.checks[1].measured
    # no decay after the singularity, and as large as Exp. 1's: differs
    assert rp.exp2_suppressed(exp1_like(), exp1_like(), END).verdict == "differs"
    # decayed but not below a tenth of Exp. 1's: partly
    assert rp.exp2_suppressed(exp2_like(late=1e-3), exp1_like(), END).verdict == "partly"


@pytest.mark.parametrize(
    "t_cross, verdict", [(0.002, "agrees"), (0.125, "partly"), (None, "differs")]
)
def test_exp2_crossing(t_cross, verdict):
    det = np.full(T.size, 1e-4) if t_cross is None else (T - t_cross) * 1e-3
    e2 = traj(T, 1e-4 * WAVE, det_Jvs=det)
    c = rp.exp2_crossing(e2)
    assert c.verdict == verdict
    if t_cross == 0.125:
        assert "at 125 ms" in c.checks[2].measured
        assert rp.exp2_crossing(e2, Criteria(crossing_time=0.2)).verdict == "agrees"
    # the same crossing in a run that diverged afterwards
    stopped = traj(T, 1e-4 * WAVE, det_Jvs=(T - 0.002) * 1e-3, stop=3.0)
    assert rp.exp2_crossing(stopped).verdict == "differs"


def test_constant_b_b():
    e1 = exp1_like()
    assert rp.constant_suppresses(exp2_like(), e1, END).verdict == "agrees"
    diverged = exp1_like(growth=1.5, stop=5.92)
    c = rp.constant_suppresses(diverged, e1, END)
    assert c.verdict == "differs"
    assert "over 3.92–5.92 s" in c.measured and "constant b_b stopped at 5.92 s" in c.measured


def test_exact_solution():
    near = np.abs(T - 0.3) < 0.1  # |det J_vs| small there
    det = np.where(near, 1e-7, 1e-4)
    cmd = np.zeros((T.size, 3))
    cmd[near, 1] = 1e3  # [rad/s], far beyond the servo's 6 rad/s
    lost = np.where(near, 0.02, 1e-4)  # [m], against 0.05 × 0.08 m = 4 mm
    assert rp.exact_destabilises(traj(T, 0 * T, det_Jvs=det, dq_cmd=cmd, e=lost),
                                 0.08).verdict == "agrees"  # fmt: skip
    calm = traj(T, 0 * T, det_Jvs=det, dq_cmd=cmd * 1e-3, e=np.full(T.size, 1e-4))
    assert rp.exact_destabilises(calm, 0.08).verdict == "differs"
    # the law asks for 1e3 rad/s, the joint-limit guard sends 6 and keeps the path: the
    # speed criterion reads what the law asked for (dq_res), the tracking one what happened
    guarded = traj(T, 0 * T, det_Jvs=det, dq_cmd=np.clip(cmd, -6, 6), e=np.full(T.size, 1e-4))
    guarded.dq_res = cmd
    c = rp.exact_destabilises(guarded, 0.08)
    assert c.verdict == "partly" and [k.passed for k in c.checks] == [True, False]
    assert (
        "asks for up to 1e+03 rad/s" in c.measured
        and "sent, after the joint-limit guard: 6" in c.measured
    )


def test_path_tracking():
    c = rp.path_tracking(traj(T, 0 * T, e=np.full(T.size, 1e-3)), 0.08)
    assert c.verdict == "agrees"
    assert "80 mm radius (160 mm diameter)" in c.measured
    assert rp.path_tracking(traj(T, 0 * T, e=np.full(T.size, 5e-3)), 0.08).verdict == "differs"


def test_runs_list_warnings_and_their_recordings(tmp_path):
    tr = exp2_like()
    out = tmp_path / "rel"
    runs = {}
    for role, name in rp.RECIPES.items():
        folder = out / "runs" / name
        folder.mkdir(parents=True)
        (folder / "recording.rrd").write_bytes(b"")
        summary = {"recipe": name}
        if role == "exp1":
            summary |= {"status": "diverged", "warnings": ["tracking_lost",
                        {"kind": "joint_limit", "message": "joint1 beyond 170°"}]}  # fmt: skip
        runs[role] = JobResult(folder, summary, tr, None, False)
    lines = rp.run_lines(runs, Path("runs/report"))
    first = lines[0]
    assert "**warnings**: tracking_lost; joint_limit (joint1 beyond 170°)" in first
    assert first.startswith("- `trep_r_pinv`: diverged")
    assert "files in [`runs/trep_r_pinv/`](runs/trep_r_pinv/)" in first
    assert first.endswith(", recording: `trep-pin view runs/report/runs/trep_r_pinv`")
    assert all("warnings" not in line for line in lines[1:])
    (out / "runs" / "trep_r_qp" / "recording.rrd").unlink()  # --no-recording: no command
    assert rp.run_lines(runs, Path("my report"))[-1].endswith("](runs/trep_r_qp/)")
    spaced = rp.run_lines(runs, Path("my report"))[0]
    assert spaced.endswith("`trep-pin view 'my report/runs/trep_r_pinv'`")


@pytest.mark.parametrize(
    ("convergence", "said"),
    [(None, "convergence not checked"),
     ({"converged": True}, "converged"),
     ({"converged": False}, "**not converged**"),
     ({"converged": None, "reason": "the reference run was interrupted"},
      "convergence not checked (the reference run was interrupted)")],
)  # fmt: skip
def test_each_run_says_whether_it_was_checked_for_convergence(tmp_path, convergence, said):
    runs = {role: JobResult(tmp_path, {"recipe": name, "convergence": convergence},
                            exp2_like(), None, False) for role, name in rp.RECIPES.items()}  # fmt: skip
    assert all(f"; {said}; files in" in line for line in rp.run_lines(runs, tmp_path))
    assert rp.convergence_state(runs["exp1"].summary) == said


def test_a_claim_on_a_run_completed_with_warnings_says_it_is_not_clean(tmp_path):
    """The claim measured on the exact run, completed at a joint limit: its measurement says
    so; one on a run that diverged says so too (a measurement that compared Exp. 2's peak
    with that of an Exp. 1 diverged before the singularity did not say it)."""
    summaries = {role: {"recipe": name, "status": "completed", "warnings": []}
                 for role, name in rp.RECIPES.items()}  # fmt: skip
    summaries["exact"]["warnings"] = [{"code": "joint_limit"}, {"code": "not_converged"}]
    summaries["exp1"] |= {
        "status": "diverged",
        "warnings": [{"code": "tracking_lost"}],
        "t_end": 1.03,
    }
    runs = {r: JobResult(tmp_path, s, exp2_like(), None, False) for r, s in summaries.items()}
    exact = rp.Claim("Sec. 3", "destabilises", "3.59 mm", (check(True),), runs=("exact",))
    assert rp.claim_caveats(exact, runs) == (
        " — **not a clean result**: `trep_r_exact` completed (joint_limit, not_converged)"
    )
    exp1 = rp.Claim("Exp. 1", "bounded", "50 mm", (check(False),), runs=("exp1", "exp2"))
    assert (
        rp.claim_caveats(exp1, runs)
        == " — rests on a run that stopped: `trep_r_pinv` diverged at 1.03 s"
    )


def test_the_run_figures_say_which_runs_are_not_clean_and_if_they_were_checked(monkeypatch):
    """fig6/fig7 are titled with the run's warnings, all_resolvers.png labels each warned
    run so, and each says whether convergence was checked."""
    import contextlib
    from types import SimpleNamespace

    from trep_pin.report import plots

    drawn = []
    monkeypatch.setattr(plots, "plot_run", lambda out, name, tr, exp, codes, note:
                        drawn.append((out, name, list(codes), note)))  # fmt: skip
    monkeypatch.setattr(plots, "plot_runs", lambda out, runs, title, note:
                        drawn.append((out, [r[0] for r in runs], title, note)))  # fmt: skip
    folder = SimpleNamespace(writing=contextlib.contextmanager(lambda name: iter([name])))

    def run(warnings=(), convergence=None):
        summary = {"status": "completed", "warnings": [{"code": c} for c in warnings],
                   "convergence": convergence}  # fmt: skip
        return SimpleNamespace(summary=summary, trajectory=None, experiment=None)

    runs = {key: run() for key in rp.RECIPES} | {"exact": run(["joint_limit"])}
    runs["exp1"] = run(["tracking_lost"], {"converged": True})
    plots.write_run_figures(folder, runs)
    unchecked = "convergence not checked (--check-convergence)"
    fig6, fig7, every = drawn
    assert fig6 == ("fig6_pinv.png", "trep_r_pinv", ["tracking_lost"],
                    "convergence checked against a reference integration")  # fmt: skip
    assert fig7 == ("fig7_pinv_sc.png", "trep_r_pinv_sc", [], unchecked)
    assert every[0] == "all_resolvers.png" and every[3] == "convergence checked for 1 of 5 runs"
    assert every[1][0] == "trep_r_pinv\n(not clean: tracking_lost)"
    assert "trep_r_exact\n(not clean: joint_limit)" in every[1]
    assert "trep_r_pinv_sc" in every[1]


def test_every_recipe_is_checked_before_any_run(tmp_path, capsys):
    """A bad recipe in --recipes (the last one run, here) stops the report before its
    first run: nothing is run or written, as with trep-pin run's recipes."""
    recipes = tmp_path / "recipes"
    recipes.mkdir()
    for name in rp.RECIPES.values():
        text = (rp.ROOT / "recipes" / f"{name}.yaml").read_text()
        text = text.replace("../robots/", f"{rp.ROOT / 'robots'}/")
        if name == "trep_r_qp":
            assert "  K: 10.0 " in text
            text = text.replace("  K: 10.0 ", "  K: .nan ")
        (recipes / f"{name}.yaml").write_text(text)
    out = tmp_path / "report"
    assert main(["report", "--recipes", str(recipes), "--out", str(out)]) == 2
    printed = capsys.readouterr()
    assert "running" not in printed.out
    assert f"{recipes / 'trep_r_qp.yaml'}: gains.K: expected a finite number, got nan" in (
        printed.err
    )
    assert list(tmp_path.iterdir()) == [recipes]


def _short_recipes(tmp_path: Path, fail_at: float | None) -> Path:
    """The report's recipes, 0.5 s long; Exp. 2's resolver raising from ``fail_at`` [s]."""
    recipes = tmp_path / "recipes"
    recipes.mkdir()
    (recipes / "raising.py").write_text(
        "from trep_pin.resolvers import PinvSC\n"
        "class RaisingSC(PinvSC):\n"
        "    def __init__(self, fail_at=0.2, **kw):\n"
        "        super().__init__(**kw)\n"
        "        self.fail_at = fail_at\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        if ref.t >= self.fail_at:\n"
        "            raise FloatingPointError('my bug')\n"
        "        return super().solve(kin, v_ref, ref)\n"
    )
    for name in rp.RECIPES.values():
        text = (rp.ROOT / "recipes" / f"{name}.yaml").read_text()
        text = text.replace("../robots/", f"{rp.ROOT / 'robots'}/")
        text = re.sub(r"(\nsimulation:\n  duration:) 8.0", r"\1 0.5", text)
        if name == "trep_r_pinv_sc" and fail_at is not None:
            assert "  name: pinv_sc\n  params:\n" in text
            text = text.replace(
                "  name: pinv_sc\n  params:\n",
                f"  name: raising.py:RaisingSC\n  params:\n    fail_at: {fail_at}\n",
            )
        (recipes / f"{name}.yaml").write_text(text)
    return recipes


def test_a_run_its_resolver_stops_is_kept_in_the_report(tmp_path, capsys):
    """Exp. 2's resolver raising at 0.2 s: the report stopped, and its message named the
    run's folder inside the report being written, which was then deleted with the finished
    runs.  Now the report is written with the run ``failed`` (its claims say they rest on
    a run that stopped), then the error is raised (exit status 1), as ``run`` does."""
    recipes = _short_recipes(tmp_path, 0.2)
    out = tmp_path / "report"
    with pytest.raises(FloatingPointError, match="my bug") as info:
        main(["report", "--recipes", str(recipes), "--out", str(out)])
    assert any(f"the report, with what each run recorded, is in {out}/" in n
               for n in info.value.__notes__)  # fmt: skip
    assert not any("incomplete" in n for n in info.value.__notes__)
    s = json.loads((out / "runs" / "trep_r_pinv_sc" / "summary.json").read_text())
    assert s["status"] == "failed" and s["error"]["type"] == "FloatingPointError"
    assert s["t_end"] == pytest.approx(0.199)  # its last row: the step before the error
    text = (out / "report.md").read_text()
    assert "`trep_r_pinv_sc` failed at 0.20 s" in text
    for name in rp.RECIPES.values():
        assert (out / "runs" / name / "summary.json").is_file()
    # the command that finds the crossings: this report's recipe, and the run it wrote
    assert (f"`trep-pin singularities {recipes / 'trep_r_pinv_sc.yaml'} --run "
            f"{out / 'runs' / 'trep_r_pinv_sc'}`") in text  # fmt: skip


def test_a_report_whose_exp2_recorded_no_step_is_written(tmp_path):
    """Exp. 2's resolver raising at its first step (no row): report.md took the range of
    joint 1 over no rows and raised, losing every run; it says so now."""
    recipes = _short_recipes(tmp_path, 0.0)
    out = tmp_path / "report"
    with pytest.raises(FloatingPointError, match="my bug"):
        main(["report", "--recipes", str(recipes), "--out", str(out)])
    text = (out / "report.md").read_text()
    assert "Exp. 2 recorded no step (it stopped at its start)" in text
    assert "`trep_r_pinv_sc` failed at 0.00 s" in text


def test_an_error_in_making_the_report_keeps_its_runs(tmp_path, monkeypatch):
    """Any error of the report's own after its runs (a claim, a figure): the runs were lost
    with the folder; they are kept, report.md says the report could not be made and why,
    and the error is raised once the folder is written."""
    from trep_pin.report import make

    def broken(*args, **kwargs):
        raise ZeroDivisionError("a claim's bug")

    monkeypatch.setattr(make, "paper_claims", broken)
    out = tmp_path / "report"
    with pytest.raises(ZeroDivisionError, match="a claim's bug"):
        main(["report", "--recipes", str(_short_recipes(tmp_path, None)), "--out", str(out)])
    text = (out / "report.md").read_text()
    assert text.startswith("# The report could not be made")
    assert "ZeroDivisionError: a claim's bug" in text
    for name in rp.RECIPES.values():
        assert json.loads((out / "runs" / name / "summary.json").read_text())["error"] is None


# ------------------------------------------------------------ the real report
@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """The report, made as a user makes it: ``--out`` relative to the folder it runs in,
    which holds the main command's ``runs/`` too."""
    out = tmp_path_factory.mktemp("report")
    (out.parent / "runs" / "trep_r_pinv").mkdir(parents=True, exist_ok=True)
    cwd = os.getcwd()
    os.chdir(out.parent)
    try:
        assert main(["report", "--out", out.name]) == 0
    finally:
        os.chdir(cwd)
    return out


def test_the_exact_runs_claim_is_not_a_clean_result_and_no_run_was_checked(report):
    text = (report / "report.md").read_text()
    assert "The convergence of the runs was not checked" in text
    assert "`trep-pin report --check-convergence`" in text
    row = next(line for line in text.splitlines() if line.startswith("| Sec. 3 |"))
    assert "**not a clean result**: `trep_r_exact` completed (joint_limit" in row
    runs = [line for line in text.splitlines() if line.startswith("- `trep_r_")]
    assert len(runs) == 5 and all("; convergence not checked; " in line for line in runs)


def test_files(report):
    for f in ("report.md", "fig2_singularities.png", "fig2_start.png", "fig6_pinv.png",
              "fig7_pinv_sc.png", "all_resolvers.png", "fig2_singularities.csv"):  # fmt: skip
        assert (report / f).stat().st_size > 0, f
    for name in ("trep_r_pinv", "trep_r_pinv_sc", "trep_r_exact", "trep_r_qp"):
        assert (report / "runs" / name / "recording.rrd").is_file()


def claims(text: str) -> dict[str, str]:
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        if len(cells) == 5 and cells[4] in rp.VERDICTS:
            rows[cells[1]] = cells[4]
    return rows


def test_verdicts_follow_the_runs(report):
    text = (report / "report.md").read_text()
    rows = claims(text)
    assert len(rows) == 9
    n = {v: sum(r == v for r in rows.values()) for v in rp.VERDICTS}
    words = {"agrees": ("agrees", "agree"), "partly": ("partly",) * 2,
             "differs": ("differs", "differ")}  # fmt: skip
    assert f"**{', '.join(f'{n[v]} {words[v][n[v] != 1]}' for v in rp.VERDICTS)}**" in text
    exp1 = json.loads((report / "runs" / "trep_r_pinv" / "summary.json").read_text())
    verdict = next(v for k, v in rows.items() if k.startswith("These vibrations are not"))
    assert (verdict == "differs") == exp1["diverged"]
    constant = json.loads(
        (report / "runs" / "trep_r_pinv_sc_constant" / "summary.json").read_text()
    )
    verdict = next(v for k, v in rows.items() if k.startswith("b_b set to a nonzero constant"))
    assert (verdict == "differs") == constant["diverged"]
    exp2 = json.loads((report / "runs" / "trep_r_pinv_sc" / "summary.json").read_text())
    assert f"{exp2['max_e_track'] * 1e3:.3g} mm" in text
    assert "80 mm radius (160 mm diameter)" in text
    assert CRITERIA.table() in text
    # every claim that does not agree is explained with the criteria it misses
    section = text.split("## Where the simulation differs")[1]
    for claim, verdict in rows.items():
        if verdict != "agrees":
            assert claim.replace("\\|", "|") in section


def test_runs_are_named_where_they_are(report, monkeypatch):
    """Each run's link is relative to report.md; its command, typed in the folder the report
    ran in, opens that run's recording (not the main command's ``runs/<recipe>/``)."""
    from trep_pin.cli.view import find_recording

    text = (report / "report.md").read_text()
    monkeypatch.chdir(report.parent)
    for name in rp.RECIPES.values():
        line = next(x for x in text.splitlines() if x.startswith(f"- `{name}`:"))
        link = re.search(r"\]\(([^)]+)\)", line).group(1)
        assert link == f"runs/{name}/" and (report / link / "recording.rrd").is_file()
        folder = re.search(r"`trep-pin view ([^`]+)`", line).group(1)
        assert folder == f"{report.name}/runs/{name}"
        assert find_recording(Path(folder)).resolve() == report / "runs" / name / "recording.rrd"
    assert "rerun runs/<recipe>/recording.rrd" not in text


#: Each claim's verdict today, as the README states it ("Today: 3 agree, 4 partly, 2 differ").
README_VERDICTS = {
    "Free vibration of the base": "agrees",
    "Pseudoinverse only (b_b = 0): initially only slight": "partly",
    "These vibrations are not suppressed": "differs",
    "Pseudoinverse + SC vibration suppression: the base deflects": "partly",
    "Thereafter vibrations are suppressed": "agrees",
    "The system does not destabilise": "partly",
    "b_b set to a nonzero constant": "differs",
    "The exact solution J_vs⁻¹ (eq. 9) destabilises": "partly",
    "Pseudoinverse-based control ensures end-tip path tracking": "agrees",
}


def test_each_verdict_is_the_readme_s(report):
    rows = claims((report / "report.md").read_text())
    got = {}
    for start in README_VERDICTS:
        matching = [v for k, v in rows.items() if k.startswith(start)]
        assert len(matching) == 1, start
        got[start] = matching[0]
    assert got == README_VERDICTS
    readme = (ROOT / "README.md").read_text()
    assert "Today: 3 agree, 4 partly, 2 differ" in readme
    assert "**3 agree, 4 partly, 2 differ**" in (report / "report.md").read_text()
