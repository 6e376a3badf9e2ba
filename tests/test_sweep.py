"""Parameter sweeps: expansion, checks before any run, backends, resume, outputs.

Also the sweepable quantities the recipe gained for them: link masses, index
overrides and sensor noise.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from trep_pin import RecipeError, TrepPinError, build_experiment, load_recipe, simulate
from trep_pin.metrics import summarize
from trep_pin.recipe.sweep_section import excluded_warnings
from trep_pin.sweep import (
    SweepStore,
    add_subcommand,
    expand,
    plan_sweep,
    plot_sweep,
    point_id,
    run_point,
    run_sweep,
)
from trep_pin.sweep.store import clean_rows, lowest_row, status_counts, warned_text
from trep_pin.validity import assess

ROOT = Path(__file__).resolve().parents[1]
GAINS = ROOT / "recipes" / "sweeps" / "trep_r_gains.yaml"
CONSTANT = ROOT / "recipes" / "trep_r_pinv_sc_constant.yaml"


def recipe_file(tmp_path: Path, sweep: dict | None, base: Path = GAINS, name="s", **changes):
    """``base`` with an absolute URDF path, a 0.2 s run, ``sweep`` and dotted ``changes``."""
    data = yaml.safe_load(base.read_text())
    data["name"] = name
    data["robot"]["urdf"] = str(ROOT / "robots" / "trep_r.urdf")
    data["simulation"]["duration"] = 0.2
    data.pop("sweep", None)
    if sweep is not None:
        data["sweep"] = sweep
    for dotted, value in changes.items():
        node = data
        *parents, last = dotted.split("__")
        for p in parents:
            node = node.setdefault(p, {})
        if value is None:
            node.pop(last, None)
        else:
            node[last] = value
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def own_resolver(tmp_path: Path, name: str, body: str, imports: str = "") -> dict:
    """A recipe's ``resolver`` naming ``name.py:Name``, written in tmp_path: a Resolver
    with ``body`` (its methods, indented), whose ``solve`` ends in the pseudoinverse."""
    (tmp_path / f"{name}.py").write_text(
        f"{imports}\nfrom trep_pin import Resolver, Resolution\n"
        "from trep_pin.exceptions import ResolverError\n"
        "from trep_pin.resolvers import pinv_apply\n"
        f"class {name.title()}(Resolver):\n{body}"
        "        return Resolution(pinv_apply(kin.J, v_ref))\n"
    )
    return {"name": f"{name}.py:{name.title()}"}


SMALL = {"parameters": {"gains.g_b": {"values": [5.0, 10.0]}, "gains.b_b": {"values": [1e7, 1e8]}}}


class Inline:
    """A backend that runs points in this process and counts them."""

    slots = 1

    class Handle:
        def __init__(self, row):
            self.row = row

    def __init__(self, stop_after: int | None = None):
        self.calls: list[str] = []
        self.stop_after = stop_after

    def submit(self, task):
        if self.stop_after is not None and len(self.calls) >= self.stop_after:
            raise KeyboardInterrupt  # as if Ctrl-C came here
        self.calls.append(task.get("id", "batch"))
        return self.Handle(run_point(task))

    def wait(self, handles, timeout):
        return list(handles)

    def result(self, handle):
        return handle.row

    def cancel(self, handles, force=False):
        pass

    def close(self, abandon=False):
        pass


def lines(path: Path) -> list[dict]:
    return [json.loads(x) for x in path.read_text().splitlines() if x.strip()]


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="trep-pin")
    add_subcommand(p.add_subparsers(dest="command", required=True))
    return p


def lines_ok(path: Path) -> list[dict]:
    """The rows of a results.jsonl, skipping a line cut short."""
    out = []
    for x in path.read_text().splitlines():
        try:
            out.append(json.loads(x))
        except ValueError:
            pass
    return out


# ------------------------------------------------------------------ expansion
def test_shipped_sweep_recipe_has_over_200_points_with_negative_and_positive_b_b():
    plan = plan_sweep(load_recipe(GAINS))
    assert len(plan.points) >= 200
    assert plan.parameters == ("gains.g_b", "gains.b_b") and plan.metric == "rms_xi_last_2s"
    b_b = {p.overrides["gains.b_b"] for p in plan.points}
    assert min(b_b) < 0 < max(b_b)


def test_grid_expansion_counts_order_ranges_and_log_scale(tmp_path):
    sweep = {
        "parameters": {
            "gains.g_b": {"values": [0, 5, 10, 20]},
            "gains.b_b": {"range": [-20000, 0], "num": 15},
            "robot.base.stiffness": {"range": [100, 400], "num": 3, "scale": "log"},
        }
    }
    pts = expand(load_recipe(recipe_file(tmp_path, sweep, CONSTANT)))
    assert len(pts) == 4 * 15 * 3
    assert [p["gains.g_b"] for p in pts[:45]] == [0] * 45  # first parameter slowest
    b_b = sorted({p["gains.b_b"] for p in pts})
    np.testing.assert_allclose(b_b, np.linspace(-20000, 0, 15))
    k = sorted({p["robot.base.stiffness"] for p in pts})
    np.testing.assert_allclose(k, [100, 200, 400])  # geometric
    assert len({point_id(p) for p in pts}) == len(pts)


def test_random_expansion_is_reproducible_within_range_and_rounds_integer_keys(tmp_path):
    def draw(seed):
        sweep = {
            "mode": "random",
            "samples": 50,
            "seed": seed,
            "parameters": {
                "gains.g_b": {"range": [1, 100], "scale": "log"},
                "simulation.substeps": {"range": [2, 8]},
                "resolver.params.mode": {"values": ["constant", "proportional"]},
            },
        }
        return expand(load_recipe(recipe_file(tmp_path, sweep, name=f"r{seed}")))

    a, b, c = draw(0), draw(0), draw(1)
    assert a == b and a != c and len(a) == 50
    g = np.array([p["gains.g_b"] for p in a])
    assert np.all((g >= 1) & (g <= 100)) and np.median(g) < 30  # log-uniform: median ~10
    assert all(isinstance(p["simulation.substeps"], int) for p in a)
    assert {p["resolver.params.mode"] for p in a} == {"constant", "proportional"}


def test_overrides_of_keys_the_recipe_did_not_set_and_of_list_entries(tmp_path):
    # the damped recipe has no gains.b_b; the resolver takes b_b
    damped = recipe_file(tmp_path, None, ROOT / "recipes" / "trep_r_pinv_sc.yaml")
    r = load_recipe(damped).with_overrides(
        {"gains.b_b": -3000.0, "resolver.params.lam": 1e-4, "initial.q_deg.1": -54}
    )
    exp = build_experiment(r)
    assert exp.resolver.b_b == -3000.0 and exp.resolver.lam == 1e-4
    np.testing.assert_allclose(np.degrees(exp.q0), [139, -54, -60])
    with pytest.raises(RecipeError, match=r"initial\.q_deg\.3: index 3 out of range: .* 3 entries"):
        load_recipe(damped).with_overrides({"initial.q_deg.3": 0})
    with pytest.raises(
        RecipeError, match=r"initial\.q_deg\.x: initial\.q_deg is a list; expected an index"
    ):
        load_recipe(damped).with_overrides({"initial.q_deg.x": 0})


# ------------------------------------------------------- bad input, before runs
BAD = {
    "unknown key": ({"gains.gb": {"values": [1]}}, r"sweep\.parameters\.gains\.gb", "unknown key 'gb' in gains"),
    "a section": ({"robot.base": {"values": [1]}}, r"sweep\.parameters\.robot\.base", "is a section"),
    "entry of a number": ({"simulation.duration.0": {"values": [1]}}, r"sweep\.parameters\.simulation\.duration\.0", "single value"),
    "empty values": ({"gains.g_b": {"values": []}}, r"sweep\.parameters\.gains\.g_b\.values", "non-empty list"),
    "empty range": ({"gains.g_b": {"range": [], "num": 3}}, r"sweep\.parameters\.gains\.g_b\.range", r"two finite numbers \[low, high\]"),
    "num 0": ({"gains.g_b": {"range": [0, 1], "num": 0}}, r"sweep\.parameters\.gains\.g_b\.num", "integer >= 1"),
    "no num": ({"gains.g_b": {"range": [0, 1]}}, r"sweep\.parameters\.gains\.g_b\.num", "number of grid values"),
    "log of negatives": ({"gains.b_b": {"range": [-1, 1], "num": 3, "scale": "log"}}, r"gains\.b_b\.range", "positive range"),
    "values and range": ({"gains.g_b": {"values": [1], "range": [0, 1]}}, r"sweep\.parameters\.gains\.g_b", "either values"),
    "bad spec key": ({"gains.g_b": {"valus": [1]}}, r"sweep\.parameters\.gains\.g_b\.valus", "unknown key"),
    "not a mapping": ({"gains.g_b": [1, 2]}, r"sweep\.parameters\.gains\.g_b", r"expected \{values"),
    "value of the wrong type": ({"simulation.substeps": {"values": ["four"]}}, r"sweep\.parameters\.simulation\.substeps", "value 'four': simulation.substeps: expected an integer"),
    "value out of range": ({"simulation.substeps": {"values": [4, 0]}}, r"sweep\.parameters\.simulation\.substeps", ">= 1"),
    "key in sweep": ({"sweep.seed": {"values": [1]}}, r"sweep\.parameters\.sweep\.seed", "outside 'sweep'"),
    "a value the build refuses": ({"gains.g_b": {"values": [5, -10]}}, r"sweep\.parameters\.gains\.g_b", "value -10: gains.g_b: expected a positive semi-definite"),
    "a start past a limit": ({"initial.q_deg.1": {"values": [-53, -170]}}, r"sweep\.parameters\.initial\.q_deg\.1", "value -170: initial.q_deg: unreachable start"),
}  # fmt: skip


@pytest.mark.parametrize("params,key,expect", BAD.values(), ids=BAD.keys())
def test_bad_sweep_parameters_fail_before_any_run(tmp_path, params, key, expect):
    path = recipe_file(tmp_path, {"parameters": params})
    with pytest.raises(RecipeError) as info:
        plan_sweep(load_recipe(path))
    msg = str(info.value)
    assert msg.startswith(str(path)) and info.value.key.startswith("sweep.parameters"), msg
    assert re.search(key, msg) and re.search(expect, msg), msg


@pytest.mark.parametrize(
    "sweep,key,expect",
    [
        (
            {"metric": "rms_vibration"},
            "sweep.metric",
            "unknown metric 'rms_vibration'; expected one of",
        ),
        ({"mode": "latin"}, "sweep.mode", "expected 'grid' or 'random', got 'latin'"),
        ({"mode": "random"}, "sweep.samples", "expected the number of random samples >= 1"),
        ({"colour_scale": "sqrt"}, "sweep.colour_scale", "expected 'auto', 'linear' or 'log'"),
        ({"parameters": None}, "sweep.parameters", "missing; expected dotted recipe keys"),
    ],
)
def test_bad_sweep_section(tmp_path, sweep, key, expect):
    path = recipe_file(tmp_path, {**SMALL, **sweep})
    with pytest.raises(RecipeError, match=re.escape(f"{path}: {key}: {expect}")):
        load_recipe(path)


HUGE = {
    "grid of 10^12": (
        {"parameters": {f"initial.q_deg.{i}": {"range": [-60, -50], "num": 10_000} for i in range(3)}},
        "sweep.parameters",
        "10000 x 10000 x 10000 = 1e+12 points, more than sweep.max_points = 100000",
    ),
    "random 10^12": (
        {"mode": "random", "samples": 10**12, "parameters": {"gains.g_b": {"range": [0, 30]}}},
        "sweep.samples",
        "1000000000000 samples, more than sweep.max_points = 100000",
    ),
    "grid over a lowered limit": ({**SMALL, "max_points": 3}, "sweep.parameters", "2 x 2 = 4 points"),
}  # fmt: skip


@pytest.mark.parametrize("sweep,key,expect", HUGE.values(), ids=HUGE.keys())
def test_a_sweep_past_its_size_is_refused_at_once(tmp_path, sweep, key, expect):
    path = recipe_file(tmp_path, sweep)
    t0 = time.perf_counter()
    with pytest.raises(RecipeError) as info:
        load_recipe(path)
    assert time.perf_counter() - t0 < 1.0  # nothing expanded
    assert info.value.key == key and expect in str(info.value), str(info.value)
    assert "raise sweep.max_points" in str(info.value)


def test_a_raised_limit_lets_the_sweep_through_and_does_not_change_its_definition(tmp_path):
    plain = plan_sweep(load_recipe(recipe_file(tmp_path, SMALL)))
    raised = {**SMALL, "max_points": 1_000_000}
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, raised, simulation__max_steps=10**6)))
    assert len(plan.points) == 4 and plan.definition == plain.definition


def test_the_cli_checks_before_creating_anything(tmp_path):
    out = tmp_path / "out"
    path = recipe_file(tmp_path, {"parameters": {"gains.gb": {"values": [1]}}})
    args = parser().parse_args(["sweep", str(path), "--out", str(out)])
    with pytest.raises(RecipeError, match="gains.gb"):
        args.func(args)
    assert not out.exists()
    no_sweep = recipe_file(tmp_path, None, name="plain")
    with pytest.raises(RecipeError, match=r"plain\.yaml: sweep: missing section"):
        args.func(parser().parse_args(["sweep", str(no_sweep)]))


def test_run_ignores_the_sweep_section():
    exp = build_experiment(load_recipe(GAINS))
    assert exp.G_b[0, 0] == 10.0 and exp.resolver.b_b == 1e8 and exp.resolver.mode == "proportional"


# ---------------------------------------------------------- running and resume
def test_cli_options():
    a = parser().parse_args(["sweep", "x.yaml"])
    assert (a.out, a.workers, a.backend, a.ray_address, a.restart) == (
        None,
        None,
        "local",
        None,
        False,
    )
    a = parser().parse_args(["sweep", "x.yaml", "--workers", "3", "--backend", "ray",
                             "--ray-address", "auto", "--restart", "--out", "d"])  # fmt: skip
    assert (a.workers, a.backend, a.ray_address, a.restart, a.out) == (
        3,
        "ray",
        "auto",
        True,
        Path("d"),
    )


def test_small_sweep_on_two_local_workers(tmp_path, capsys):
    path = recipe_file(tmp_path, SMALL)
    out = tmp_path / "out"
    args = parser().parse_args(["sweep", str(path), "--out", str(out), "--workers", "2"])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert (
        "4 points over gains.g_b x gains.b_b" in text
        and "4 run on the local backend (2 worker" in text
    )
    # the recipe does not check its points' convergence: the lowest figure's line is followed
    # by a line saying so
    lowest = text.splitlines().index(next(x for x in text.splitlines() if "lowest " in x))
    # its runs of 0.2 s are shorter than the late window: the figure is the whole run's
    assert text.splitlines()[lowest].endswith(
        "(over its whole run of 0.2 s, shorter than the window)"
    )
    assert text.splitlines()[lowest + 1].startswith(
        "  convergence not checked: validity.convergence.check: true in the recipe"
    )
    for name in ("sweep.json", "results.jsonl", "results.csv", "results.parquet", "sweep.png"):
        assert (out / name).is_file(), name
    with (out / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(float(r["gains.g_b"]), float(r["gains.b_b"])) for r in rows] == [
        (5.0, 1e7), (5.0, 1e8), (10.0, 1e7), (10.0, 1e8)
    ]  # fmt: skip
    # the same numbers as a run of the recipe with the same overrides
    exp = build_experiment(load_recipe(path).with_overrides({"gains.g_b": 10.0, "gains.b_b": 1e7}))
    ref = summarize(simulate(exp))
    row = rows[2]
    assert row["status"] == "completed" and row["completed"] == "True"
    assert float(row["rms_xi_last_2s"]) == pytest.approx(ref.rms_xi_last_2s, rel=1e-12)
    assert int(row["steps"]) == 201 and float(row["t_end"]) == pytest.approx(0.2)
    for col in (
        "max_abs_xi",
        "max_e_track",
        "det_Jvs_sign_changes",
        "wall_time_s",
        "cpu_time_s",
        "worker",
    ):
        assert row[col] != "", col
    assert len({r["worker"] for r in rows}) <= 2
    import pyarrow.parquet as pq

    table = pq.read_table(out / "results.parquet")
    assert table.num_rows == 4 and "gains.b_b" in table.column_names
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["points"] == 4 and meta["parameters"] == ["gains.g_b", "gains.b_b"]


def test_resume_runs_only_the_missing_points(tmp_path):
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, SMALL)))
    out = tmp_path / "out"
    first = Inline()
    res = run_sweep(plan, out, first, progress=False, figure=False)
    assert len(first.calls) == 4 and res.ran == 4 and res.resumed == 0
    kept = (out / "results.jsonl").read_text().splitlines()
    # lose two rows, and leave a line cut short as a kill would
    (out / "results.jsonl").write_text(kept[0] + "\n" + kept[2] + "\n" + kept[1][:40])
    again = Inline()
    res = run_sweep(plan, out, again, progress=False, figure=False)
    lost = {json.loads(kept[1])["id"], json.loads(kept[3])["id"]}
    assert set(again.calls) == lost and res.resumed == 2 and res.ran == 2
    rows = lines_ok(out / "results.jsonl")
    assert sorted(r["id"] for r in rows) == sorted(p.id for p in plan.points)
    assert len(res.rows) == 4
    # everything done: nothing runs, no backend is even made
    res = run_sweep(plan, out, "no-such-backend", progress=False, figure=False)
    assert res.ran == 0 and res.resumed == 4


def test_interrupted_sweep_keeps_what_finished(tmp_path):
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, SMALL)))
    out = tmp_path / "out"
    res = run_sweep(plan, out, Inline(stop_after=3), progress=False)
    assert res.interrupted and res.ran == 3 and len(lines(out / "results.jsonl")) == 3
    assert (out / "sweep.png").is_file()  # the figure of what finished
    rest = Inline()
    res = run_sweep(plan, out, rest, progress=False, figure=False)
    assert len(rest.calls) == 1 and not res.interrupted and len(res.rows) == 4


def test_a_swept_key_the_resolver_does_not_use_is_warned(tmp_path, capsys):
    """pinv_sc in mode damped uses no b_b: a sweep of b_b x K gave rows equal in pairs, and
    its flat figure read as 'b_b has no effect'. A key that the others vary with is not."""
    sweep = {"parameters": {"gains.b_b": {"values": [1e7, 1e8]}, "gains.K": {"values": [5, 10]}}}
    path = recipe_file(tmp_path, sweep, resolver={"name": "pinv_sc", "params": {"mode": "damped"}})
    out = tmp_path / "out"
    args = parser().parse_args(["sweep", str(path), "--out", str(out), "--workers", "1"])
    assert args.func(args) == 0
    err = capsys.readouterr().err
    assert "warning: gains.b_b changed no run: the points that differ in it alone" in err
    assert "gains.K changed no run" not in err
    args = parser().parse_args(
        ["sweep", str(path.with_name("p.yaml")), "--out", str(tmp_path / "o2"), "--workers", "1"]
    )
    path.with_name("p.yaml").write_text(
        path.read_text().replace("mode: damped", "mode: proportional")
    )
    assert args.func(args) == 0
    assert "changed no run" not in capsys.readouterr().err


def test_a_stop_that_came_once_every_point_ran_says_so_not_resume(tmp_path, monkeypatch, capsys):
    """A Ctrl-C as the tables were written, every point saved: 'interrupted with 0 of 4
    points left ... Resume with: ...' sent the user to a rerun with nothing to run."""
    import dataclasses

    import trep_pin.sweep.cli as sweep_cli

    real = sweep_cli.run_sweep

    def stopped_at_the_end(*args, **kwargs):
        return dataclasses.replace(real(*args, **kwargs), interrupted=True, stop_signal=2)

    monkeypatch.setattr(sweep_cli, "run_sweep", stopped_at_the_end)
    path, out = recipe_file(tmp_path, SMALL), tmp_path / "out"
    args = parser().parse_args(["sweep", str(path), "--out", str(out), "--workers", "1"])
    assert args.func(args) == 130
    err = capsys.readouterr().err
    assert f"interrupted once every point had run: the 4 are saved in {out}/" in err
    assert "Resume with" not in err


