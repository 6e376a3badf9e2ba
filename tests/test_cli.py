"""The command line end to end: run folders, files, summaries, failures."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from trep_pin.cli import main

ROOT = Path(__file__).resolve().parents[1]


def short_recipe(tmp_path: Path, name: str, duration: float = 0.3, **changes) -> Path:
    data = yaml.safe_load((ROOT / "recipes" / "trep_r_pinv_sc.yaml").read_text())
    data["name"] = name
    data["robot"]["urdf"] = str(ROOT / "robots" / "trep_r.urdf")
    data["simulation"]["duration"] = duration
    for dotted, value in changes.items():
        node = data
        parts = dotted.split("__")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def own_resolver(tmp_path: Path, name: str, solve: str, imports: str = "") -> Path:
    """A short recipe whose resolver is ``name.py:Name`` (tmp_path), ``solve``'s body given."""
    (tmp_path / f"{name}.py").write_text(
        f"{imports}\nfrom trep_pin import Resolver, Resolution\n"
        "from trep_pin.resolvers import pinv_apply\n"
        f"class {name.title()}(Resolver):\n"
        f"    def solve(self, kin, v_ref, ref):\n        {solve}\n"
    )
    return short_recipe(tmp_path, name, resolver={"name": f"{name}.py:{name.title()}"})


def read_csv(path: Path):
    with path.open() as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def test_run_writes_three_files_and_a_summary(tmp_path, capsys):
    recipe = short_recipe(tmp_path, "short")
    out = tmp_path / "runs"
    assert main(["run", str(recipe), "--out", str(out)]) == 0
    run = out / "short"
    for f in ("timeseries.csv", "summary.json", "recording.rrd", "recipe.yaml"):
        assert (run / f).is_file(), f
    header, rows = read_csv(run / "timeseries.csv")
    expected = (
        ["t", "xi_base_x"]
        + [f"q_joint{i}" for i in (1, 2, 3)]
        + [f"dq_joint{i}" for i in (1, 2, 3)]
        + [f"dq_cmd_joint{i}" for i in (1, 2, 3)]
        + ["p_x", "p_y", "pd_x", "pd_y", "e_track", "det_JJt", "det_Jvs"]
    )
    for col in expected:
        assert col in header, col
    assert len(rows) == 301  # 300 control steps and the final state
    t = [float(r[0]) for r in rows]
    assert t[0] == 0.0 and t[-1] == pytest.approx(0.3)
    assert all(b - a == pytest.approx(1e-3) for a, b in zip(t, t[1:]))
    s = json.loads((run / "summary.json").read_text())
    keys = ["recipe", "resolver", "completed", "diverged", "reason", "t_end", "max_abs_xi",
            "rms_xi_last_2s", "max_e_track", "rms_e_track", "min_det_JJt",
            "det_Jvs_sign_changes", "wall_time_s"]  # fmt: skip
    for k in keys:
        assert k in s, k
    assert s["completed"] is True and s["diverged"] is False and s["recipe"] == "short"
    assert s["resolver"].startswith("PinvSC(mode='damped'")
    e = [float(r[header.index("e_track")]) for r in rows]
    assert s["max_e_track"] == pytest.approx(max(e), rel=1e-6)
    xi = [abs(float(r[header.index("xi_base_x")])) for r in rows]
    assert s["max_abs_xi"] == pytest.approx(max(xi), rel=1e-6)
    printed = capsys.readouterr().out
    assert (
        "short: completed" in printed and "| short | PinvSC damped | completed | 0.30 |" in printed
    )


def test_rerun_replaces_the_old_folder_and_refuses_foreign_folders(tmp_path, capsys):
    recipe = short_recipe(tmp_path, "again", duration=0.05)
    out = tmp_path / "runs"
    assert main(["run", str(recipe), "--out", str(out), "--no-recording"]) == 0
    assert main(["run", str(recipe), "--out", str(out), "--no-recording"]) == 0
    assert "replaced the earlier run" in capsys.readouterr().out
    # what the run did not write in its folder is not deleted with it: refused, named
    (out / "again" / "notes.txt").write_text("mine")
    (out / "again" / "preview-again").mkdir()
    assert main(["run", str(recipe), "--out", str(out), "--no-recording"]) == 2
    err = capsys.readouterr().err
    assert "holds what trep-pin run did not write (notes.txt, preview-again)" in err
    assert (out / "again" / "notes.txt").read_text() == "mine"
    (out / "again" / "notes.txt").unlink()
    (out / "again" / "preview-again").rmdir()
    assert main(["run", str(recipe), "--out", str(out), "--no-recording"]) == 0
    foreign = tmp_path / "mine" / "again"
    foreign.mkdir(parents=True)
    (foreign / "notes.txt").write_text("keep me")
    assert main(["run", str(recipe), "--out", str(tmp_path / "mine")]) == 2
    assert (foreign / "notes.txt").read_text() == "keep me"
    assert "not written by trep-pin" in capsys.readouterr().err


