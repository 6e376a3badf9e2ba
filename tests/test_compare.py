"""``trep-pin compare``: several runs in one folder, figure, table and recording."""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import math
import re
import subprocess
from collections import defaultdict
from pathlib import Path

import pytest
import rerun as rr
import yaml
from conftest import rerun_cli

from trep_pin.cli.compare import add_subcommand
from trep_pin.compare import (
    FILES,
    MARKER,
    ResolverSpec,
    compare,
    compare_folder,
    comparison_table,
    default_out_dir,
    parse_resolvers,
    run_labels,
    with_resolver,
)
from trep_pin.compare.comparison import run_each
from trep_pin.exceptions import TrepPinError
from trep_pin.figures import plot_run
from trep_pin.metrics import summarize
from trep_pin.outputs import summary_table
from trep_pin.recipe import Recipe, build_experiment, load_recipe
from trep_pin.run import simulate
from trep_pin.validity import assess

ROOT = Path(__file__).resolve().parents[1]
RECIPES = ROOT / "recipes"
URDF = ROOT / "robots" / "trep_r.urdf"
DURATION = 0.5  # [s]
STEPS = round(DURATION / 1e-3) + 1  # rows of a completed run, the final state included


def _short(name: str, **overrides) -> Recipe:
    return load_recipe(RECIPES / f"{name}.yaml").with_overrides(
        {"simulation.duration": DURATION, **overrides}
    )


def _recipe_file(folder: Path, name: str) -> Path:
    """A short copy of a shipped recipe, with the URDF by absolute path."""
    recipe = _short(name, **{"robot.urdf": str(URDF)})
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(recipe.raw, sort_keys=False))
    return path


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="trep-pin")
    add_subcommand(parser.add_subparsers(dest="command", required=True))
    return parser


def _summary(recipe: Recipe) -> dict:
    """What ``trep-pin run`` writes to ``summary.json``, from an independent run."""
    exp = build_experiment(recipe)
    tr = simulate(exp)
    return {
        "recipe": recipe.name,
        "resolver": repr(exp.resolver),
        "status": tr.status,
        "warnings": [w.to_dict() for w in assess(tr, exp.validity)],
        "completed": tr.completed,
        "diverged": tr.diverged,
        "interrupted": tr.interrupted,
        "reason": tr.reason or "completed",
        **summarize(tr).as_dict(),
    }


def _cell(value) -> str:
    if isinstance(value, list):  # the warnings: their codes
        return ";".join(w["code"] for w in value)
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    if isinstance(value, bool):
        return str(value).lower()
    return repr(value) if isinstance(value, float) else str(value)