class Failing(Inline):
    """Fails the first point as an unexpected worker error would."""

    def result(self, handle):
        if handle.row["id"] == self.calls[0]:
            raise RuntimeError("worker lost")
        return handle.row


def test_a_failed_worker_is_reported_not_saved_and_retried(tmp_path):
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, SMALL)))
    out = tmp_path / "out"
    res = run_sweep(plan, out, Failing(), progress=False, figure=False)
    # failed in its task, then alone: its own failure (as a worker that dies on it)
    p = plan.points[0]
    why = "its worker failed running it alone (RuntimeError: worker lost) at gains.g_b = "
    assert res.crashed == [(p.id, why + f"{p.overrides['gains.g_b']:g}, gains.b_b = 1e+07")]
    assert res.ran == 3
    assert plan.points[0].id not in {r["id"] for r in lines(out / "results.jsonl")}
    again = Inline()
    run_sweep(plan, out, again, progress=False, figure=False)
    assert again.calls == [plan.points[0].id]


class Breaks(Inline):
    """A backend that takes two points, then refuses more (a pool whose worker was killed)."""

    def submit(self, task):
        if len(self.calls) >= 2:
            raise RuntimeError("pool broken")
        return super().submit(task)


def test_a_backend_that_cannot_take_more_points_keeps_what_ran_and_writes_the_tables(tmp_path):
    """The submit that fails raised out of the sweep (exit 2, 'nothing run or written'):
    no results.csv, the finished rows only in results.jsonl. The points left are reported
    as not run (exit 1, a rerun runs them) and the tables are written."""
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, SMALL)))
    out = tmp_path / "out"
    res = run_sweep(plan, out, Breaks(), progress=False, figure=False)
    assert res.ran == 2 and len(res.rows) == 2
    assert [pid for pid, _ in res.crashed] == [p.id for p in plan.points[2:]]
    assert all("not run: " in why and "pool broken" in why for _, why in res.crashed)
    assert len((out / "results.csv").read_text().splitlines()) == 3  # header and two rows
    again = Inline()
    run_sweep(plan, out, again, progress=False, figure=False)
    assert again.calls == [p.id for p in plan.points[2:]]