def test_a_run_shorter_than_the_late_window_says_its_rms_is_the_whole_run_s(tmp_path, capsys):
    """'rms Δξ last 2 s' of a 1.5 s run is its whole run's, transient included, and was
    quoted as the last 2 s, clean and converged: the table's footer says so."""
    short = short_recipe(tmp_path, "short", duration=1.5)
    out = tmp_path / "runs"
    assert main(["run", str(short), "--out", str(out), "--no-recording"]) == 0
    text = capsys.readouterr().out
    assert "rms Δξ last 2 s of short (1.5 s): over the whole run, shorter than the window" in text
    long = short_recipe(tmp_path, "long", duration=2.0)
    assert main(["run", str(long), "--out", str(out), "--no-recording"]) == 0
    assert "shorter than the window" not in capsys.readouterr().out


def test_diverged_run_still_writes_everything(tmp_path, capsys):
    recipe = short_recipe(
        tmp_path, "blowup", duration=2.0, simulation__limits={"max_deflection": 2e-4}
    )
    out = tmp_path / "runs"
    assert main(["run", str(recipe), "--out", str(out)]) == 0
    run = out / "blowup"
    s = json.loads((run / "summary.json").read_text())
    assert s["diverged"] is True and s["completed"] is False
    assert "deflection" in s["reason"]
    assert s["t_end"] < 2.0
    _, rows = read_csv(run / "timeseries.csv")
    assert float(rows[-1][0]) == pytest.approx(s["t_end"])
    assert (run / "recording.rrd").stat().st_size > 0
    assert "DIVERGED" in capsys.readouterr().out


def test_ctrl_c_writes_what_was_recorded(tmp_path, capsys):
    (tmp_path / "interrupting.py").write_text(
        "from trep_pin import Resolver, Resolution\n"
        "from trep_pin.resolvers import pinv_apply\n"
        "class StopAt(Resolver):\n"
        "    def __init__(self, step=100):\n"
        "        self.step = step\n"
        "        self.calls = 0\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        self.calls += 1\n"
        "        if self.calls > self.step:\n"
        "            raise KeyboardInterrupt\n"
        "        return Resolution(pinv_apply(kin.J, v_ref))\n"
    )
    recipe = short_recipe(
        tmp_path, "stopped", resolver={"name": "interrupting.py:StopAt", "params": {"step": 100}}
    )
    out = tmp_path / "runs"
    assert main(["run", str(recipe), "--out", str(out)]) == 130
    run = out / "stopped"
    s = json.loads((run / "summary.json").read_text())
    assert s["interrupted"] is True and s["completed"] is False
    assert "interrupted" in s["reason"]
    _, rows = read_csv(run / "timeseries.csv")
    assert len(rows) == 100
    assert (run / "recording.rrd").is_file()


def test_a_resolver_error_still_writes_what_was_recorded(tmp_path):
    (tmp_path / "buggy.py").write_text(
        "from trep_pin import Resolver, Resolution\n"
        "from trep_pin.resolvers import pinv_apply\n"
        "class Buggy(Resolver):\n"
        "    def __init__(self):\n"
        "        self.calls = 0\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        self.calls += 1\n"
        "        if self.calls > 40:\n"
        "            raise ValueError('bug in my resolver')\n"
        "        return Resolution(pinv_apply(kin.J, v_ref))\n"
    )
    recipe = short_recipe(tmp_path, "buggy", resolver={"name": "buggy.py:Buggy"})
    out = tmp_path / "runs"
    with pytest.raises(ValueError, match="bug in my resolver") as info:
        main(["run", str(recipe), "--out", str(out)])
    assert any("what the run recorded is in" in n for n in getattr(info.value, "__notes__", []))
    run = out / "buggy"
    s = json.loads((run / "summary.json").read_text())
    assert s["failed"] is True and s["completed"] is False and s["diverged"] is False
    assert s["reason"] == "ValueError at t = 0.040 s: bug in my resolver"
    _, rows = read_csv(run / "timeseries.csv")
    assert len(rows) == 40
    assert (run / "recording.rrd").is_file()