def _csv_rows(folder: Path) -> list[dict]:
    with (folder / "comparison.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def _check_rows_match(folder: Path, rows: list[dict], recipes: list[Recipe]) -> None:
    expected = [_summary(r) for r in recipes]
    table = _csv_rows(folder)
    assert [row["run"] for row in table] == [row["run"] for row in rows]
    for got, want in zip(table, expected):
        assert set(want) <= set(got)
        for key, value in want.items():  # the status and every metric of summarize()
            assert got[key] == _cell(value), key
    markdown = (folder / "comparison.md").read_text()
    lines = summary_table(expected).split("\n")[2:]
    for row, line in zip(rows, lines):
        shown = line if row["run"] == row["recipe"] else f"| {row['run']} {line}"
        assert shown in markdown


def _read_back(path: Path) -> tuple[dict[str, int], dict[str, list]]:
    """Rows on the time line per entity, and the series names per static entity."""
    rows: dict[str, int] = defaultdict(int)
    names: dict[str, list] = {}
    for chunk in rr.chunk.RrdReader(path).store().stream().to_chunks():
        entity = str(chunk.entity_path)
        if chunk.is_static:
            batch = chunk.to_record_batch()
            if "SeriesLines:names" in batch.schema.names:
                names[entity] = batch.column("SeriesLines:names").to_pylist()[0]
        else:
            assert chunk.timeline_names == ["time"], entity
            rows[entity] += chunk.num_rows
    return dict(rows), names


def _plotted(steps: int) -> int:
    """Rows of a comparison's series of ``steps`` steps of 1 ms: at 500 Hz, and the last."""
    return len(range(0, steps, 2)) + (steps % 2 == 0)


def _check_recording(path: Path, labels: list[str], keys: list[str], steps: list[int]) -> None:
    res = subprocess.run(
        [rerun_cli(), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0, res.stdout + res.stderr
    rows, names = _read_back(path)
    deflection = sorted(e for e in rows if e.endswith("/plots/base_deflection"))
    assert deflection == sorted(f"/runs/{k}/plots/base_deflection" for k in keys)
    for label, key, n in zip(labels, keys, steps):
        assert rows[f"/runs/{key}/plots/base_deflection"] == _plotted(n)
        assert names[f"/runs/{key}/plots/base_deflection"] == [label]
    # the robots move: their visuals, drawn once for all, have one pose per use and row
    assert any(e.startswith("/meshes/") for e in rows)
    reader = rr.chunk.RrdReader(path)
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1


# ------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def two_recipes(tmp_path_factory):
    recipes = [_short("trep_r_pinv"), _short("trep_r_pinv_sc")]
    out = tmp_path_factory.mktemp("compare") / "two"
    return recipes, compare(recipes, out)


@pytest.fixture(scope="module")
def two_resolvers(tmp_path_factory):
    folder = tmp_path_factory.mktemp("resolvers")
    recipe = _recipe_file(folder, "trep_r_pinv_sc")
    args = _parser().parse_args(
        ["compare", str(recipe), "--resolvers", "pinv,pinv_sc", "--out", str(folder / "out")]
    )
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        status = args.func(args)
    return load_recipe(recipe), folder / "out", status, stdout.getvalue()


# --------------------------------------------------------------------- tests
def test_two_recipes(two_recipes):
    recipes, res = two_recipes
    assert sorted(p.name for p in res.out_dir.iterdir()) == sorted([MARKER, *FILES])
    assert [row["run"] for row in res.rows] == ["trep_r_pinv", "trep_r_pinv_sc"]
    _check_rows_match(res.out_dir, res.rows, recipes)
    _check_recording(
        res.out_dir / "comparison.rrd", ["trep_r_pinv", "trep_r_pinv_sc"],
        ["trep_r_pinv", "trep_r_pinv_sc"], [STEPS, STEPS],
    )  # fmt: skip


def test_one_recipe_with_two_resolvers_through_argparse(two_resolvers):
    recipe, out, status, stdout = two_resolvers
    assert status == 0
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, *FILES])
    rows = _csv_rows(out)
    labels = ["pinv", "pinv_sc(mode=damped, lam=3e-05)"]
    assert [row["run"] for row in rows] == labels
    assert [row["recipe"] for row in rows] == ["trep_r_pinv_sc"] * 2
    assert rows[0]["resolver"] == "Pinv()" and rows[1]["resolver"].startswith(
        "PinvSC(mode='damped'"
    )
    variants = [with_resolver(recipe, ResolverSpec("pinv")), recipe]
    _check_rows_match(out, [{"run": label, "recipe": "x"} for label in labels], variants)
    assert "| pinv | trep_r_pinv_sc | Pinv | completed |" in stdout
    _check_recording(out / "comparison.rrd", labels, ["pinv", "pinv_sc_mode_damped_lam_3e-05"],
                     [STEPS, STEPS])  # fmt: skip
    # the viewer's tab: the narrow table (it fits the panel), each run's status below it
    text = next(
        c.to_record_batch().column("TextDocument:text").to_pylist()[0][0]
        for c in rr.chunk.RrdReader(out / "comparison.rrd").store().stream().to_chunks()
        if str(c.entity_path) == "/docs/comparison"
    )
    table = [line for line in text.splitlines() if line.startswith("|")]
    assert (
        table[0] == "| run | max \\|Δξ\\| [mm] | rms Δξ, last 2 s [mm] | max e [mm] | rms e [mm] |"
    )
    assert [line.split(" | ")[0] for line in table[2:]] == [f"| {label}" for label in labels]
    assert max(len(line) for line in table) < 90
    assert f"- **{labels[1]}**: completed" in text and "- colours: **pinv** white" in text


def test_duplicate_names_get_distinct_labels(tmp_path):
    pinv, pinv_sc = _short("trep_r_pinv"), _short("trep_r_pinv_sc")
    assert run_labels([pinv, pinv]) == ["trep_r_pinv", "trep_r_pinv (2)"]
    assert run_labels([pinv, pinv_sc, pinv]) == [
        "trep_r_pinv",
        "trep_r_pinv_sc",
        "trep_r_pinv (2)",
    ]
    # one recipe with several resolvers: the resolvers tell the runs apart
    variants = [with_resolver(pinv_sc, ResolverSpec(n)) for n in ("pinv", "qp", "pinv")]
    assert run_labels(variants) == ["pinv", "qp", "pinv (2)"]
    # same name, different recipes and resolvers: the resolver is added where names clash
    other = pinv_sc.with_overrides({"name": "trep_r_pinv", "gains.K": 5.0})
    assert run_labels([pinv, other, pinv_sc]) == [
        "trep_r_pinv · pinv",
        "trep_r_pinv · pinv_sc(mode=damped, lam=3e-05)",
        "trep_r_pinv_sc",
    ]
    assert default_out_dir([pinv, pinv]) == Path("runs/compare-trep_r_pinv")
    assert default_out_dir([pinv, pinv_sc]) == Path("runs/compare")


def test_diverged_run_is_kept_and_marked(tmp_path):
    # the same recipe twice (distinct labels), the second with a tight deflection limit
    recipes = [
        _short("trep_r_pinv_sc"),
        _short("trep_r_pinv_sc", **{"simulation.limits": {"max_deflection": 2e-4}}),
    ]
    res = compare(recipes, tmp_path / "out")
    ok, bad = res.rows
    assert [ok["run"], bad["run"]] == ["trep_r_pinv_sc", "trep_r_pinv_sc (2)"]
    assert ok["completed"] and not ok["diverged"]
    assert bad["diverged"] and not bad["completed"] and not res.interrupted
    assert bad["reason"].startswith("base deflection") and bad["t_end"] < DURATION
    table = _csv_rows(res.out_dir)
    assert [r["diverged"] for r in table] == ["false", "true"]
    assert table[1]["reason"] == bad["reason"]
    markdown = (res.out_dir / "comparison.md").read_text()
    assert f"- **trep_r_pinv_sc (2)**: {bad['reason']}" in markdown
    assert "| trep_r_pinv_sc (2) | trep_r_pinv_sc | PinvSC damped | diverged |" in markdown
    rows, names = _read_back(res.out_dir / "comparison.rrd")
    assert rows["/runs/trep_r_pinv_sc/plots/base_deflection"] == _plotted(STEPS)
    assert rows["/runs/trep_r_pinv_sc_2/plots/base_deflection"] == _plotted(bad["steps"])
    # the viewer says which run diverged and when, where it shows its series
    stopped = f"trep_r_pinv_sc (2) (diverged at {bad['t_end']:.3g} s)"
    assert names["/runs/trep_r_pinv_sc_2/plots/base_deflection"] == [stopped]
    assert names["/runs/trep_r_pinv_sc/plots/base_deflection"] == ["trep_r_pinv_sc"]
    assert bad["steps"] < STEPS
    assert (res.out_dir / "compare.png").stat().st_size > 0
    assert "\nConvergence not checked (`--check-convergence`).\n" in markdown


def test_the_comparison_says_each_runs_convergence_when_checked(tmp_path):
    """With the check, comparison.md's list of runs says how each came out, and no line
    says the check was not made."""
    res = compare([_short("trep_r_pinv_sc", **{"simulation.duration": 0.1})], tmp_path / "out",
                  check_convergence=True)  # fmt: skip
    (row,) = res.rows
    assert row["convergence"]["converged"] is True
    markdown = (res.out_dir / "comparison.md").read_text()
    assert "resolver `PinvSC(mode='damped', lam=3e-05)`; converged\n" in markdown
    assert "Convergence not checked" not in markdown


def test_unknown_resolver_fails_before_any_run(tmp_path):
    recipe = _recipe_file(tmp_path, "trep_r_pinv")
    out = tmp_path / "out"
    args = _parser().parse_args(
        ["compare", str(recipe), "--resolvers", "pinv,nope", "--out", str(out)]
    )
    with pytest.raises(
        TrepPinError, match=r"^--resolvers: unknown resolver 'nope'; expected one of \[.*'pinv_sc'"
    ):
        args.func(args)
    assert not out.exists()


def test_resolver_specs():
    specs = parse_resolvers("pinv,pinv_sc:mode=constant;b_b=-5e3,qp:w_track=2;tracking=hard")
    assert specs == [
        ResolverSpec("pinv"),
        ResolverSpec("pinv_sc", {"mode": "constant", "b_b": -5000.0}),
        ResolverSpec("qp", {"w_track": 2, "tracking": "hard"}),
    ]
    constant = _short("trep_r_pinv_sc_constant")  # b_b = -5000 in gains, mode in params
    assert with_resolver(constant, ResolverSpec("pinv_sc")) is constant
    exp = build_experiment(with_resolver(constant, ResolverSpec("pinv")))
    assert repr(exp.resolver) == "Pinv()"  # the recipe's parameters and b_b dropped
    exp = build_experiment(with_resolver(constant, specs[1]))
    assert "mode='constant'" in repr(exp.resolver) and "b_b=-5000.0" in repr(exp.resolver)
    for bad, message in (
        ("pinv,", "empty entry"),
        ("pinv_sc:mode", "parameter 'mode' has no value; expected NAME or NAME:KEY=VALUE"),
        ("pinv_sc:=3", "parameter '=3'"),
        ("mode=damped", "expected NAME or NAME:KEY=VALUE"),
        ("pinv_sc:lam=1e-5;lam=2e-5", "parameter lam given twice; keep one"),  # was: the last
    ):
        with pytest.raises(TrepPinError, match=message):
            parse_resolvers(bad)


def test_output_folder(tmp_path):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(TrepPinError, match="was not written by trep-pin compare"):
        compare([_short("trep_r_pinv")], foreign)
    assert (foreign / "notes.txt").read_text() == "mine"
    new = tmp_path / "new"
    with compare_folder(new) as folder:
        folder.path("compare.png").write_text("")
        assert not new.exists()  # nothing in place until the folder is complete
        assert folder.commit() is False
    assert sorted(p.name for p in new.iterdir()) == [MARKER, "compare.png"]
    with compare_folder(new) as folder:  # replaced whole: the earlier figure goes
        assert folder.commit() is True
    assert [p.name for p in new.iterdir()] == [MARKER]
    (new / "notes.txt").write_text("mine")  # what compare did not write: refused, kept
    with pytest.raises(TrepPinError, match=r"holds what trep-pin compare did not write \(notes"):
        compare_folder(new).__enter__()
    assert (new / "notes.txt").read_text() == "mine"


def test_table_has_a_run_column_only_when_needed():
    row = dict(recipe="a", resolver="Pinv()", status="completed", warnings=[], completed=True,
               interrupted=False, t_end=1.0,
               max_abs_xi=1e-3, rms_xi_last_2s=1e-4, max_e_track=1e-3, rms_e_track=1e-4,
               det_Jvs_sign_changes=0, max_abs_dq_cmd=1.0)  # fmt: skip
    assert comparison_table([dict(row, run="a")]) == summary_table([row])
    table = comparison_table([dict(row, run="pinv")])
    assert table.startswith("| run | recipe |") and "\n| pinv | a | Pinv |" in table


def test_plot_run(tmp_path):
    recipe = _short("trep_r_pinv_sc", **{"simulation.duration": 0.2})
    exp = build_experiment(recipe)
    plot_run(tmp_path / "run.png", recipe.name, simulate(exp), exp)
    assert (tmp_path / "run.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_ctrl_c_stops_after_the_interrupted_run(tmp_path):
    pressed = []

    def progress(label, step, steps):  # Ctrl-C once, during the second run
        if label == "trep_r_pinv_sc" and step >= 100 and not pressed:
            pressed.append(step)
            raise KeyboardInterrupt

    recipes = [_short("trep_r_pinv"), _short("trep_r_pinv_sc"), _short("trep_r_qp")]
    res = compare(recipes, tmp_path / "out", progress)
    assert res.interrupted
    assert [row["run"] for row in res.rows] == ["trep_r_pinv", "trep_r_pinv_sc"]
    assert res.rows[1]["reason"].startswith("interrupted by the user")
    assert [row["run"] for row in _csv_rows(res.out_dir)] == ["trep_r_pinv", "trep_r_pinv_sc"]
    assert all((res.out_dir / name).is_file() for name in FILES)


MINE = """\
from trep_pin import Resolution, Resolver
from trep_pin.resolvers import pinv_apply


class Buggy(Resolver):
    def solve(self, kin, v_ref, ref):
        if ref.t >= 0.04:
            raise ValueError("bug in my resolver")
        return Resolution(pinv_apply(kin.J, v_ref))


class NoCommand(Resolver):
    def solve(self, kin, v_ref, ref):
        if ref.t >= 0.04:
            return None
        return Resolution(pinv_apply(kin.J, v_ref))
"""


def _failing_compare(tmp_path, resolver: str):
    """``trep-pin compare`` of pinv, ``resolver`` (of MINE) and pinv_sc: its folder and
    ``main``'s arguments."""
    from trep_pin.cli import main

    (tmp_path / "mine.py").write_text(MINE)
    recipe = _recipe_file(tmp_path, "trep_r_pinv")
    out = tmp_path / "out"
    specs = f"pinv,{tmp_path / 'mine.py'}:{resolver},pinv_sc"
    return out, main, ["compare", str(recipe), "--resolvers", specs, "--out", str(out)]


def _check_failed_run_kept(out: Path, label: str, reason: str) -> None:
    """The comparison written whole, the failed run in it with its 40 rows and its reason,
    the run after it run to its end."""
    assert all((out / name).is_file() for name in FILES)
    rows = _csv_rows(out)
    assert [row["run"] for row in rows] == ["pinv", label, "pinv_sc"]
    assert [row["status"] for row in rows] == ["completed", "failed", "completed"]
    assert rows[1]["failed"] == "true" and rows[1]["reason"] == reason
    assert rows[1]["steps"] == "40" and rows[2]["steps"] == str(STEPS)
    markdown = (out / "comparison.md").read_text()
    assert f"- **{label}**: {reason}" in markdown
    assert f"| {label} | trep_r_pinv | {label} | failed |" in markdown
    recorded, _ = _read_back(out / "comparison.rrd")
    assert recorded[f"/runs/{label}/plots/base_deflection"] == _plotted(40)


def test_a_run_whose_resolver_raises_is_kept_failed_and_its_error_raised(tmp_path, capsys):
    out, main, argv = _failing_compare(tmp_path, "Buggy")
    with pytest.raises(ValueError) as info:
        main(argv)  # the traceback is the user's, as trep-pin run shows it: exit status 1
    assert str(info.value) == "bug in my resolver"
    note = f"trep-pin: the comparison, with what the run recorded, is in {out}/"
    assert info.value.__notes__ == [note]
    reason = "ValueError at t = 0.040 s: bug in my resolver"
    _check_failed_run_kept(out, "Buggy", reason)
    printed = capsys.readouterr().out
    assert f"  Buggy: FAILED - {reason}\n" in printed and "3 run(s)" in printed


def test_a_run_whose_resolver_returns_no_command_is_kept_failed(tmp_path, capsys):
    out, main, argv = _failing_compare(tmp_path, "NoCommand")
    assert main(argv) == 1  # a run failed, what it recorded written: not "bad input" (2)
    message = (
        "resolver NoCommand.solve() returned NoneType; expected a trep_pin.Resolution "
        "(dq, diagnostics)"
    )
    err = capsys.readouterr().err
    assert f"trep-pin: error: {message}\n" in err
    assert f"trep-pin: the comparison, with what the run recorded, is in {out}/" in err
    _check_failed_run_kept(out, "NoCommand", f"ResolverError at t = 0.040 s: {message}")


def test_compare_hands_back_the_errors_of_the_failed_runs(tmp_path):
    (tmp_path / "mine.py").write_text(MINE)
    plain = _short("trep_r_pinv")
    spec = parse_resolvers(f"{tmp_path / 'mine.py'}:Buggy")[0]
    res = compare([plain, with_resolver(plain, spec)], tmp_path / "out")
    assert len(res.errors) == 1 and isinstance(res.errors[0], ValueError)
    assert res.errors[0].trajectory.count == 40 and not res.interrupted
    assert [row["status"] for row in res.rows] == ["completed", "failed"]
    assert compare([plain], tmp_path / "clean").errors == ()
    buggy = with_resolver(plain, spec)
    runs = run_each([buggy, plain], [build_experiment(buggy), build_experiment(plain)], "ab")
    assert isinstance(runs[0].error, ValueError) and runs[0].summary["status"] == "failed"
    assert runs[0].error.trajectory is runs[0].trajectory
    assert runs[1].error is None and runs[1].summary["status"] == "completed"


def test_recipe_compare_section_gives_the_resolvers(tmp_path):
    """Without --resolvers, a recipe's compare.resolvers runs it once per entry."""
    path = _recipe_file(tmp_path, "trep_r_pinv_sc")
    data = yaml.safe_load(path.read_text())
    data["compare"] = {"resolvers": ["pinv", "pinv_sc", {"name": "qp", "params": {"w_vs": 0.5}}]}
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / "out"
    args = _parser().parse_args(["compare", str(path), "--out", str(out)])
    with contextlib.redirect_stdout(io.StringIO()):
        assert args.func(args) == 0
    rows = _csv_rows(out)
    assert [row["resolver"].split("(")[0] for row in rows] == ["Pinv", "PinvSC", "QP"]
    assert "mode='damped'" in rows[1]["resolver"]  # the recipe's own, with its parameters
    assert "w_vs=0.5" in rows[2]["resolver"]
    # --resolvers wins over the section
    out2 = tmp_path / "out2"
    args = _parser().parse_args(["compare", str(path), "--resolvers", "pinv", "--out", str(out2)])
    with contextlib.redirect_stdout(io.StringIO()):
        assert args.func(args) == 0
    assert [row["resolver"] for row in _csv_rows(out2)] == ["Pinv()"]


@pytest.mark.parametrize(
    "entries,key,message",
    [
        ([], r"compare\.resolvers", r"at least one resolver"),
        (["pinv", "nope"], r"compare\.resolvers\[1\]", r"nope"),
        ([{"name": "qp", "weights": 1}], r"compare\.resolvers\[0\]", r"\{name: NAME, params"),
        ([{"name": "qp", "params": 3}], r"compare\.resolvers\[0\]\.params", r"a mapping"),
        ([3], r"compare\.resolvers\[0\]", r"a resolver name"),
    ],
)
def test_bad_compare_section_names_the_entry(tmp_path, entries, key, message):
    path = _recipe_file(tmp_path, "trep_r_pinv_sc")
    data = yaml.safe_load(path.read_text())
    data["compare"] = {"resolvers": entries}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(TrepPinError) as info:
        load_recipe(path)
    assert info.value.key and re.fullmatch(key, info.value.key), str(info.value)
    assert re.search(message, str(info.value))


def test_a_compared_resolver_refused_at_the_start_is_named_by_its_entry(tmp_path, capsys):
    """The start on an algorithmic singularity: the recipe's own resolver (an absolute lam)
    is fine there, its second compared one (lam_rel) is not. ``check`` refused nothing and
    ``compare`` named ``resolver.params``, the key of the resolver that was fine; both now
    name the entry, and --resolvers its entry, before any run."""
    from trep_pin.cli import main

    path = _recipe_file(tmp_path, "trep_r_pinv_sc")
    data = yaml.safe_load(path.read_text())
    data["initial"]["q_deg"] = [139, -139, 0]
    data["resolver"] = {"name": "pinv_sc", "params": {"mode": "damped", "lam": 3e-5}}
    data["compare"] = {"resolvers": ["pinv", {"name": "pinv_sc", "params": {"lam_rel": 0.2}}]}
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    said = "at the start: pinv_sc: the start is at an algorithmic singularity"
    for argv in (["check", str(path)], ["compare", str(path), "--out", str(out)]):
        assert main(argv) == 2
        assert f"{path}: compare.resolvers[1].params: {said}" in capsys.readouterr().err
    argv = ["compare", str(path), "--resolvers", "pinv,pinv_sc:lam_rel=0.3", "--out", str(out)]
    assert main(argv) == 2
    assert f"{path}: --resolvers 'pinv_sc': {said}" in capsys.readouterr().err
    assert not out.exists()
    data["compare"]["resolvers"][1]["params"] = {"lam": 1e-5}
    path.write_text(yaml.safe_dump(data))
    assert main(["check", str(path)]) == 0
    assert "2 resolvers to compare" in capsys.readouterr().out


def test_deflection_scale_option(tmp_path, monkeypatch):
    """--deflection-scale S reaches the recording; a factor below 1 is refused."""
    import trep_pin.recording

    path = _recipe_file(tmp_path, "trep_r_pinv")
    for bad in ("0.5", "nan", "x"):
        with pytest.raises(SystemExit), contextlib.redirect_stderr(io.StringIO()) as err:
            _parser().parse_args(["compare", str(path), "--deflection-scale", bad])
        assert "expected a finite factor >= 1" in err.getvalue()
    seen = []
    real = trep_pin.recording.write_comparison_recording

    def spy(*args, **kwargs):
        seen.append(kwargs.get("deflection_scale"))
        return real(*args, **kwargs)

    monkeypatch.setattr(trep_pin.recording, "write_comparison_recording", spy)
    out = tmp_path / "out"
    args = _parser().parse_args(
        ["compare", str(path), "--deflection-scale", "7", "--out", str(out)]
    )
    with contextlib.redirect_stdout(io.StringIO()):
        assert args.func(args) == 0
    assert seen == [7.0]
    assert (out / "comparison.rrd").is_file()


def test_table_says_mrad_for_rotational_bases():
    from trep_pin.mount import Mount, mount
    from trep_pin.task import Task

    row = dict(
        recipe="r", resolver="Pinv()", status="completed", warnings=[], completed=True, interrupted=False, t_end=1.0,
        max_abs_xi=0.002, rms_xi_last_2s=0.001, max_e_track=0.0, rms_e_track=0.0,
        det_Jvs_sign_changes=0, max_abs_dq_cmd=1.0,
    )  # fmt: skip
    heads = {
        unit: summary_table([{**row, "deflection_unit": unit}]).splitlines()[0]
        for unit in ("m", "rad", "m, rad")
    }
    assert "max \\|Δξ\\| [mm]" in heads["m"] and "rms Δξ last 2 s [mm]" in heads["m"]
    assert "max \\|Δξ\\| [mrad]" in heads["rad"]
    assert "max \\|Δξ\\| [mm, mrad]" in heads["m, rad"]
    assert "| 2 | 1 |" in summary_table([{**row, "deflection_unit": "rad"}])  # scaled by 1e3
    arm = ROOT / "robots" / "planar_4r.urdf"
    tilt = mount(arm, Mount(("x", "rz"), 100.0, mass=1.0, inertia=0.01), Task("tip"))
    assert tilt.deflection_unit == "m, rad"
    trep_r = build_experiment(load_recipe(RECIPES / "trep_r_pinv.yaml")).robot
    assert trep_r.deflection_unit == "m"


def test_a_comparisons_deflection_factor_fits_its_diverged_run_too(tmp_path):
    """The 3D view's one factor is the smallest of every run's: taken over the completed
    runs only, a diverged run's 50 mm swing was drawn x5, its stand torn from its foot."""
    import copy

    from trep_pin.recording import RecordedRun, write_comparison_recording
    from trep_pin.recording.framing import auto_deflection_scale, workspace_box
    from trep_pin.trajectory import Status

    exp = build_experiment(_short("trep_r_pinv_sc"))
    calm = simulate(exp)
    wild = copy.deepcopy(calm)
    wild.xi = calm.xi * 40.0  # a swing 40 times as large, as before a divergence
    wild.xi_eq = calm.xi_eq * 40.0
    wild.end(Status.DIVERGED, "base deflection beyond its limit")
    factors = [auto_deflection_scale(tr, workspace_box(tr, exp)) for tr in (calm, wild)]
    assert factors[1] < factors[0]
    runs = [RecordedRun("calm", "calm", calm, exp), RecordedRun("wild", "wild", wild, exp)]
    write_comparison_recording(tmp_path / "c.rrd", runs, "table")
    texts = [
        str(v)
        for chunk in rr.chunk.RrdReader(tmp_path / "c.rrd").store().stream().to_chunks()
        if str(chunk.entity_path) == "/docs/comparison"
        for v in chunk.to_record_batch().column("TextDocument:text").to_pylist()
    ]
    scale = factors[1]
    shown = "drawn to scale (×1)" if scale == 1.0 else f"drawn **×{scale:g}**"
    assert any(shown in t for t in texts), texts


def test_a_resolvers_value_the_recipe_refuses_is_the_option_s_error(tmp_path, capsys):
    """compare RECIPE --resolvers 'qp:w_vs=.inf' said 'RECIPE: resolver.params.w_vs:
    expected a finite number', blaming a file that has no such key; nothing is run."""
    from conftest import ROOT

    from trep_pin.cli import main

    recipe = ROOT / "recipes" / "trep_r_pinv.yaml"
    out = tmp_path / "out"
    assert main(["compare", str(recipe), "--resolvers", "qp:w_vs=.inf", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "error: --resolvers 'qp': resolver.params.w_vs: expected a finite number" in err
    assert f"(with {recipe})" in err and not out.exists()


def test_comparison_csv_has_every_runs_columns_in_place(tmp_path):
    """Recipes with metrics of their own: the header was the first run's keys, so a later
    run's extra metric shifted its cells under the wrong names; the error record (a
    traceback) stays in the run's summary."""
    from trep_pin.compare.writers import write_csv

    rows = [
        {"run": "a", "status": "completed", "warnings": [], "max_x": 1.5, "error": None},
        {"run": "b", "status": "failed", "warnings": [], "rms_y": 2.5, "max_x": 3.5,
         "error": {"type": "ValueError", "traceback": "Traceback ...\n"}},
    ]  # fmt: skip
    path = tmp_path / "comparison.csv"
    write_csv(path, rows)
    table = list(csv.DictReader(path.open()))
    assert [r["max_x"] for r in table] == ["1.5", "3.5"]
    assert [r["rms_y"] for r in table] == ["", "2.5"]
    assert "error" not in table[0]


def test_an_error_in_drawing_the_comparison_keeps_its_table(tmp_path, monkeypatch):
    """The figure's own error (the log axis of a run with no deflection raised so) lost the
    whole comparison, its runs made; the table, the CSV and the recording are now written,
    then the error is raised."""
    import trep_pin.figures

    def broken(*args, **kwargs):
        raise ValueError("math domain error")

    monkeypatch.setattr(trep_pin.figures, "plot_runs", broken)
    runs = [_short("trep_r_pinv"), _short("trep_r_pinv_sc")]
    with pytest.raises(ValueError, match="math domain error") as info:
        compare(runs, tmp_path / "out")
    assert any("table and CSV are in" in n for n in info.value.__notes__)
    out = tmp_path / "out"
    assert {p.name for p in out.iterdir()} >= {"comparison.md", "comparison.csv", "comparison.rrd"}
    assert not (out / "compare.png").exists()
    assert len(list(csv.DictReader((out / "comparison.csv").open()))) == 2