def test_a_worker_killed_by_its_point_costs_the_points_it_held_not_the_sweep(tmp_path):
    """A resolver that kills its worker process (as the OS's out-of-memory killer would):
    the local pool broke and every later point was lost to the call. The point is named
    (reported, a rerun runs it); the others run on a new pool."""
    from trep_pin.sweep.backends import LocalBackend

    body = (
        "    def __init__(self, t_kill=0.1):\n        self.t_kill = t_kill\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        if ref.t >= self.t_kill:\n            os._exit(3)\n"
    )
    resolver = own_resolver(tmp_path, "kill", body, "import os")
    sweep = {"parameters": {"resolver.params.t_kill": {"values": [0.1, 5.0, 6.0]}}}
    path = recipe_file(tmp_path, sweep, resolver=resolver, gains__b_b=None)
    plan = plan_sweep(load_recipe(path))
    by_value = {p.overrides["resolver.params.t_kill"]: p.id for p in plan.points}
    res = run_sweep(plan, tmp_path / "out", LocalBackend(1), progress=False, figure=False, batch=1)
    crashed = dict(res.crashed)
    assert list(crashed) == [by_value[0.1]] and "BrokenProcessPool" in crashed[by_value[0.1]]
    assert sorted(r["id"] for r in res.rows) == sorted([by_value[5.0], by_value[6.0]])
    assert {r["status"] for r in res.rows} == {"completed"}


def test_changed_definition_is_refused_unless_restart(tmp_path):
    path = recipe_file(tmp_path, SMALL)
    out = tmp_path / "out"
    run_sweep(plan_sweep(load_recipe(path)), out, Inline(), progress=False, figure=False)
    # another metric changes no run: the rows are reused
    metric = recipe_file(tmp_path, {**SMALL, "metric": "max_abs_xi"}, name="metric")
    res = run_sweep(plan_sweep(load_recipe(metric)), out, Inline(), progress=False, figure=False)
    assert res.resumed == 4 and res.ran == 0
    longer = recipe_file(tmp_path, SMALL, name="longer", simulation__duration=0.3)
    with pytest.raises(
        TrepPinError, match=r"different sweep \(the recipe changed since\).*--restart"
    ):
        run_sweep(plan_sweep(load_recipe(longer)), out, Inline(), progress=False)
    more = {"parameters": {**SMALL["parameters"], "gains.K": {"values": [5.0]}}}
    more = recipe_file(tmp_path, more, name="more")
    with pytest.raises(TrepPinError, match=r"the sweep section changed"):
        run_sweep(plan_sweep(load_recipe(more)), out, Inline(), progress=False)
    backend = Inline()
    res = run_sweep(plan_sweep(load_recipe(longer)), out, backend, restart=True, progress=False)
    assert len(backend.calls) == 4 and "discarded 4 earlier result(s)" in res.note
    assert [r["t_end"] for r in lines(out / "results.jsonl")] == [pytest.approx(0.3)] * 4
    # --restart with a backend that cannot start discards nothing
    kept = (out / "results.jsonl").read_text()
    with pytest.raises(TrepPinError, match="--workers: expected at least 1, got 0"):
        run_sweep(plan_sweep(load_recipe(longer)), out, "local", workers=0, restart=True)
    assert (out / "results.jsonl").read_text() == kept
    # a folder no sweep wrote is never touched
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(TrepPinError, match="has no sweep.json"):
        run_sweep(plan_sweep(load_recipe(path)), tmp_path / "other", Inline(), restart=True)


def test_rows_of_other_points_are_not_counted(tmp_path):
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, SMALL)))
    store = SweepStore(tmp_path / "out")
    store.prepare(plan)
    p = plan.points[0]
    store.append({"id": p.id, "parameters": p.overrides, "status": "completed"})
    store.append({"id": "0123456789ab", "parameters": {"gains.g_b": 1.0}, "status": "completed"})
    store.append(
        {"id": plan.points[1].id, "parameters": {"gains.g_b": 99.0}, "status": "completed"}
    )
    store.close()
    assert list(store.finished(plan)) == [p.id]