def test_a_run_whose_code_fails_does_not_stop_the_next_recipes(tmp_path, capsys):
    """``trep-pin run A B C``: A's resolver raises at 40 ms; A's files are written, B and C
    run, the table has all three, and then A's error is shown (exit 1, as compare does)."""
    (tmp_path / "buggy.py").write_text(
        "from trep_pin import Resolver, Resolution\n"
        "from trep_pin.resolvers import pinv_apply\n"
        "class Buggy(Resolver):\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        if ref.t >= 0.04:\n"
        "            raise ValueError('bug in my resolver')\n"
        "        return Resolution(pinv_apply(kin.J, v_ref))\n"
    )
    recipes = [short_recipe(tmp_path, "a", 0.1, resolver={"name": "buggy.py:Buggy"}),
               short_recipe(tmp_path, "b", 0.1), short_recipe(tmp_path, "c", 0.1)]  # fmt: skip
    out = tmp_path / "runs"
    with pytest.raises(ValueError, match="bug in my resolver") as info:
        main(["run", *map(str, recipes), "--out", str(out), "--no-recording"])
    assert any("what the run recorded is in" in n for n in info.value.__notes__)
    printed = capsys.readouterr().out
    assert "  a: FAILED - ValueError at t = 0.040 s: bug in my resolver; files in" in printed
    assert "3 run(s)" in printed and "| a | Buggy | failed |" in printed
    for name, status in (("a", "failed"), ("b", "completed"), ("c", "completed")):
        assert json.loads((out / name / "summary.json").read_text())["status"] == status


def test_every_failed_run_keeps_its_traceback(tmp_path, capsys):
    """``trep-pin run A B C`` with A and C stopped by their code's errors: only A's error
    was shown and C's traceback was nowhere; now C's is printed before A's is raised, and
    each one's is in its summary.json (a completed run's ``error`` is null)."""
    (tmp_path / "buggy.py").write_text(
        "from trep_pin import Resolver, Resolution\n"
        "from trep_pin.resolvers import pinv_apply\n"
        "def first_bug():\n"
        "    raise ValueError('first bug')\n"
        "def second_bug():\n"
        "    raise KeyError('second bug')\n"
        "class First(Resolver):\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        if ref.t >= 0.04:\n"
        "            first_bug()\n"
        "        return Resolution(pinv_apply(kin.J, v_ref))\n"
        "class Second(First):\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        if ref.t >= 0.02:\n"
        "            second_bug()\n"
        "        return Resolution(pinv_apply(kin.J, v_ref))\n"
    )
    recipes = [short_recipe(tmp_path, "a", 0.1, resolver={"name": "buggy.py:First"}),
               short_recipe(tmp_path, "b", 0.1),
               short_recipe(tmp_path, "c", 0.1, resolver={"name": "buggy.py:Second"})]  # fmt: skip
    out = tmp_path / "runs"
    with pytest.raises(ValueError, match="first bug") as info:
        main(["run", *map(str, recipes), "--out", str(out), "--no-recording"])
    assert any("2 runs failed" in n for n in info.value.__notes__)
    err = capsys.readouterr().err
    assert "failed run 2 of 2" in err and "in second_bug" in err and "KeyError" in err
    for name, kind, where in (("a", "ValueError", "first_bug"), ("c", "KeyError", "second_bug")):
        error = json.loads((out / name / "summary.json").read_text())["error"]
        assert error["type"] == kind and f"in {where}" in error["traceback"]
    assert json.loads((out / "b" / "summary.json").read_text())["error"] is None


