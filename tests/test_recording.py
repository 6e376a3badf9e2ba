"""Rerun recording of a run: the file verifies and holds the expected entities."""

from __future__ import annotations

import shutil
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from trep_pin.exceptions import ModelError
from trep_pin.paths import Arc, Hold
from trep_pin.recording import (
    APPLICATION_ID,
    TRANSFORMS,
    recording_id,
    run_status,
    write_recording,
)
from trep_pin.resolvers import make_resolver
from trep_pin.robot import Robot, Task
from trep_pin.run import Experiment, Limits, simulate
from trep_pin.simulation import Simulator

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
URDF = ROBOTS / "trep_r.urdf"
DURATION = 0.2  # [s]
RECIPE = "name: trep_r_pinv_sc\nrobot: trep_r.urdf\nresolver: pinv_sc\n"


def _experiment(axes=("x", "y"), name="trep_r_pinv_sc", limits=None) -> Experiment:
    robot = Robot.from_urdf(URDF, ["base_x"], Task("tip", axes))
    q0 = np.deg2rad([139.0, -53.0, -60.0])
    p0 = robot.tip_position(np.zeros(1), q0)
    path = Arc.through(p0, 0.08, 0.0, duration=6.0) if len(axes) == 2 else Hold(p0, 6.0)
    resolver = make_resolver("pinv_sc", {"mode": "damped", "lam": 3e-5})
    extra = {} if limits is None else {"limits": limits}
    return Experiment(
        robot, path, resolver, 10.0, 10.0, q0, DURATION, Simulator(robot), name=name, **extra
    )


@pytest.fixture(scope="module")
def run():
    exp = _experiment()
    return exp, simulate(exp)


@pytest.fixture(scope="module")
def rrd(run, tmp_path_factory) -> Path:
    exp, tr = run
    path = tmp_path_factory.mktemp("recording") / "recording.rrd"
    write_recording(path, tr, exp, recipe_text=RECIPE)
    return path


def _rerun_cli() -> str:
    sibling = Path(sys.executable).with_name("rerun")
    found = str(sibling) if sibling.exists() else shutil.which("rerun")
    if found is None:
        pytest.skip("the rerun command line tool is not installed")
    return found


def _temporal_rows(path: Path) -> tuple[dict[str, int], set[str], set[str]]:
    """Rows on the time line per entity, static entities, and all component names."""
    store = rr.chunk.RrdReader(path).store()
    rows: dict[str, int] = defaultdict(int)
    static: set[str] = set()
    columns: set[str] = set()
    for chunk in store.stream().to_chunks():
        entity = str(chunk.entity_path)
        columns.update(chunk.to_record_batch().schema.names)
        if chunk.is_static:
            static.add(entity)
        else:
            assert chunk.timeline_names == ["time"], entity
            rows[entity] += chunk.num_rows
    return dict(rows), static, columns


def test_file_verifies(rrd):
    assert rrd.is_file() and rrd.stat().st_size > 0
    res = subprocess.run(
        [_rerun_cli(), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0, res.stdout + res.stderr


def test_one_recording_with_blueprint_and_deterministic_id(run, rrd):
    exp, _ = run
    reader = rr.chunk.RrdReader(rrd)
    (entry,) = reader.recordings()
    assert entry.application_id == APPLICATION_ID
    assert entry.recording_id == recording_id(exp.name) == recording_id("trep_r_pinv_sc")
    assert recording_id("other") != entry.recording_id
    assert len(reader.blueprints()) == 1


def test_series_have_one_row_per_step(run, rrd):
    _, tr = run
    rows, static, _ = _temporal_rows(rrd)
    steps = tr.t.shape[0]
    assert steps == round(DURATION / 1e-3) + 1
    for entity in (
        "/plots/base_deflection",
        "/plots/det_JJt",
        "/plots/det_Jvs",
        "/plots/tracking_error",
        "/plots/joint_velocity/commanded",
        "/plots/joint_velocity/measured",
        "/plots/diagnostics/b_b",
    ):
        assert rows.get(entity) == steps, entity
        assert entity in static, f"{entity}: no static series style"


def test_robot_paths_and_documents(run, rrd):
    _, tr = run
    rows, static, columns = _temporal_rows(rrd)
    frames = len(range(0, tr.t.shape[0], 10))  # 100 Hz animation of a 1 kHz run
    assert rows["/paths/tip"] == rows["/paths/reference_point"] == frames
    moving_joints = tr.robot.k + tr.robot.n
    assert rows[f"/{TRANSFORMS}"] == moving_joints * frames
    assert {"/paths/reference", "/paths/actual", "/docs/recipe", "/docs/status"} <= static
    assert any(e.startswith("/trep_r/visual_geometries/link3") for e in static)
    assert "Transform3D:child_frame" in columns and "TextDocument:text" in columns


def test_det_Jvs_is_skipped_when_it_does_not_exist(tmp_path):
    exp = _experiment(axes=("x",), name="trep_r_x_only")
    tr = simulate(exp)
    assert np.isnan(tr.det_Jvs).all()
    path = tmp_path / "x_only.rrd"
    write_recording(path, tr, exp, status="completed: test")
    rows, _, _ = _temporal_rows(path)
    assert "/plots/det_Jvs" not in rows
    assert rows["/plots/base_deflection"] == tr.t.shape[0]


def _text(path: Path, entity: str) -> str:
    for chunk in rr.chunk.RrdReader(path).store().stream().to_chunks():
        if str(chunk.entity_path) == entity:
            return chunk.to_record_batch().column("TextDocument:text").to_pylist()[0][0]
    raise AssertionError(f"no text document at {entity}")


def test_documents_hold_recipe_and_how_the_run_ended(rrd, tmp_path):
    assert "```yaml\n" + RECIPE in _text(rrd, "/docs/recipe")
    assert "**Status:** completed" in _text(rrd, "/docs/status")

    exp = _experiment(name="trep_r_diverges", limits=Limits(max_deflection=2e-4))
    tr = simulate(exp)
    assert tr.diverged
    path = tmp_path / "diverged.rrd"
    write_recording(path, tr, exp)  # no recipe: the experiment is described instead
    assert f"**Status:** diverged: {tr.reason}" in _text(path, "/docs/status")
    assert "resolver: PinvSC(" in _text(path, "/docs/recipe")
    rows, _, _ = _temporal_rows(path)
    assert rows["/plots/base_deflection"] == tr.t.shape[0] < round(DURATION / 1e-3)


def test_missing_urdf_is_reported(run, tmp_path):
    exp, tr = run
    with pytest.raises(ModelError, match="URDF file not found"):
        write_recording(tmp_path / "x.rrd", tr, exp, urdf_path=tmp_path / "missing.urdf")


def test_status_and_global_recording_untouched(run, tmp_path):
    exp, tr = run
    assert run_status(tr) == "completed"
    before = rr.get_global_data_recording()
    write_recording(tmp_path / "again.rrd", tr, exp)
    assert rr.get_global_data_recording() is before