@pytest.mark.parametrize(
    "sig, group, status, said, batch",
    [
        (signal.SIGINT, False, 130, "interrupted with", ["--batch", "3"]),
        # a batch scheduler or a container stop signals every process: the workers too
        (signal.SIGTERM, True, 143, "stopped by SIGTERM with", ["--batch", "3"]),
    ],
)
def test_ctrl_c_stops_cleanly_and_says_how_to_resume(tmp_path, sig, group, status, said, batch):
    # 20 runs of ~0.15 s on 2 workers in tasks of 3: the signal comes with most of them left
    sweep = {"parameters": {"gains.g_b": {"range": [5, 20], "num": 20}}}
    path = recipe_file(tmp_path, sweep, simulation__duration=1.5)
    out = tmp_path / "out"
    code = (  # the command line as installed (its main handles the signals)
        "import sys\n"
        "from trep_pin.cli import main\n"
        "if __name__ == '__main__':\n"
        "    sys.exit(main(sys.argv[1:]))\n"
    )
    script = tmp_path / "cli.py"
    script.write_text(code)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, str(script), "sweep", str(path), "--out", str(out), "--workers", "2",
           *batch]  # fmt: skip
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=group)  # fmt: skip
    results = out / "results.jsonl"
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not (
        results.exists() and results.read_text().count("\n") >= 2
    ):
        time.sleep(0.05)
    if group:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == status, stderr
    assert (
        "stopping; waiting for the runs going on" in stderr
        and f"trep-pin: {said}" in stderr
        and "Resume with: trep-pin sweep" in stderr
        and "failed" not in stderr  # the workers finished their runs
    ), stderr
    done = {r["id"] for r in lines(results)}
    assert 2 <= len(done) < 20
    assert (out / "results.csv").is_file()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert f"{len(done)} found finished" in proc.stdout
    rows = lines(results)
    assert len(rows) == 20 and len({r["id"] for r in rows}) == 20


def test_a_worker_on_another_machine_uses_the_shipped_files(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))  # where copies go
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, SMALL)))
    task = plan.task(plan.points[0])
    assert [f["key"] for f in task["files"]] == ["robot.urdf"]
    moved = [{**f, "path": str(tmp_path / "elsewhere" / f["name"])} for f in task["files"]]
    row = run_point({**task, "files": moved})
    assert row["status"] == "completed" and row["steps"] == 201
    assert len(list((tmp_path / "tmp").rglob("trep_r.urdf"))) == 1
    assert row == {
        **run_point(task),
        **{k: row[k] for k in ("wall_time_s", "cpu_time_s", "finished", "sim_wall_time_s")},
    }


def test_swept_files_are_hashed_and_shipped_as_the_recipe_s_own_are(tmp_path, monkeypatch):
    """Swept robot.urdf values were neither hashed nor shipped: after an edit of one of them
    a rerun took its earlier rows, a clean row where the file now saturates its torques,
    and a worker on another machine had no file.  Each value's file is hashed (an edit
    refuses the rerun, naming it) and shipped for the points of that value."""
    text = (ROOT / "robots" / "trep_r.urdf").read_text()
    for name in ("a.urdf", "b.urdf"):
        (tmp_path / name).write_text(text)
    sweep = {"parameters": {"robot.urdf": {"values": ["a.urdf", "b.urdf"]}}}
    path = recipe_file(tmp_path, sweep)
    plan = plan_sweep(load_recipe(path))
    assert sorted(f["value"] for f in plan.files if f["key"] == "robot.urdf") == [
        "a.urdf", "b.urdf"
    ]  # fmt: skip
    out = tmp_path / "out"
    run_sweep(plan, out, Inline(), progress=False, figure=False)
    (tmp_path / "b.urdf").write_text(text.replace('effort="2.0"', 'effort="0.02"'))
    with pytest.raises(TrepPinError, match=r"a file the recipe names changed since"):
        run_sweep(plan_sweep(load_recipe(path)), out, Inline(), progress=False)
    # a worker elsewhere: each point takes its value's shipped file, not the other's
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    plan = plan_sweep(load_recipe(path))
    rows = {}
    for point in plan.points:
        task = plan.task(point)
        moved = [{**f, "path": str(tmp_path / "gone" / f["name"])} for f in task["files"]]
        rows[point.overrides["robot.urdf"]] = run_point({**task, "files": moved})
    assert "torque_saturated" in rows["b.urdf"]["warnings"]
    assert "torque_saturated" not in rows["a.urdf"]["warnings"]
    assert sorted(p.name for p in (tmp_path / "tmp").rglob("*.urdf")) == ["a.urdf", "b.urdf"]


def test_a_planted_file_in_the_temporary_folder_is_not_used(tmp_path, monkeypatch):
    from trep_pin.sweep.worker import _local_file, private_dir

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    resolver = ROOT / "examples" / "transpose_resolver.py"
    sweep = {"parameters": {"gains.g_b": {"values": [5.0, 10.0]}}}
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, sweep, gains__b_b=None, resolver={
        "name": str(resolver) + ":TransposeSuppression", "params": {"beta": 3e4}})))  # fmt: skip
    entry = next(f for f in plan.files if f["key"] == "resolver.name")
    assert _local_file(entry) == str(resolver)  # unchanged: the original
    moved = {**entry, "path": str(tmp_path / "gone" / entry["name"])}
    # another user plants code where the copy would go, and where it used to go
    folder = private_dir()
    assert folder.stat().st_mode & 0o777 == 0o700 and folder.stat().st_uid == os.getuid()
    (folder / entry["sha"]).mkdir()
    planted = folder / entry["sha"] / entry["name"]
    planted.write_text("import os\nos.environ['PLANTED'] = '1'\n")
    old = tmp_path / "tmp" / "trep-pin-sweep-files" / entry["sha"][:16] / entry["name"]
    old.parent.mkdir(parents=True)
    old.write_text(planted.read_text())
    local = Path(_local_file(moved))
    assert local == planted and local.read_bytes() == resolver.read_bytes()  # replaced
    row = run_point({**plan.task(plan.points[0]), "files": [
        {**f, "path": str(tmp_path / "gone" / f["name"])} for f in plan.files]})  # fmt: skip
    assert row["status"] == "completed" and "PLANTED" not in os.environ


def test_the_private_folder_must_be_this_users(tmp_path, monkeypatch):
    from trep_pin.sweep.worker import private_dir

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    folder = tmp_path / f"trep-pin-{os.getuid()}"
    folder.mkdir(mode=0o777)
    os.chmod(folder, 0o777)
    assert private_dir() == folder and folder.stat().st_mode & 0o777 == 0o700  # tightened
    folder.rmdir()
    (tmp_path / "elsewhere").mkdir()
    folder.symlink_to(tmp_path / "elsewhere")
    with pytest.raises(TrepPinError, match="expected a folder owned by this user"):
        private_dir()
    folder.unlink()
    if os.getuid() == 0:  # only root can give a folder away
        folder.mkdir()
        os.chown(folder, 12345, 12345)
        with pytest.raises(TrepPinError, match="owned by uid 12345; remove it"):
            private_dir()


def test_shipped_files_are_hashed_as_bytes(tmp_path):
    from trep_pin.sweep.worker import _local_file

    urdf = tmp_path / "crlf.urdf"
    urdf.write_bytes((ROOT / "robots" / "trep_r.urdf").read_bytes().replace(b"\n", b"\r\n"))
    latin = urdf.read_bytes().replace(b"small hobby", b"small hobby \xe9")  # a Latin-1 byte
    urdf.write_bytes(
        latin.replace(b'<?xml version="1.0"?>', b'<?xml version="1.0" encoding="ISO-8859-1"?>')
    )
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, SMALL, robot__urdf=str(urdf))))
    entry = plan.files[0]
    assert _local_file(entry) == str(urdf)  # the original's bytes are the shipped ones
    moved = {**entry, "path": str(tmp_path / "gone.urdf")}
    assert Path(_local_file(moved)).read_bytes() == urdf.read_bytes()


def test_a_point_that_cannot_start_is_a_row_not_a_crash(tmp_path):
    """Each value is a start the run takes alone; one combination (the base 4 cm out, the
    divergence threshold at 3 cm) is not: that point is a row, the others run."""
    sweep = {"parameters": {"initial.xi": {"values": [[0.0], [0.04]]},
                            "simulation.limits.max_deflection": {"values": [0.05, 0.03]}}}  # fmt: skip
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, sweep)))
    res = run_sweep(plan, tmp_path / "out", Inline(), progress=False)
    status = {
        (r["parameters"]["initial.xi"][0], r["parameters"]["simulation.limits.max_deflection"]):
        r["status"] for r in res.rows
    }  # fmt: skip
    assert status[(0.04, 0.03)] == "invalid"
    assert {s for p, s in status.items() if p != (0.04, 0.03)} <= {"completed", "diverged"}
    assert len(status) == 4
    assert "unreachable start" in next(r["reason"] for r in res.rows if r["status"] == "invalid")


