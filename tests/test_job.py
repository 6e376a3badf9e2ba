"""trep_pin.job: the one runner of a recipe, and the run folder written of it."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import yaml

import trep_pin.job
from trep_pin.compare import compare
from trep_pin.job import run_recipe, simulate_recipe
from trep_pin.metrics import Summary
from trep_pin.outputs import json_safe
from trep_pin.recipe import build_experiment, load_recipe
from trep_pin.sweep.worker import run_point

ROOT = Path(__file__).resolve().parents[1]
TIMES = {"wall_time_s", "realtime_factor", "sim_wall_time_s"}  # of this run, not of the recipe


def short_recipe(tmp_path: Path, duration: float = 0.2) -> Path:
    data = yaml.safe_load((ROOT / "recipes" / "trep_r_pinv_sc.yaml").read_text())
    data["name"] = "short"
    data["robot"]["urdf"] = str(ROOT / "robots" / "trep_r.urdf")
    data["simulation"]["duration"] = duration
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_simulate_recipe_writes_nothing_and_runs_the_experiment_it_is_given(tmp_path, monkeypatch):
    recipe = load_recipe(short_recipe(tmp_path, duration=0.05))
    monkeypatch.chdir(tmp_path)
    before = sorted(os.listdir(tmp_path))
    exp = build_experiment(recipe)
    run = simulate_recipe(recipe, exp)
    assert run.experiment is exp and run.trajectory.status == "completed"
    assert run.summary["warnings"] == [w.to_dict() for w in run.warnings]
    assert run.convergence is None and run.stop_signal is None
    assert sorted(os.listdir(tmp_path)) == before


def test_run_compare_and_sweep_rows_come_from_one_runner(tmp_path, monkeypatch):
    """The same recipe through run, compare and a sweep's worker: one code path, one summary."""
    simulated = []
    simulate = trep_pin.job.simulate

    def counted(exp, *args, **kwargs):
        simulated.append(exp)
        return simulate(exp, *args, **kwargs)

    monkeypatch.setattr(trep_pin.job, "simulate", counted)
    path = short_recipe(tmp_path)
    recipe = load_recipe(path)
    res = run_recipe(recipe, tmp_path / "runs", recording=False)
    cmp = compare([recipe], tmp_path / "cmp")
    task = {"id": "p", "recipe_text": recipe.text, "source": str(path), "overrides": {}}
    point = run_point({**task, "files": []})
    assert len(simulated) == 3

    summary = json.loads((res.out_dir / "summary.json").read_text())
    (row,) = cmp.rows
    row = json.loads(json.dumps(json_safe(row)))
    assert row.pop("run") == "short"
    assert set(row) == set(summary) - {"wall_time_s", "realtime_factor"}
    for key in set(row) - TIMES:
        assert row[key] == summary[key], key

    assert point["status"] == summary["status"] == "completed"
    for key in ("completed", "diverged", "reason", *Summary.names()):
        assert point[key] == summary[key], key
    assert point["warnings"] == list(dict.fromkeys(w["code"] for w in summary["warnings"]))


def test_json_safe_takes_what_a_resolver_of_ones_own_may_give():
    """A resolver whose resolved() returned a NumPy array lost its finished run:
    json.dumps raised after the simulation, and no folder was written."""
    import pathlib

    out = json_safe({"lam": np.array([1e-5, np.nan]), 3: {1, 2}, "p": pathlib.Path("/x"),
                     "m": np.eye(2), "b": np.bool_(True), "t": (1, 2.5),
                     "f": np.float64(2.5), "i": np.int64(4)})  # fmt: skip
    assert out == {"lam": [1e-5, None], "3": [1, 2], "p": "PosixPath('/x')",
                   "m": [[1.0, 0.0], [0.0, 1.0]], "b": True, "t": [1, 2.5], "f": 2.5, "i": 4}  # fmt: skip
    assert type(out["f"]) is float and type(out["i"]) is int
    json.dumps(out)


def test_two_recipes_of_one_name_are_named_by_file_and_an_empty_urdf_is_refused(tmp_path):
    """'two recipes have the same name [base]' named neither file; robot.urdf: '' said
    '. is a folder'."""
    import pytest

    from trep_pin.exceptions import RecipeError, TrepPinError
    from trep_pin.job import build_recipes

    a = short_recipe(tmp_path)
    (tmp_path / "b").mkdir()
    b = tmp_path / "b" / a.name
    b.write_text(a.read_text())
    with pytest.raises(TrepPinError, match=rf"the same name '\w+' \({a}, {b}\)"):
        build_recipes([a, b])
    data = yaml.safe_load(a.read_text())
    data["robot"]["urdf"] = ""
    empty = tmp_path / "empty.yaml"
    empty.write_text(yaml.safe_dump(data))
    with pytest.raises(RecipeError, match=r"robot\.urdf: empty; expected the path of a URDF"):
        build_experiment(load_recipe(empty))