@pytest.mark.parametrize(
    "returned, message",
    [
        (
            "Resolution(np.zeros(2))",
            "resolver Wrong() returned a command of shape (2,), expected (3,)",
        ),
        (
            "None",
            "resolver Wrong.solve() returned NoneType; expected a trep_pin.Resolution "
            "(dq, diagnostics)",
        ),
    ],
)
def test_a_solve_that_returns_no_command_fails_the_run_with_its_files(
    tmp_path, capsys, returned, message
):
    """A run stopped by what the user's solve() returned: its files are written, and the
    exit status is that of a failed run (1), not of bad input (2: nothing written)."""
    (tmp_path / "wrong.py").write_text(
        "import numpy as np\n"
        "from trep_pin import Resolver, Resolution\n"
        "from trep_pin.resolvers import pinv_apply\n"
        "class Wrong(Resolver):\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        if ref.t >= 0.04:\n"
        f"            return {returned}\n"
        "        return Resolution(pinv_apply(kin.J, v_ref))\n"
    )
    recipe = short_recipe(tmp_path, "wrong", resolver={"name": "wrong.py:Wrong"})
    out = tmp_path / "runs"
    assert main(["run", str(recipe), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"trep-pin: error: {message}\n" in err
    assert f"what the run recorded is in {out / 'wrong'}/" in err
    s = json.loads((out / "wrong" / "summary.json").read_text())
    assert s["status"] == "failed" and s["reason"].endswith(f"at t = 0.040 s: {message}")
    _, rows = read_csv(out / "wrong" / "timeseries.csv")
    assert len(rows) == 40
    assert (out / "wrong" / "recording.rrd").is_file()


@pytest.mark.parametrize("blocker", ["foreign folder", "file", "locked"])
def test_a_run_folder_that_may_not_be_replaced_stops_the_command_before_any_run(
    tmp_path, capsys, blocker
):
    """The second recipe's folder is another's (or a file): refused before the first run,
    which once ran and was written before the exit status said that nothing was."""
    first, second = short_recipe(tmp_path, "first"), short_recipe(tmp_path, "second")
    out = tmp_path / "runs"
    out.mkdir()
    lock = None
    if blocker == "file":
        (out / "second").write_text("mine\n")
    elif blocker == "locked":  # another process writing it (this one, by another lock)
        from trep_pin.folders import FolderLock

        lock = FolderLock(out / "second", "trep-pin run").acquire()
    else:
        (out / "second").mkdir()
        (out / "second" / "notes.txt").write_text("mine\n")
    try:
        code = main(["run", str(first), str(second), "--out", str(out)])
    finally:
        if lock is not None:
            lock.release()
    assert code == (3 if blocker == "file" else 2)
    assert "second" in capsys.readouterr().err
    assert "first" not in [p.name for p in out.iterdir()]  # the first did not run


def test_the_footer_says_whose_convergence_was_not_checked():
    """A check asked for whose reference run was interrupted checked nothing: the footer
    says so (it once said nothing, as if every figure had been checked)."""
    from trep_pin.cli.options import none_checked

    made = {"status": "completed", "convergence": {"converged": True}}
    off = {"status": "completed", "convergence": {"converged": False}}
    cut = {"status": "completed", "convergence": {"converged": None}}
    unasked = {"status": "diverged", "convergence": None}
    failed = {"status": "failed", "convergence": None}
    assert none_checked([made, off, failed]) is None
    assert none_checked([made, cut]).startswith("convergence not checked for 1 of 2 run(s)")
    assert none_checked([cut]).startswith("convergence not checked for 1 of 1 run(s)")
    assert "--check-convergence" in none_checked([unasked, failed])
    assert "nothing to check" in none_checked([failed])


def test_a_run_that_fails_at_its_first_step_shows_no_figures_and_keeps_its_files(tmp_path, capsys):
    """A resolver that refuses its first command: no step recorded, so no figure — the
    table shows ``-`` where ``run`` and ``compare`` have none (``run`` once raised a
    TypeError formatting None), the files are written, the exit status says it failed."""
    solve = "raise ResolverError('no command here')"
    recipe = own_resolver(
        tmp_path, "refuses", solve, "from trep_pin.exceptions import ResolverError"
    )
    good = short_recipe(tmp_path, "good", duration=0.05)
    out = tmp_path / "runs"
    assert main(["run", str(recipe), "--out", str(out)]) == 1
    captured = capsys.readouterr()
    row = next(line for line in captured.out.splitlines() if line.startswith("| refuses |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2] == "failed" and cells[3] == "0.00"
    assert cells[4:10] == ["-"] * 6, row  # the AS sign changes too: no row to count in
    assert "no command here" in captured.err
    nothing = "convergence not checked: no run completed or diverged (nothing to check)"
    assert captured.out.splitlines()[-1] == nothing  # not: pass --check-convergence
    assert main(["run", str(recipe), "--out", str(out), "--check-convergence"]) == 1
    assert capsys.readouterr().out.splitlines()[-1] == nothing
    s = json.loads((out / "refuses" / "summary.json").read_text())
    assert s["steps"] == 0 and s["failed"] is True and s["max_abs_dq_cmd"] is None
    header, rows = read_csv(out / "refuses" / "timeseries.csv")
    assert header[0] == "t" and rows == []
    assert (out / "refuses" / "recording.rrd").stat().st_size > 0
    assert main(["compare", str(good), str(recipe), "--out", str(tmp_path / "cmp")]) == 1
    table = capsys.readouterr().out
    row = next(line for line in table.splitlines() if line.startswith("| refuses |"))
    assert [c.strip() for c in row.strip("|").split("|")][9] == "-", row  # not nan
    assert (tmp_path / "cmp" / "compare.png").is_file()


def test_a_resolver_that_calls_sys_exit_fails_its_run_and_ends_nothing_else(tmp_path, capsys):
    """sys.exit() in solve() ended the whole command: no files, no message, the recipes
    after it never run, the exit status the resolver's (0 read as success). It is now an
    error of the run: its files written, the next recipe run, exit 1; preview names the
    recipe."""
    solve = (
        "if ref.t >= 0.02:\n            sys.exit(0)\n"
        "        return Resolution(pinv_apply(kin.J, v_ref))"
    )
    quits = own_resolver(tmp_path, "quits", solve, "import sys")
    assert main(["run", str(quits), str(short_recipe(tmp_path, "good", duration=0.05)),
                 "--out", str(tmp_path / "runs")]) == 1  # fmt: skip
    out = tmp_path / "runs"
    assert "Quits.solve() raised SystemExit(0); a resolver may not end" in capsys.readouterr().err
    s = json.loads((out / "quits" / "summary.json").read_text())
    assert s["status"] == "failed" and s["steps"] == 20
    assert json.loads((out / "good" / "summary.json").read_text())["status"] == "completed"
    capsys.readouterr()
    assert main(["preview", str(quits), "--out", str(tmp_path / "pv")]) == 1  # as the run
    err = capsys.readouterr().err
    assert f"{quits}: in the rollout: resolver Quits.solve() raised SystemExit(0)" in err


def test_check_and_run_refuse_a_start_where_a_relative_parameter_has_no_scale(tmp_path, capsys):
    """pinv_sc's lam_rel at a start on an algorithmic singularity (det J_vs = 0 with links
    2 and 3 along the base's axis): ``check`` passed it and the run failed at t = 0; both
    now refuse it with the file and key, before any run. An absolute lam there is run."""
    bad = short_recipe(
        tmp_path, "singular", initial={"q_deg": [139, -139, 0]},
        resolver={"name": "pinv_sc", "params": {"mode": "damped", "lam_rel": 0.2}},
    )  # fmt: skip
    out = tmp_path / "runs"
    for argv in (["check", str(bad)], ["run", str(bad), "--out", str(out)]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert f"{bad}: resolver.params: at the start: pinv_sc: the start is at an " in err
        assert "lam_rel has no scale; give lam (absolute)" in err
    assert not out.exists()
    qp = short_recipe(tmp_path, "singular_qp", initial={"q_deg": [139, -139, 0]},
                      resolver={"name": "qp"})  # fmt: skip
    assert main(["check", str(qp)]) == 2  # its w_vs was 0: a run without suppression
    err = capsys.readouterr().err
    assert f"{qp}: resolver.params: at the start: qp: the start is at an algorithmic " in err
    absolute = short_recipe(
        tmp_path, "absolute", duration=0.05, initial={"q_deg": [139, -139, 0]},
        resolver={"name": "pinv_sc", "params": {"mode": "damped", "lam": 3e-5}},
    )  # fmt: skip
    assert main(["check", str(absolute)]) == 0
    assert main(["run", str(absolute), "--out", str(out)]) in (0, 1)  # ran: a result, not refused
    assert (out / "absolute" / "summary.json").is_file()


def test_the_start_command_tried_at_build_leaves_the_run_as_it_was(monkeypatch):
    """build_experiment asks the resolver for its start command once (then resets it):
    the run gives the same numbers as one built without that trial, relative lam and QP
    weights included."""
    import numpy as np

    from trep_pin import build_experiment, load_recipe, simulate
    from trep_pin.recipe import resolver_section

    for name in ("trep_r_pinv_sc.yaml", "trep_r_qp.yaml"):
        recipe = load_recipe(ROOT / "recipes" / name).with_overrides({"simulation.duration": 0.3})
        tried = simulate(build_experiment(recipe))
        with monkeypatch.context() as m:
            m.setattr(resolver_section, "first_command", lambda exp: None)
            plain = simulate(build_experiment(recipe))
        assert tried.count == plain.count > 0
        for field in ("q", "xi", "dq_cmd", "dq_res"):
            a, b = getattr(tried, field), getattr(plain, field)
            assert np.array_equal(a, b, equal_nan=True), (name, field)


def test_bad_recipe_fails_before_any_run(tmp_path, capsys):
    good = short_recipe(tmp_path, "good", duration=0.05)
    bad = short_recipe(tmp_path, "bad", resolver={"name": "nope"})
    out = tmp_path / "runs"
    assert main(["run", str(good), str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml: resolver.name: unknown resolver 'nope'" in err
    assert not (out / "good").exists()


def test_check_and_resolvers_commands(capsys):
    assert main(["check", str(ROOT / "recipes" / "trep_r_qp.yaml")]) == 0
    assert "ok" in capsys.readouterr().out
    assert main(["resolvers"]) == 0
    listed = capsys.readouterr().out
    for name in ("pinv", "pinv_sc", "exact", "qp"):
        assert name in listed


def test_module_entry_point(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "trep_pin", "check", str(ROOT / "recipes" / "trep_r_pinv.yaml")],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert r.returncode == 0, r.stderr
    assert "Pinv()" in r.stdout


def test_run_deflection_scale_reaches_the_recording(tmp_path, capsys):
    import rerun as rr

    recipe = short_recipe(tmp_path, "scaled")
    out = tmp_path / "runs"
    assert main(["run", str(recipe), "--out", str(out), "--deflection-scale", "20"]) == 0
    store = rr.chunk.RrdReader(out / "scaled" / "recording.rrd").store()
    scales = [
        chunk.to_record_batch().column("deflection_scale").to_pylist()
        for chunk in store.stream().to_chunks()
        if str(chunk.entity_path) == "/__properties/run"
    ]
    assert scales == [[[20.0]]]
    summary = json.loads((out / "scaled" / "summary.json").read_text())
    assert summary["deflection_unit"] == "m"
    with pytest.raises(SystemExit):
        main(["run", str(recipe), "--deflection-scale", "0"])
    assert "expected a finite factor >= 1, got '0'" in capsys.readouterr().err
    # with --no-recording it scaled nothing, silently: refused, nothing run
    args = ["run", str(recipe), "--out", str(tmp_path / "none"), "--no-recording"]
    assert main([*args, "--deflection-scale", "5"]) == 2
    assert "which --no-recording leaves out" in capsys.readouterr().err
    assert not (tmp_path / "none").exists()


def test_warnings_are_one_line(tmp_path):
    """A warning on the command line: 'trep-pin: warning: ...', without a source line."""
    text = (ROOT / "robots" / "planar_4r.urdf").read_text()
    missing = '<visual><geometry><mesh filename="gone.stl"/></geometry></visual>'
    path = tmp_path / "arm.urdf"
    path.write_text(text.replace("</link>", missing + "</link>", 1))
    recipe = short_recipe(tmp_path, "warned")
    data = yaml.safe_load(recipe.read_text())
    data["robot"] = {
        "urdf": str(path),
        "mount": {"axes": ["x"], "stiffness": 100.0, "mass": 1.0},
        "task": {"frame": "tip", "axes": ["x", "y"]},
    }
    data["initial"] = {"q_deg": [117, -40, -35, -25]}
    recipe.write_text(yaml.safe_dump(data))
    env = {**os.environ, "TREP_PIN_CACHE": str(tmp_path / "cache")}
    res = subprocess.run(
        [sys.executable, "-m", "trep_pin", "check", str(recipe)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert lines and all(line.startswith("trep-pin: warning: ") for line in lines), res.stderr
    assert "gone.stl" in res.stderr


def partial_recipe(tmp_path: Path, name: str = "partial", **extra) -> Path:
    """The planar 4R on a base deflecting along x, y and z, 0.2 s: k = 3 > n - m = 2, so
    every suppressing resolver warns that its suppression can only be partial."""
    data = yaml.safe_load((ROOT / "recipes" / "planar_4r_pinv_sc.yaml").read_text())
    data["name"] = name
    data["robot"]["urdf"] = str(ROOT / "robots" / "planar_4r.urdf")
    data["robot"]["mount"].update(axes=["x", "y", "z"], stiffness=[200.0, 300.0, 300.0],
                                  damping=[0.4, 0.5, 0.5])  # fmt: skip
    data["simulation"]["duration"] = 0.2
    data.update(extra)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def warning_lines(stderr: str) -> list[str]:
    """The warnings of a command's stderr; every other line is a progress line."""
    lines = [line for line in stderr.splitlines() if line.strip()]
    progress = [line for line in lines if line.startswith("  ") and "%" in line]
    warned = [line for line in lines if line not in progress]
    assert all(line.startswith("trep-pin: warning: ") for line in warned), stderr
    assert "Warning:" not in stderr, stderr  # no raw 'file:line: UserWarning: ...' lines
    return warned


def test_each_warning_once_per_command(tmp_path):
    """A run checked for convergence builds its experiment twice, a comparison once per
    resolver: the command shows each warning once, on one line."""
    recipe = partial_recipe(tmp_path)
    env = {**os.environ, "TREP_PIN_CACHE": str(tmp_path / "cache")}
    commands = {
        "run": ["run", str(recipe), "--check-convergence", "--no-recording"],
        "compare": ["compare", str(recipe)],
    }
    for what, args in commands.items():
        res = subprocess.run([sys.executable, "-m", "trep_pin", *args, "--out", str(tmp_path / what)],
                             capture_output=True, text=True, env=env, check=False)  # fmt: skip
        assert res.returncode == 0, res.stderr
        warned = warning_lines(res.stderr)
        assert len(warned) == len(set(warned)), res.stderr
        partial = [line for line in warned if "suppression can only be partial" in line]
        who = {line.split("warning: ")[1].split(":")[0] for line in partial}
        assert who == ({"pinv_sc"} if what == "run" else {"pinv_sc", "exact", "qp"}), res.stderr
        assert len(partial) == len(who)


def test_two_recipes_warnings_from_one_line_are_both_shown(tmp_path):
    """Two recipes whose step is too coarse for their stiff bases: each recipe's warning
    (another message from the same line of code) is shown, on one line."""
    recipes = [
        short_recipe(tmp_path, f"stiff{i}", 0.1, robot__base__stiffness=k,
                     simulation__substeps=2, output__recording=False)
        for i, k in enumerate((1e6, 1e7))
    ]  # fmt: skip
    env = {**os.environ, "TREP_PIN_CACHE": str(tmp_path / "cache")}
    res = subprocess.run(
        [sys.executable, "-m", "trep_pin", "run", *map(str, recipes), "--out", str(tmp_path)],
        capture_output=True, text=True, env=env, check=False,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    coarse = [line for line in warning_lines(res.stderr) if "base spring's mode" in line]
    assert len(coarse) == 2 and "5 sub-steps resolve it" in coarse[0], res.stderr
    assert "16 sub-steps resolve it" in coarse[1], res.stderr


def test_check_reads_a_resolver_file_without_running_it_and_says_so(tmp_path, capsys):
    (tmp_path / "mine.py").write_text(
        "raise SystemExit('check must not run this file')\n"
        "from trep_pin import Resolver\n"
        "class Mine(Resolver):\n"
        "    def __init__(self, beta=1.0):\n"
        "        self.beta = beta\n"
    )
    recipe = short_recipe(
        tmp_path, "mine", resolver={"name": "mine.py:Mine", "params": {"beta": 2}}
    )
    assert main(["check", str(recipe)]) == 0
    out = capsys.readouterr().out
    assert f"mine.py:Mine ({tmp_path / 'mine.py'} read without running it)" in out
    assert main(["run", str(recipe), "--out", str(tmp_path / "out")]) == 2  # run imports it
    assert "it called sys.exit('check must not run this file')" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("bases", "refused"),
    [("Resolver", "params"), ("", "base"), ("object", "base"), ("Mine", None)],
)
def test_check_refuses_parameters_a_resolver_without_init_does_not_take(
    tmp_path, capsys, bases, refused
):
    """A Resolver subclass with no __init__ of its own takes no parameters: check said
    'ok' for params run refuses; a class with no base is no Resolver at all, which run
    refuses too. A base the file's reading cannot see into is left to run."""
    (tmp_path / "noinit.py").write_text(
        "from trep_pin import Resolver\n"
        f"class NoInit({bases}):\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        raise NotImplementedError\n"
    )
    recipe = short_recipe(
        tmp_path, "noinit", resolver={"name": "noinit.py:NoInit", "params": {"beta": 2}}
    )
    assert main(["check", str(recipe)]) == (2 if refused else 0)
    err = capsys.readouterr().err
    if refused == "params":
        assert "resolver.params: resolver 'noinit.py:NoInit' has no parameter 'beta'" in err
    if refused == "base":
        assert "resolver.name: resolver 'noinit.py:NoInit': class 'NoInit' of" in err
        assert "has no base class; expected a subclass of trep_pin.Resolver" in err
        assert main(["run", str(recipe), "--out", str(tmp_path / "out")]) == 2  # as run says
        assert "is not a subclass of trep_pin.Resolver" in capsys.readouterr().err
    without = short_recipe(tmp_path, "plain", resolver={"name": "noinit.py:NoInit"})
    assert main(["check", str(without)]) == (2 if refused == "base" else 0)


def test_help_says_that_a_recipe_naming_a_python_file_runs_it(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "A recipe whose resolver is a Python file (file.py:Class) or a module runs that" in text
    assert "check and singularities read the file without running it" in text


def test_version(capsys):
    import trep_pin

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out == f"trep-pin {trep_pin.__version__}\n"


def test_resolvers_lists_name_parameters_and_a_plain_first_sentence(monkeypatch, capsys):
    from trep_pin.resolvers import Resolution, Resolver, pinv_apply, register_resolver, registry

    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))  # a registration of here

    @register_resolver("listed")
    class Listed(Resolver):
        r"""A :class:`~trep_pin.resolvers.Resolver` of ``scale`` times :math:`\dot q = J^+ v_{ref}`,
        see :func:`pinv_apply`. Not this sentence.

        Args:
            scale: Factor.
        """

        def __init__(self, scale: float = 0.5, mode: str = "plain"):
            self.scale, self.mode = scale, mode

        def solve(self, kin, v_ref, ref):
            return Resolution(self.scale * pinv_apply(kin.J, v_ref))

    assert main(["resolvers"]) == 0
    lines = capsys.readouterr().out.splitlines()
    names = [line.split("(")[0] for line in lines]
    assert names == ["dls", "exact", "exact_dls", "listed", "pinv", "pinv_sc", "qp", "rns", "wpinv"]
    lines = {name: line for name, line in zip(names, lines)}
    assert lines["listed"] == (
        "listed(scale=0.5, mode='plain'): A Resolver of scale times q̇ = J^+ v_ref, see pinv_apply."
    )
    assert lines["pinv_sc"] == (
        "pinv_sc(mode='damped', b_b=None, lam=None, lam_rel=0.2, form='auto', posture_gain=1.0, "
        "rest=None): "
        "Pseudoinverse tracking plus "
        "singularity-consistent vibration suppression, eq. (22)."
    )
    assert lines["exact"].startswith("exact(): q̇ = J_vs^-1 [v_ref; G_b Δξ], eq. (9); the projector")
    assert lines["exact"].endswith("when J_vs is not square.")
    assert lines["qp"].startswith(
        "qp(w_track=1.0, w_vs=None, epsilon=None, lam_rel=0.2, epsilon_rel=1e-05, "
        "suppression='added', tracking='soft', "
    )
    for line in lines.values():  # no reST left
        assert "`" not in line and ":math:" not in line and "\\" not in line and "{" not in line


def test_math_and_rst_as_plain_text():
    from trep_pin.cli.resolvers import first_sentence, math_text, plain_text

    assert math_text(r"\dot{q}_{res} = \frac{1}{2}\lambda_{i+1} H_{bm}\ddot\xi") == (
        "q̇_res = 1/2 λ_(i+1) H_bm ξ̈"
    )
    assert math_text(r"\|\Delta\xi\| \le \mathrm{tol}") == "‖Δξ‖ ≤ tol"
    assert plain_text(":meth:`Resolver.setup`, :func:`the loop <trep_pin.run.simulate>`, *so*") == (
        "Resolver.setup, the loop, so"
    )
    assert first_sentence("One, eq. (9). Two.\n\nThree.") == "One, eq. (9)."
    assert first_sentence(None) == ""


def test_run_builds_each_experiment_once(tmp_path, monkeypatch, capsys):
    """Validating a recipe builds it; that experiment is the one run, its resolver set up once."""
    import trep_pin.job
    from trep_pin.recipe import build_experiment
    from trep_pin.resolvers import Resolver

    built, setups = [], []

    def counted_build(recipe, *args, **kwargs):
        built.append(recipe.name)
        return build_experiment(recipe, *args, **kwargs)

    setup = Resolver.setup

    def counted_setup(self, *args):
        setups.append(type(self).__name__)
        return setup(self, *args)

    monkeypatch.setattr(trep_pin.job, "build_experiment", counted_build)  # checks and runs
    monkeypatch.setattr(Resolver, "setup", counted_setup)
    paths = [
        short_recipe(tmp_path, name, duration=0.05, resolver={"name": "pinv"}) for name in "ab"
    ]
    out = tmp_path / "runs"
    assert main(["run", *map(str, paths), "--out", str(out), "--no-recording"]) == 0
    assert built == ["a", "b"]
    assert setups == ["Pinv", "Pinv"]
    assert json.loads((out / "b" / "summary.json").read_text())["status"] == "completed"


IMPORTED = """
import contextlib, io, sys
from trep_pin.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    try:
        main({argv!r})
    except SystemExit:
        pass
print(" ".join(m for m in ("numpy", "pinocchio", "rerun", "matplotlib", "yourdfpy")
               if m in sys.modules))
"""


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--help"], ""),  # the parsers of every command, none of the heavy libraries
        # no figure, no mesh; Rerun in the process forked to write the recording
        (["run", "{recipe}", "--out", "{out}"], "numpy pinocchio"),
        (["run", "{recipe}", "--out", "{out}", "--no-recording"], "numpy pinocchio"),
    ],
)
def test_a_command_imports_only_the_libraries_it_uses(tmp_path, argv, expected):
    recipe = tmp_path / "short.yaml"
    data = yaml.safe_load((ROOT / "recipes" / "trep_r_pinv_sc.yaml").read_text())
    data["robot"]["urdf"] = str(ROOT / "robots" / "trep_r.urdf")
    data["simulation"]["duration"] = 0.05
    recipe.write_text(yaml.safe_dump(data))
    argv = [a.format(recipe=recipe, out=tmp_path / "run") for a in argv]
    code = IMPORTED.format(argv=argv)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[-2] == expected
    if "--out" in argv and "--no-recording" not in argv:  # the recording is there all the same
        assert (tmp_path / "run" / data["name"] / "recording.rrd").stat().st_size > 0


@pytest.mark.parametrize("command", ["run", "compare", "sweep", "singularities", "report"])
def test_an_out_folder_utf8_cannot_write_is_refused_before_any_run(tmp_path, capsys, command):
    """A byte that is not UTF-8 in --out (as the shell passes $'cmp\\xff'): compare and
    report once ran every run, then failed naming the recording or report, nothing kept."""
    recipe = [] if command == "report" else [str(short_recipe(tmp_path, "short"))]
    with pytest.raises(SystemExit) as info:
        main([command, *recipe, "--out", str(tmp_path / "cmp\udcff")])
    assert info.value.code == 2
    assert "argument --out: expected a folder name in UTF-8" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["run", "compare", "sweep", "singularities", "report"])
def test_an_empty_out_folder_is_refused(tmp_path, capsys, command):
    """``--out ''`` would write into the current folder without a word."""
    recipe = [] if command == "report" else [str(short_recipe(tmp_path, "short"))]
    with pytest.raises(SystemExit) as info:
        main([command, *recipe, "--out", " "])
    assert info.value.code == 2
    assert "argument --out: expected a folder, got ' '" in capsys.readouterr().err