def test_a_value_that_fails_at_every_point_it_is_in_is_refused(tmp_path):
    """A swept URDF without the recipe's base joint fails at robot.base.joints, another key
    than its own: it ran as 'invalid' rows, 'completed' with '1 could not start'.  Every
    point with it fails, so the sweep is refused before anything runs; a value that fails
    with some values only stays a combination (the test above)."""
    four = str(ROOT / "robots" / "planar_4r.urdf")
    sweep = {"parameters": {"robot.urdf": {"values": [str(ROOT / "robots" / "trep_r.urdf"), four]},
                            "gains.K": {"values": [8.0, 12.0]}}}  # fmt: skip
    with pytest.raises(RecipeError) as info:
        plan_sweep(load_recipe(recipe_file(tmp_path, sweep)))
    assert info.value.key == "sweep.parameters.robot.urdf"
    assert "in each of the 2 points that have it" in str(info.value)
    assert "base joint 'base_x' does not exist" in str(info.value)


def test_a_run_its_code_stops_is_a_failed_row_with_what_it_ran_alone_or_in_a_batch(
    tmp_path, capsys
):
    """A resolver that raises at its 41st step: the point is ``failed`` at t = 0.040 s with
    the figures of its 40 steps, as ``trep-pin run`` keeps it — alone it was ``invalid``
    ('could not start', no time, no figures), in a batch dropped as a crashed worker."""
    from trep_pin.job import simulate_recipe
    from trep_pin.sweep.store import status_counts

    body = (
        "    def reset(self):\n        self.calls = 0\n"
        "    def solve(self, kin, v_ref, ref):\n        self.calls += 1\n"
        "        if self.calls > 40 and self.gains.G_b[0, 0] > 15:\n"
        "            raise ValueError('a bug')\n"
        "        if self.calls > 40 and self.gains.G_b[0, 0] > 7:\n"
        "            raise ResolverError('late refusal')\n"
    )
    resolver = own_resolver(tmp_path, "late", body)
    sweep = {"parameters": {"gains.g_b": {"values": [5.0, 10.0, 20.0]}}}
    path = recipe_file(tmp_path, sweep, resolver=resolver, gains__b_b=None)
    plan = plan_sweep(load_recipe(path))
    runs = {}
    for batch in (1, 3):
        res = run_sweep(plan, tmp_path / f"out{batch}", Inline(), progress=False, batch=batch)
        assert not res.crashed
        runs[batch] = {r["parameters"]["gains.g_b"]: r for r in res.rows}
        assert status_counts(res.rows)["failed"] == 2
    reasons = {10.0: "ResolverError at t = 0.040 s: late refusal",
               20.0: "ValueError at t = 0.040 s: a bug"}  # fmt: skip
    alone = simulate_recipe(load_recipe(path).with_overrides({"gains.g_b": 10.0}), keep_failed=True)
    for g, reason in reasons.items():
        for rows in runs.values():
            r = rows[g]
            assert (r["status"], r["reason"], r["steps"]) == ("failed", reason, 40)
            assert r["max_abs_xi"] > 0.0 and r["t_end"] == pytest.approx(0.039)
        keys = ("status", "t_end", "steps", "max_abs_xi", "max_e_track", "max_abs_dq_cmd")
        assert {k: runs[1][g][k] for k in keys} == {k: runs[3][g][k] for k in keys}
    assert {k: runs[1][10.0][k] for k in ("t_end", "max_abs_xi", "max_abs_dq_cmd")} == {
        k: alone.summary[k] for k in ("t_end", "max_abs_xi", "max_abs_dq_cmd")
    }
    assert runs[1][5.0]["status"] == runs[3][5.0]["status"] == "completed"
    assert (tmp_path / "out3" / "sweep.png").is_file()
    args = parser().parse_args(["sweep", str(path), "--out", str(tmp_path / "out1")])
    assert args.func(args) == 1  # resumed, every point finished: two stopped by their code
    err = capsys.readouterr().err
    assert "trep-pin: point" in err and "failed: ResolverError at t = 0.040 s" in err
    assert "2 point(s) stopped by an error of their code" in err


# ------------------------------------------------------------------- figures
def fake_rows(plan, metric=lambda o: 1e-4):
    rows = []
    for i, p in enumerate(plan.points):
        status = "diverged" if i % 5 == 0 else "completed"
        warnings = ["tracking_lost"] if i % 7 == 3 else []
        rows.append({"id": p.id, "parameters": p.overrides, "status": status,
                     "warnings": warnings,
                     "rms_xi_last_2s": metric(p.overrides) * (1 + i)})  # fmt: skip
    return rows


def test_completed_runs_with_warnings_are_not_clean_results(tmp_path):
    """sweep.exclude_warnings (default all): a warned run is neither a clean point of the
    figure nor the best one; 'none' counts it again, a list excludes only those codes."""
    rows = [
        {"status": "completed", "warnings": ["joint_limit"], "m": 1.0},  # lowest, but warned
        {"status": "completed", "warnings": [], "m": 2.0},
        {"status": "completed", "warnings": ["tracking_lost"], "m": 3.0},
        {"status": "diverged", "warnings": [], "m": 0.5},
    ]
    every = excluded_warnings({"exclude_warnings": "all"})
    assert lowest_row(rows, "m", every)["m"] == 2.0
    assert [r["m"] for r in clean_rows(rows, "m", every)] == [2.0]
    assert status_counts(rows, every) == {"completed": 3, "diverged": 1, "failed": 0,
                                          "invalid": 0, "warned": 2, "with_warnings": 2}  # fmt: skip
    assert warned_text(status_counts(rows, every)) == " (2 with warnings, not clean results)"
    # a list lets the others through: they are counted as warned all the same (5 of 24 was
    # said where 24 had warnings)
    some = status_counts(rows, excluded_warnings({"exclude_warnings": ["tracking_lost"]}))
    assert some["warned"] == 1 and some["with_warnings"] == 2
    assert warned_text(some) == (
        " (2 with warnings, not clean results: 1 of them shown by sweep.exclude_warnings)"
    )
    assert lowest_row(rows, "m", excluded_warnings({"exclude_warnings": "none"}))["m"] == 1.0
    only = excluded_warnings({"exclude_warnings": ["tracking_lost"]})
    assert [r["m"] for r in clean_rows(rows, "m", only)] == [1.0, 2.0]


def test_rows_carry_the_runs_warnings_and_the_table_lists_them(tmp_path):
    path = recipe_file(tmp_path, SMALL)
    out = tmp_path / "out"
    args = parser().parse_args(["sweep", str(path), "--out", str(out), "--workers", "1"])
    assert args.func(args) == 0
    rows = lines(out / "results.jsonl")
    assert all(isinstance(r["warnings"], list) for r in rows)
    # each row's warnings are those of the same run alone
    r = rows[0]
    exp = build_experiment(load_recipe(path).with_overrides(r["parameters"]))
    expect = list(dict.fromkeys(w.code for w in assess(simulate(exp), exp.validity)))
    assert r["warnings"] == expect
    with (out / "results.csv").open() as fh:
        table = list(csv.DictReader(fh))
    by_id = {x["id"]: ";".join(x["warnings"]) for x in rows}
    assert len(table) == len(rows) and all(t["warnings"] == by_id[t["id"]] for t in table)


@pytest.mark.parametrize(
    "value,expect",
    [
        ("some", "got 'some'"),
        (["tracking_lost", "nope"], "unknown warning code 'nope'"),
        (3, "got 3"),
    ],
)
def test_bad_exclude_warnings(tmp_path, value, expect):
    path = recipe_file(tmp_path, {**SMALL, "exclude_warnings": value})
    with pytest.raises(RecipeError, match=expect) as err:
        load_recipe(path)
    assert err.value.key == "sweep.exclude_warnings"


@pytest.mark.parametrize(
    "params,mode",
    [
        ({"gains.g_b": {"range": [1, 30], "num": 6, "scale": "log"}}, "grid"),
        (
            {
                "gains.g_b": {"range": [0, 30], "num": 4},
                "gains.b_b": {"values": [-1e7, 0, 1e8]},
                "gains.K": {"values": [5.0, 10.0]},
            },
            "grid",
        ),  # fmt: skip
        ({"gains.g_b": {"range": [0, 30]}, "gains.b_b": {"range": [-1e7, 1e8]}}, "random"),
    ],
    ids=["line", "heat-map of three", "scatter"],
)
def test_figures(tmp_path, params, mode):
    sweep = {"mode": mode, "samples": 30, "parameters": params}
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, sweep)))
    png = plot_sweep(fake_rows(plan), plan, tmp_path / "sweep.png")
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("check", [False, True])
def test_the_figures_title_says_whether_each_run_was_checked_for_convergence(
    tmp_path, monkeypatch, check
):
    from matplotlib.figure import Figure

    sweep = {"mode": "grid", "parameters": {"gains.g_b": {"values": [5.0, 10.0]}}}
    changes = {"validity__convergence__check": check}
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, sweep, **changes)))
    titles = []
    monkeypatch.setattr(
        Figure, "savefig", lambda fig, *a, **k: titles.append(fig.axes[0].get_title())
    )
    plot_sweep(fake_rows(plan), plan, tmp_path / "sweep.png")
    (title,) = titles
    end = "; each checked for convergence" if check else "; convergence not checked"
    assert title.replace("\n", " ").endswith("1 diverged" + end)


@pytest.mark.parametrize(("exclude", "said"), [("all", "clean completed runs"),
                                               ("none", "completed runs"),
                                               (["tracking_lost"], "completed runs without tracking_lost")])  # fmt: skip
def test_the_heat_maps_cells_say_which_runs_they_are_the_minimum_of(
    tmp_path, monkeypatch, exclude, said
):
    """Each cell is the minimum over the clean completed runs when warned ones are left out
    (the default): the title said 'completed runs', and a warned run's lower value was not
    the cell's."""
    from matplotlib.figure import Figure

    params = {"gains.g_b": {"values": [5.0, 10.0]}, "gains.b_b": {"values": [1e7, 1e8]},
              "gains.K": {"values": [5.0, 10.0]}}  # fmt: skip
    sweep = {"mode": "grid", "parameters": params, "exclude_warnings": exclude}
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, sweep)))
    titles = []
    monkeypatch.setattr(
        Figure, "savefig", lambda fig, *a, **k: titles.append(fig.axes[0].get_title())
    )
    plot_sweep(fake_rows(plan), plan, tmp_path / "sweep.png")
    assert f"(each cell: minimum over gains.K, {said})" in titles[0].replace("\n", " ")


def test_a_minimum_with_warnings_let_through_says_so(tmp_path, capsys):
    """A sweep that excludes only tracking_lost: its minimum may carry other warnings
    (saturated, not converged); the line and the star's label say them, the minimum once
    read as a clean one."""
    from trep_pin.sweep.cli import print_outcome

    sweep = {"mode": "grid", "parameters": {"gains.g_b": {"values": [5.0, 10.0]}},
             "exclude_warnings": ["tracking_lost"]}  # fmt: skip
    recipe = load_recipe(recipe_file(tmp_path, sweep))
    plan = plan_sweep(recipe)
    rows = fake_rows(plan)
    rows[0].update(status="completed", warnings=["command_saturated", "not_converged"])
    rows[1].update(status="completed", warnings=["tracking_lost"])  # excluded: not the minimum
    print_outcome(recipe, plan, rows)
    out = capsys.readouterr().out
    assert "(not clean: command_saturated, not_converged)" in out
    assert "lowest rms_xi_last_2s: 0.0001 at gains.g_b = 5" in out


# ------------------------------------------------------------- masses, noise
def test_link_masses_override(tmp_path):
    base = build_experiment(load_recipe(recipe_file(tmp_path, None))).robot
    r = load_recipe(recipe_file(tmp_path, None, name="m")).with_overrides({"robot.masses.tip": 0.2})
    robot = build_experiment(r).robot
    assert robot.total_mass == pytest.approx(base.total_mass + 0.2 - 0.095)
    assert robot.total_mass == pytest.approx(1.295)
    heavy = load_recipe(recipe_file(tmp_path, None, name="h")).with_overrides(
        {"robot.masses": {"base_tip": 0.9}}
    )
    i_old, i_new = base.model.inertias[1], build_experiment(heavy).robot.model.inertias[1]
    np.testing.assert_allclose(i_new.inertia, 2.0 * i_old.inertia)  # scaled with the mass
    np.testing.assert_allclose(i_new.lever, i_old.lever)
    bad = load_recipe(recipe_file(tmp_path, None, name="b")).with_overrides(
        {"robot.masses.gripper": 0.1}
    )
    with pytest.raises(
        RecipeError, match=r"robot\.masses: .*link 'gripper' does not exist; links are \[.*'tip'"
    ):
        build_experiment(bad)
    path = recipe_file(tmp_path, None, name="n", robot__masses={"tip": -1})
    with pytest.raises(RecipeError, match=r"robot\.masses\.tip: expected a positive mass"):
        load_recipe(path)


def test_sensor_noise_changes_the_run_and_its_seed_reproduces_it(tmp_path):
    def run(**noise):
        path = recipe_file(tmp_path, None, name="noise", simulation__sensor_noise=noise or None)
        tr = simulate(build_experiment(load_recipe(path)))
        assert tr.completed
        return tr

    clean, a, b, c = (
        run(),
        run(deflection=2e-4, seed=1),
        run(deflection=2e-4, seed=1),
        run(deflection=2e-4, seed=2),
    )
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.xi, b.xi)
    assert not np.array_equal(a.q, clean.q) and not np.array_equal(a.q, c.q)
    assert np.nanmax(np.abs(a.dq_cmd - clean.dq_cmd)) > 1e-3  # the noise reaches the command
    np.testing.assert_array_equal(run(deflection=0.0, seed=5).q, clean.q)  # no noise: unchanged
    path = recipe_file(tmp_path, None, name="neg", simulation__sensor_noise={"deflection": -1.0})
    with pytest.raises(
        RecipeError, match=r"simulation\.sensor_noise\.deflection: expected a standard"
    ):
        load_recipe(path)


# ----------------------------------------------------------------------- ray
def test_ray_backend_on_a_local_instance(tmp_path):
    ray = pytest.importorskip("ray")
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, SMALL)))
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": str(ROOT)}})  # fmt: skip
    try:
        res = run_sweep(plan, tmp_path / "out", backend="ray", progress=False, figure=False)
        assert "ray backend" in res.backend and res.ran == 4 and not res.crashed
        again = run_sweep(plan, tmp_path / "out", backend="ray", progress=False, figure=False)
        assert again.ran == 0 and again.resumed == 4
        assert ray.is_initialized()  # a Ray the caller started is left running
    finally:
        ray.shutdown()
    local = run_sweep(plan, tmp_path / "local", Inline(), progress=False, figure=False)
    for r, q in zip(res.rows, local.rows):
        assert r["id"] == q["id"] and r["rms_xi_last_2s"] == q["rms_xi_last_2s"]


def test_ray_backend_needs_ray(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # as if not installed
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, SMALL)))
    with pytest.raises(
        TrepPinError, match=r"--backend ray needs Ray: pip install 'trep-pin\[ray\]'"
    ):
        run_sweep(plan, tmp_path / "out", backend="ray", progress=False)


def partial_sweep(tmp_path: Path) -> Path:
    """The planar 4R on a base along x, y, z (every point warns: the suppression can only be
    partial), swept over g_b and the integrator (the explicit one warns at its points only)."""
    data = yaml.safe_load((ROOT / "recipes" / "planar_4r_pinv_sc.yaml").read_text())
    data.pop("compare")
    data["name"] = "partial"
    data["robot"]["urdf"] = str(ROOT / "robots" / "planar_4r.urdf")
    data["robot"]["mount"].update(axes=["x", "y", "z"], stiffness=[200.0, 300.0, 300.0],
                                  damping=[0.4, 0.5, 0.5])  # fmt: skip
    data["simulation"].update(duration=0.2, substeps=1)
    data["sweep"] = {"parameters": {
        "gains.g_b": {"values": [5.0, 10.0, 15.0]},
        "simulation.integrator": {"values": ["verlet", "semi_implicit_euler"]}}}  # fmt: skip
    path = tmp_path / "partial.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_workers_warnings_are_shown_once_by_the_driver(tmp_path):
    """Each worker meets the warnings again: the command shows each once, on one line, and
    no worker prints a raw ``UserWarning`` line."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TREP_PIN_CACHE": str(tmp_path / "cache")}
    cmd = [sys.executable, "-m", "trep_pin", "sweep", str(partial_sweep(tmp_path)),
           "--out", str(tmp_path / "out"), "--workers", "2", "--batch", "1"]  # fmt: skip
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    text = [line for line in proc.stderr.splitlines() if line.strip()]
    warned = [line for line in text if not (line.startswith("  partial [") and "%" in line)]
    assert "Warning" not in proc.stderr and "self.setup(" not in proc.stderr, proc.stderr
    assert all(line.startswith("trep-pin: warning: ") for line in warned), proc.stderr
    assert len(warned) == 2, proc.stderr
    assert "pinv_sc: vibration suppression can only be partial" in warned[0]
    assert "semi_implicit_euler with 1 sub-steps: the servo step is unstable" in warned[1]
    rows = lines(tmp_path / "out" / "results.jsonl")
    assert len(rows) == 6 and not any("python_warnings" in r for r in rows)


def test_the_driver_raises_a_workers_warnings_as_python_warnings(tmp_path):
    """Through the API: the worker's warnings are the driver's, of their own class."""
    import warnings

    from trep_pin.resolvers import PartialSuppressionWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plan = plan_sweep(load_recipe(partial_sweep(tmp_path)))
        del caught[:]
        out = run_sweep(plan, tmp_path / "out", Inline(), progress=False, figure=False)
    assert len(out.rows) == 6 and not any("python_warnings" in r for r in out.rows)
    kinds = {(w.category, str(w.message).split(":")[0]) for w in caught}
    assert kinds == {(PartialSuppressionWarning, "pinv_sc"),
                     (UserWarning, "semi_implicit_euler with 1 sub-steps")}  # fmt: skip
    assert all(w.filename.endswith("driver.py") for w in caught)


def test_figure_text_stays_inside_the_figure(tmp_path, monkeypatch):
    """The shipped random sweep's six long parameter names: the title and the minimum's
    legend entry are wrapped, so no text of sweep.png runs past its edges."""
    from matplotlib.figure import Figure

    random = yaml.safe_load((ROOT / "recipes" / "sweeps" / "trep_r_random.yaml").read_text())
    sweep = {"mode": "random", "samples": 40, "parameters": random["sweep"]["parameters"]}
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, sweep)))
    drawn = []
    save = Figure.savefig
    monkeypatch.setattr(
        Figure, "savefig", lambda fig, *a, **k: (drawn.append(fig), save(fig, *a, **k))
    )
    plot_sweep(fake_rows(plan), plan, tmp_path / "sweep.png")
    (fig,) = drawn
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    width, height = fig.bbox.width, fig.bbox.height
    texts = [t for ax in fig.axes for t in (ax.title, ax.xaxis.label, ax.yaxis.label)]
    texts += [t for legend in fig.legends for t in legend.get_texts()]
    texts = [t for t in texts if t.get_text().strip()]
    assert any("simulation.sensor_noise.seed" in t.get_text() for t in texts)  # title, legend
    for t in texts:
        box = t.get_window_extent(renderer)
        assert box.x0 >= -0.5 and box.x1 <= width + 0.5, t.get_text()
        assert box.y0 >= -0.5 and box.y1 <= height + 0.5, t.get_text()


@pytest.mark.parametrize(
    ("points", "slots", "per"),
    [(210, 2, 53), (10_000, 2, 64), (257, 2, 64), (256, 2, 64), (255, 2, 64), (129, 2, 33),
     (10, 2, 3), (1, 2, 1), (7, 4, 1), (1000, 3, 64)],
)  # fmt: skip
def test_tasks_are_two_per_slot_of_at_most_the_default_batch(points, slots, per):
    """Two tasks per slot, each at most DEFAULT_BATCH: a lockstep batch's cost per run falls
    with its size, and a second task per slot keeps work queued."""
    from collections import deque

    from trep_pin.batch import DEFAULT_BATCH
    from trep_pin.sweep.driver import _Feed

    feed = _Feed(None, None, None, deque(range(points)), {})
    feed.be = type("Backend", (), {"slots": slots, "batches": True})()
    assert feed._per_task() == per <= DEFAULT_BATCH
    assert -(-points // per) >= min(points, 2 * slots)  # at least two tasks a slot
    feed.be.batches = False  # a backend of the caller's: one point a task
    assert feed._per_task() == 1
    feed.batch = 7
    assert feed._per_task() == 7


def test_points_a_batch_cannot_step_run_one_by_one_and_the_sweep_says_why(tmp_path):
    """Batches of six points, three with the explicit integrator: those run one by one
    with a LockstepWarning raised by the driver (once), the same rows as point tasks."""
    import warnings

    from trep_pin.batch import LockstepWarning

    class Batches(Inline):
        batches = True

        def submit(self, task):
            return self.Handle(run_point(task))

    plan = plan_sweep(load_recipe(partial_sweep(tmp_path)))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = run_sweep(plan, tmp_path / "batched", Batches(), progress=False, figure=False,
                        batch=6)  # fmt: skip
    said = [str(w.message) for w in caught if w.category is LockstepWarning]
    assert said == [
        "runs with integrator 'semi_implicit_euler' (the batch steps 'verlet') run one by "
        "one, not in lockstep batches (the same results, without the batch's speed)"
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        alone = run_sweep(plan, tmp_path / "alone", Inline(), progress=False, figure=False)

    def by_id(rows):
        return {r["id"]: (r["status"], r["max_e_track"], r["rms_xi_last_2s"]) for r in rows}

    assert len(out.rows) == 6 and by_id(out.rows) == by_id(alone.rows)


def test_check_refuses_what_the_sweep_would_refuse_and_runs_no_code(tmp_path, capsys):
    """``trep-pin check`` checks a sweep's values as ``trep-pin sweep`` does before its first
    run; a resolver of user code in a swept recipe is read, not run."""
    from trep_pin.cli import main

    bad = recipe_file(tmp_path, {"parameters": {"gains.g_b": {"values": [5, -10]}}}, name="b")
    assert main(["check", str(bad)]) == 2
    assert "sweep.parameters.gains.g_b: value -10" in capsys.readouterr().err
    code = tmp_path / "mine.py"
    code.write_text(
        "raise SystemExit('check must not run this file')\n"
        "from trep_pin.resolvers import Resolver\n"
        "class Mine(Resolver):\n"
        "    def __init__(self, beta=1.0):\n"
        "        self.beta = beta\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        raise NotImplementedError\n"
    )
    sweep = {"parameters": {"resolver.params.beta": {"values": [1.0, 2.0]}}}
    good = recipe_file(
        tmp_path, sweep, name="g", resolver={"name": "mine.py:Mine"}, gains__b_b=None
    )
    assert main(["check", str(good)]) == 0
    assert "a sweep of 2 points" in capsys.readouterr().out


def test_a_ray_that_cannot_start_is_one_line(monkeypatch):
    """``ray.init`` refusing its address (no Ray Client, nothing listening) is an error of
    ``--ray-address``, not a traceback."""
    ray = pytest.importorskip("ray")
    from trep_pin.sweep import backends
    from trep_pin.sweep.backends import make_backend

    def refuse(address=None, **kwargs):
        raise ConnectionError(f"nothing listens at\n {address}")

    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", refuse)
    monkeypatch.setattr(backends, "_check_reachable", lambda address: None)
    with pytest.raises(TrepPinError, match=r"--ray-address: could not start or reach Ray at "
                       r"ray://127\.0\.0\.1:1: nothing listens at ray://127\.0\.0\.1:1$"):  # fmt: skip
        make_backend("ray", ray_address="ray://127.0.0.1:1")


def test_a_ray_address_where_nothing_answers_is_refused_before_ray_tries_it(monkeypatch):
    """Ray retries an address where nothing listens for minutes (the sweep hung 400 s until
    killed): a host:port that does not answer is refused at once, Ray not asked."""
    ray = pytest.importorskip("ray")
    from trep_pin.sweep.backends import make_backend

    def never(*args, **kwargs):
        raise AssertionError("ray.init was called")

    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", never)
    for address in ("127.0.0.1:1", "ray://127.0.0.1:1"):
        with pytest.raises(TrepPinError, match=rf"--ray-address: nothing answers at {address} "):
            make_backend("ray", ray_address=address)


def test_a_worker_count_past_the_machine_is_refused():
    from trep_pin.sweep.backends import MAX_WORKERS_PER_CPU, make_backend

    most = max(MAX_WORKERS_PER_CPU * (os.cpu_count() or 1), 64)
    with pytest.raises(TrepPinError, match=rf"--workers: {most + 1} processes .* at most {most}"):
        make_backend("local", most + 1)
    assert make_backend("local", 2).slots == 2


def test_warnings_that_differ_only_in_their_numbers_are_shown_once(tmp_path):
    """Three stiff bases at one sub-step each warn that the step is too coarse, each with
    its own numbers: the sweep shows the first, not three."""
    import warnings

    sweep = {"parameters": {"robot.base.stiffness": {"values": [1e6, 2e6, 4e6]}}}
    path = recipe_file(tmp_path, sweep, simulation__substeps=1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plan = plan_sweep(load_recipe(path))
        del caught[:]
        out = run_sweep(plan, tmp_path / "out", Inline(), progress=False, figure=False)
    assert len(out.rows) == 3
    coarse = [str(w.message) for w in caught if "the base spring's mode" in str(w.message)]
    assert len(coarse) == 1 and coarse[0].startswith("substeps 1: the base spring's mode (up to")


@pytest.mark.parametrize(("sign", "log"), [(1.0, True), (-1.0, False)])
def test_a_log_colour_scale_of_values_not_all_positive_is_linear_and_says_so(tmp_path, sign, log):
    """colour_scale: log with a metric of negative values drew a linear bar labelled 'log
    scale'; it says the scale is linear and why."""
    from trep_pin.sweep.figure import _SweepFigure

    sweep = {"mode": "grid", "colour_scale": "log",
             "parameters": {"gains.g_b": {"values": [5.0, 10.0, 20.0]}}}  # fmt: skip
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, sweep)))
    fig = _SweepFigure(fake_rows(plan, metric=lambda o: sign * 1e-4), plan)
    assert fig.log is log
    assert fig.label.endswith(", log scale") is log
    assert ("(linear: 2 values <= 0, which a log scale cannot show)" in fig.label) is not log


def test_a_sweep_stopped_before_any_point_finished_says_what_is_left(tmp_path, monkeypatch, capsys):
    """A second Ctrl-C abandons the runs going on: none finished, yet the summary said
    'nothing left to run' above 'interrupted with 4 of 4 points left'."""
    import trep_pin.sweep.cli as sweep_cli
    from trep_pin.sweep.driver import SweepOutcome

    path = recipe_file(tmp_path, SMALL)

    def stopped(plan, folder, *args, **kwargs):
        return SweepOutcome(
            rows=[], ran=0, resumed=0, crashed=[], interrupted=True, wall_time_s=1.0,
            busy_time_s=0.0, cpu_time_s=0.0, backend="local backend", files=[], note="",
            stop_signal=signal.SIGINT,
        )  # fmt: skip

    monkeypatch.setattr(sweep_cli, "run_sweep", stopped)
    args = parser().parse_args(["sweep", str(path), "--out", str(tmp_path / "out")])
    assert sweep_cli.cmd_sweep(args) == 130
    out, err = capsys.readouterr()
    assert "none run, 4 left (stopped)" in out and "nothing left to run" not in out
    assert "interrupted with 4 of 4 points left" in err


def test_a_point_that_kills_its_worker_is_named_and_the_others_are_saved(tmp_path):
    """A resolver that ends its process (os._exit) at one value: every task of the pool
    failed with it ('BrokenProcessPool', no point named), 0 of 6 saved, and the same on
    every rerun.  The failed tasks' points run again one at a time: the culprit is named
    with its parameters, the others are saved."""
    code = tmp_path / "crash.py"
    code.write_text(
        "import os\n"
        "from trep_pin.resolvers import Pinv\n"
        "class Crash(Pinv):\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        if self.gains.G_b[0, 0] == 7.0 and ref.t > 0.05:\n"
        "            os._exit(3)\n"
        "        return super().solve(kin, v_ref, ref)\n"
    )
    sweep = {"parameters": {"gains.g_b": {"values": [5.0, 6.0, 7.0, 8.0, 9.0, 10.0]}}}
    path = recipe_file(tmp_path, sweep, resolver={"name": "crash.py:Crash"}, gains__b_b=None)
    plan = plan_sweep(load_recipe(path))
    res = run_sweep(plan, tmp_path / "out", "local", workers=2, progress=False, figure=False)
    assert sorted(r["parameters"]["gains.g_b"] for r in res.rows) == [5.0, 6.0, 8.0, 9.0, 10.0]
    ((pid, why),) = res.crashed
    assert pid == next(p.id for p in plan.points if p.overrides["gains.g_b"] == 7.0)
    assert why.startswith("its worker failed running it alone (BrokenProcessPool")
    assert why.endswith("at gains.g_b = 7")


def test_values_that_differ_only_as_int_and_float_are_one_point(tmp_path):
    """gains.g_b: [10, 10.0, 1.0e+1, 20] made 3 points (two rows of 10.0, each run); a
    number key takes 10 as 10.0: 2 points, the first one's id kept (a folder's earlier
    rows resume), in lists too."""
    sweep = {"parameters": {"gains.g_b": {"values": [10, 10.0, 1.0e1, 20]}}}
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, sweep)))
    assert [p.overrides["gains.g_b"] for p in plan.points] == [10, 20]
    assert plan.points[0].id == point_id({"gains.g_b": 10})
    lists = {"parameters": {"initial.q_deg": {"values": [[139, -53, -60], [139.0, -53, -60.0]]}}}
    assert len(plan_sweep(load_recipe(recipe_file(tmp_path, lists, name="q"))).points) == 1


def test_a_column_of_text_and_numbers_goes_to_parquet_as_text(tmp_path):
    """simulation.substeps: [auto, 3] could not be written to results.parquet ('Could not
    convert auto'), and an earlier one, of other rows, stayed beside the new results.csv."""
    pq = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "out"
    sweep = {"parameters": {"simulation.substeps": {"values": ["auto", 3]}}}
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, sweep)))
    res = run_sweep(plan, out, Inline(), progress=False, figure=False)
    assert [p.name for p in res.files] == ["results.csv", "results.parquet"]
    table = pq.read_table(out / "results.parquet").to_pylist()
    assert sorted(r["simulation.substeps"] for r in table) == ["3", "auto"]
    # a table Parquet refuses: the earlier one goes, not left beside the CSV
    import trep_pin.sweep.store as store

    monkey = pytest.MonkeyPatch()
    monkey.setattr(store, "_one_type_per_column", lambda flat, plan: [{"x": object()}])
    try:
        store.write_tables(res.rows, plan, out)
    finally:
        monkey.undo()
    assert not (out / "results.parquet").exists() and (out / "results.csv").is_file()


def test_dict_and_list_values_are_the_same_json_text_in_every_table(tmp_path):
    """A swept resolver.params was Python's repr in results.csv ({'mode': 'damped'}) and a
    struct of every key in results.parquet, the keys a point did not give as nulls."""
    pq = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "out"
    params = [{"mode": "damped", "lam": 3e-5}, {"mode": "exact"}]
    sweep = {"parameters": {"resolver.params": {"values": params}}}
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, sweep)))
    run_sweep(plan, out, Inline(), progress=False, figure=False)
    with (out / "results.csv").open() as fh:
        cells = sorted(r["resolver.params"] for r in csv.DictReader(fh))
    table = sorted(r["resolver.params"] for r in pq.read_table(out / "results.parquet").to_pylist())
    saved = sorted(
        json.dumps(r["parameters"]["resolver.params"]) for r in lines(out / "results.jsonl")
    )
    assert cells == table == saved
    assert sorted((json.loads(c) for c in cells), key=len) == sorted(params, key=len)


class Queued(Inline):
    """Two slots, batch tasks, one finishing per wait; a stop signal at the second wait."""

    slots = 2
    batches = True

    def __init__(self):
        super().__init__()
        self.waits, self.most = 0, 0

    def wait(self, handles, timeout):
        self.waits += 1
        self.most = max(self.most, len(handles))
        if self.waits == 2:
            raise KeyboardInterrupt  # as the signal handler raises it
        return list(handles[:1]) if self.waits == 1 else list(handles)


def test_a_stop_signal_leaves_the_tasks_not_started_unstarted(tmp_path):
    """All four default tasks of 5 points were handed to the backend at once (twice its
    slots), where a process pool moves them to its workers' queue past cancel(): after
    Ctrl-C all 20 points ran.  One task a slot in flight: the signal after the first task
    finished lets the two going on end, the fourth never starts."""
    sweep = {"parameters": {"gains.g_b": {"range": [5, 20], "num": 20}}}
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, sweep, simulation__duration=0.05)))
    backend = Queued()
    res = run_sweep(plan, tmp_path / "out", backend, progress=False, figure=False)
    assert backend.most == 2 and backend.calls == ["batch"] * 3
    assert res.interrupted and res.ran == 15


def test_a_backend_that_cannot_start_writes_nothing_in_a_new_folder(tmp_path):
    """Exit 2 says nothing was run or written, yet a new folder got its sweep.json."""
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, SMALL)))
    out = tmp_path / "new"
    with pytest.raises(TrepPinError, match="--workers: expected at least 1, got 0"):
        run_sweep(plan, out, "local", workers=0, progress=False, figure=False)
    assert not out.exists()


@pytest.mark.parametrize(
    "params",
    [
        {"gains.g_b": {"values": [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0]}},  # a line
        {"gains.g_b": {"values": [5.0, 10.0, 15.0, 20.0]}, "gains.K": {"values": [5.0, 10.0]}},
    ],
    ids=["line", "heatmap"],
)
def test_runs_shown_with_warnings_are_ringed_in_the_figure(tmp_path, monkeypatch, params):
    """exclude_warnings: none shows the warned runs among the results (as asked), but they
    were drawn as the clean ones, only the title's count hinting at them: ringed, with
    their count in the legend."""
    from matplotlib.figure import Figure

    sweep = {"mode": "grid", "parameters": params, "exclude_warnings": "none"}
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, sweep)))
    drawn = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, *a, **k: drawn.append(fig))
    rows = fake_rows(plan)
    warned = [r for r in rows if r["status"] == "completed" and r["warnings"]]
    assert warned
    plot_sweep(rows, plan, tmp_path / "sweep.png")
    labels = [t.get_text() for legend in drawn[0].legends for t in legend.get_texts()]
    rings = [t for t in labels if t.startswith("shown with warnings, not clean (")]
    assert rings == [f"shown with warnings, not clean ({len(warned)}: exclude_warnings)"]
