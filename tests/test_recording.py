"""Rerun recording of a run: the file verifies and holds the expected entities."""

from __future__ import annotations

import dataclasses
import math
import subprocess
from collections import defaultdict
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
import rerun as rr
import rerun.blueprint as rrb
from conftest import rerun_cli

from trep_pin.exceptions import ModelError
from trep_pin.experiment import Experiment, Limits
from trep_pin.paths import Arc, Hold, OrientationHold, TaskPath
from trep_pin.recipe import build_experiment, load_recipe
from trep_pin.recording import (
    APPLICATION_ID,
    TRANSFORMS,
    recording_id,
    run_status,
    write_recording,
)
from trep_pin.recording.framing import auto_deflection_scale, is_flat, orbit_eye, workspace_box
from trep_pin.recording.geometry import MIN_LUMINANCE, robot_chunks, visual_points
from trep_pin.recording.motion import shown_base
from trep_pin.recording.run_plots import (
    deflection_limits,
    plot_units,
    run_plot_views,
    tracking_errors,
    velocity_names,
)
from trep_pin.recording.series import labelled_range, nice_range, power_label
from trep_pin.recording.stream import STATIC_TRANSFORMS, animation_rows
from trep_pin.recording.tip import tip_pose
from trep_pin.resolvers import make_resolver
from trep_pin.robot import Robot
from trep_pin.run import simulate
from trep_pin.simulation import Simulator
from trep_pin.task import Task

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
RECIPES = ROBOTS.parent / "recipes"
URDF = ROBOTS / "trep_r.urdf"
DURATION = 0.2  # [s]
RECIPE = "name: trep_r_pinv_sc\nrobot: trep_r.urdf\nresolver: pinv_sc\n"


def _experiment(axes=("x", "y"), name="trep_r_pinv_sc", limits=None, urdf=URDF) -> Experiment:
    robot = Robot.from_urdf(urdf, ["base_x"], Task("tip", axes))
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
        [rerun_cli(), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=60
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


def _series_names(path: Path) -> dict[str, list[str]]:
    """The legend names of each plotted entity (its static ``SeriesLines:names``)."""
    names = {}
    for chunk in rr.chunk.RrdReader(path).store().stream().to_chunks():
        batch = chunk.to_record_batch()
        if chunk.is_static and "SeriesLines:names" in batch.schema.names:
            names[str(chunk.entity_path)] = batch.column("SeriesLines:names").to_pylist()[0]
    return names


def test_every_line_has_a_name_and_a_joints_two_lines_share_one(run, rrd):
    """No empty legend entry: a joint's commanded and measured velocities share its name,
    and so one entry (a legend of one entry per joint)."""
    names = _series_names(rrd)
    assert all(all(n for n in v) for v in names.values()), names
    measured = names["/plots/joint_velocity/measured"]
    assert names["/plots/joint_velocity/commanded"] == measured == ["joint1", "joint2", "joint3"]
    panda = SimpleNamespace(
        arm_joints=("panda_joint1", "panda_joint2"), is_prismatic=lambda j: False
    )
    assert velocity_names(panda) == ["joint1", "joint2"]  # the prefix they share, cut
    mixed = SimpleNamespace(
        arm_joints=("shoulder_pan_joint", "lift"), is_prismatic=lambda j: j == "lift"
    )
    assert velocity_names(mixed) == ["shoulder_pan_joint [rad/s]", "lift [m/s]"]
    ur5 = SimpleNamespace(
        arm_joints=("shoulder_pan_joint", "elbow_joint"), is_prismatic=lambda j: False
    )
    assert velocity_names(ur5) == ["shoulder_pan", "elbow"]


def _static_transforms(chunks) -> list[tuple]:
    """(child, parent, translation, quaternion) of the static rows on /tf_static, sorted."""
    rows = []
    for chunk in chunks:
        if str(chunk.entity_path) != f"/{STATIC_TRANSFORMS}" or not chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        names = ("child_frame", "parent_frame", "translation", "quaternion")
        columns = [batch.column(f"Transform3D:{n}").to_pylist() for n in names]
        rows += [tuple(map(str, (c[0] for c in row))) for row in zip(*columns)]
    return sorted(rows)


def test_static_transforms_of_a_robot_without_locked_joints_are_the_sdks(run, rrd):
    """The recording logs the joints' static transforms itself: as the SDK does, in one chunk."""
    _, tr = run
    assert tr.robot.locked_joints == {}
    tree = rr.urdf.UrdfTree.from_file_path(tr.robot.source)
    chunks = list(rr.chunk.RrdReader(rrd).store().stream().to_chunks())
    drawn = _static_transforms(chunks)
    assert drawn == _static_transforms(tree.stream().to_chunks())
    assert len(drawn) == len(tree.joints())
    assert sum(str(c.entity_path) == f"/{STATIC_TRANSFORMS}" for c in chunks) == 1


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


def test_the_status_says_whether_the_run_was_checked_for_convergence(rrd, run, tmp_path):
    """By default no check was made, and the Status tab says so; with the check's result
    (``summary.json``'s ``convergence``) it says how it came out, against what."""
    assert "\n**Convergence:** not checked: `--check-convergence`" in _text(rrd, "/docs/status")
    exp, tr = run
    path = tmp_path / "checked.rrd"
    check = {"converged": True, "reference": "Simulator(rk4, 44 sub-steps)"}
    write_recording(path, tr, exp, convergence=check)
    status = _text(path, "/docs/status")
    assert "**Convergence:** converged, against `Simulator(rk4, 44 sub-steps)`" in status
    assert "not checked" not in status
    cut = {"converged": None, "reason": "the reference run was interrupted by the user"}
    write_recording(path, tr, exp, convergence=cut)
    assert "**Convergence:** not checked (the reference run was interrupted by the user)" in (
        _text(path, "/docs/status")
    )


def test_a_run_that_is_never_checked_is_not_sent_to_the_check():
    """A run that failed or was interrupted is not checked for convergence (only one that
    completed or diverged is): its Status says so instead of pointing to the flag."""
    from trep_pin.recording.documents import convergence_line

    for status in ("failed", "interrupted"):
        line = convergence_line(None, status)
        assert line == f"**Convergence:** not checked: {status} runs are not checked"
    for status in ("completed", "diverged"):
        assert "`--check-convergence` compares" in convergence_line(None, status)
    assert convergence_line({"converged": True, "reference": "R"}, "diverged").endswith("`R`")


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


# ------------------------------------------------ base deflection and tip frame
@pytest.fixture(scope="module")
def paper_run():
    """The first second of the shipped TREP-R pinv_sc recipe (its largest |Δξ|, about 1 mm)."""
    recipe = load_recipe(RECIPES / "trep_r_pinv_sc.yaml")
    exp = build_experiment(recipe.with_overrides({"simulation.duration": 1.0}))
    return exp, simulate(exp)


def _chunks(path: Path, entity: str) -> list:
    return [
        c.to_record_batch()
        for c in rr.chunk.RrdReader(path).store().stream().to_chunks()
        if str(c.entity_path) == entity and not c.is_static
    ]


def _base_translations(path: Path, child: str) -> np.ndarray:
    """Translations of the transforms with child frame ``child`` on /tf, in time order."""
    rows = []
    for batch in _chunks(path, f"/{TRANSFORMS}"):
        frames = batch.column("Transform3D:child_frame").to_pylist()
        for t, f, xyz in zip(
            batch.column("time").to_pylist(),
            frames,
            batch.column("Transform3D:translation").to_pylist(),
        ):
            if f == [child]:
                rows.append((t, xyz[0]))
    return np.array([xyz for _, xyz in sorted(rows, key=lambda r: r[0])])


def test_automatic_deflection_scale_of_trep_r_is_round_and_stated(paper_run, tmp_path):
    exp, tr = paper_run
    lo, hi = workspace_box(tr, exp)
    largest = float(np.max(np.abs(tr.dxi)))
    assert 0.5e-3 < largest < 2e-3 and 0.15 < float(np.max(hi - lo)) < 0.5
    scale = auto_deflection_scale(tr, (lo, hi))
    assert scale > 1 and scale in {2.0, 5.0, 10.0, 20.0}
    # drawn as about 2 % of the workspace: within the round values' steps (×2.5)
    assert 0.008 < scale * largest / float(np.max(hi - lo)) < 0.05

    path = tmp_path / "auto.rrd"
    write_recording(path, tr, exp, recipe_text=RECIPE)
    assert f"drawn **×{scale:g}**" in _text(path, "/docs/status")
    # the 3D view draws the base at scale × ξ (ξ_eq = 0: no gravity on the base)
    true = tr.xi[animation_rows(tr), 0]
    drawn = _base_translations(path, "base_tip")[:, 0]
    origin = _base_translations(_explicit(tmp_path, paper_run, 1.0), "base_tip")[:, 0] - true
    np.testing.assert_allclose(drawn - origin, scale * true, atol=1e-9)
    res = subprocess.run([rerun_cli(), "rrd", "verify", str(path)], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_camera_looks_at_a_flat_workspace_from_above(paper_run):
    exp, tr = paper_run
    lo, hi = workspace_box(tr, exp)
    assert is_flat((lo, hi)) and hi[2] - lo[2] == 0.0
    eye = orbit_eye(lo, hi, (0.0, -0.6, 2.0))
    centre = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm((hi - lo)[:2]))  # the horizontal half-diagonal
    radius *= 1.15  # with room at the view's edges (the tip was cut at its top)
    (position,) = eye.position.as_arrow_array().to_pylist()
    np.testing.assert_allclose(position, centre + radius * np.array([0.0, -0.6, 2.0]), atol=1e-6)
    assert not is_flat((np.zeros(3), np.array([0.6, 0.6, 0.7])))


def _explicit(tmp_path: Path, run, scale: float) -> Path:
    exp, tr = run
    path = tmp_path / f"scale_{scale:g}.rrd"
    if not path.exists():
        write_recording(path, tr, exp, deflection_scale=scale)
    return path


def test_explicit_factor_one_draws_the_true_base(paper_run, tmp_path):
    exp, tr = paper_run
    path = _explicit(tmp_path, paper_run, 1.0)
    rows = animation_rows(tr)
    tree = rr.urdf.UrdfTree.from_file_path(tr.robot.source)
    expected = tree.get_joint_by_name("base_x").compute_transform_columns(
        tr.xi[rows, 0].tolist(), clamp=False
    )
    (translation,) = [c for c in expected if "translation" in str(c.component_descriptor())]
    np.testing.assert_allclose(
        _base_translations(path, "base_tip"),
        np.asarray(translation.as_arrow_array().to_pylist()).reshape(-1, 3),
        atol=1e-12,
    )
    assert "drawn to scale (×1)" in _text(path, "/docs/status")
    # the plots keep the true deflection whatever the factor
    (series,) = _chunks(_explicit(tmp_path, paper_run, 10.0), "/plots/base_deflection")
    values = np.concatenate(series.column("Scalars:scalars").to_pylist())
    np.testing.assert_allclose(values, tr.dxi[:, 0] * 1e3)


def test_shown_base_scales_the_deflection_about_equilibrium(run):
    _, tr = run
    rows = animation_rows(tr)
    np.testing.assert_array_equal(shown_base(tr, rows, 1.0), tr.xi[rows])
    sagging = dataclasses.replace(tr, xi_eq=np.full_like(tr.xi, 0.01))
    np.testing.assert_allclose(
        shown_base(sagging, rows, 20.0), 0.01 + 20.0 * (tr.xi[rows] - 0.01), atol=1e-15
    )


@pytest.mark.parametrize("scale", [0.5, float("nan"), float("inf")])
def test_bad_deflection_scale_is_refused(run, tmp_path, scale):
    exp, tr = run
    with pytest.raises(ValueError, match="deflection_scale: expected a finite factor >= 1"):
        write_recording(tmp_path / "bad.rrd", tr, exp, deflection_scale=scale)


def _arrows(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(origins, vectors) per row, shape (rows, 3, 3), in time order."""
    rows = []
    for batch in _chunks(path, entity):
        rows += zip(
            batch.column("time").to_pylist(),
            batch.column("Arrows3D:origins").to_pylist(),
            batch.column("Arrows3D:vectors").to_pylist(),
        )
    rows.sort(key=lambda r: r[0])
    return np.array([r[1] for r in rows]), np.array([r[2] for r in rows])


def test_tip_frame_follows_forward_kinematics(run, rrd):
    _, tr = run
    rows = animation_rows(tr)
    origins, vectors = _arrows(rrd, "/paths/tip_frame")
    p, R = tip_pose(tr.robot, tr.xi[rows], tr.q[rows])
    np.testing.assert_allclose(origins, np.repeat(p[:, None, :], 3, axis=1), atol=1e-12)
    length = np.linalg.norm(vectors[0, 0])
    assert 0.005 < length < 0.1
    np.testing.assert_allclose(vectors / length, np.swapaxes(R, 1, 2), atol=1e-6)
    assert not _chunks(rrd, "/paths/reference_frame")  # a position-only task


def test_reference_frame_of_an_orientation_task(tmp_path):
    robot = Robot.from_urdf(URDF, ["base_x"], Task("tip", ("x", "rz")))
    q0 = np.deg2rad([139.0, -53.0, -60.0])
    kin = robot.kinematics(np.zeros(1), q0)
    path = TaskPath(robot.task, Hold(kin.p[:1], 6.0), OrientationHold(kin.R, 6.0))
    resolver = make_resolver("pinv_sc", {"mode": "damped", "lam": 3e-5})
    exp = Experiment(
        robot, path, resolver, 10.0, 10.0, q0, DURATION, Simulator(robot), name="trep_r_x_rz"
    )
    tr = simulate(exp)
    out = tmp_path / "rz.rrd"
    write_recording(out, tr, exp)
    origins, vectors = _arrows(out, "/paths/reference_frame")
    assert origins.shape == (len(animation_rows(tr)), 3, 3)
    length = np.linalg.norm(vectors[0, 0])
    np.testing.assert_allclose(vectors / length, np.tile(kin.R.T, (len(vectors), 1, 1)), atol=1e-6)
    res = subprocess.run([rerun_cli(), "rrd", "verify", str(out)], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def _actual_path_rows(path: Path, entity: str = "/paths/actual") -> list[tuple[float, np.ndarray]]:
    """(time [s], points (n, 3)) of each temporal row of the actual path, in time order."""
    rows = []
    for chunk in rr.chunk.RrdReader(path).store().stream().to_chunks():
        if str(chunk.entity_path) != entity:
            continue
        batch = chunk.to_record_batch()
        if chunk.is_static:
            assert "LineStrips3D:strips" not in batch.schema.names, "a static path shows the future"
            continue
        times = batch.column("time").cast("int64").to_pylist()  # [ns]
        for ns, strips in zip(times, batch.column("LineStrips3D:strips").to_pylist()):
            rows.append((ns * 1e-9, np.array([p for strip in strips for p in strip])))
    return sorted(rows, key=lambda row: row[0])


def _growing_overrides(path: Path) -> set[str]:
    """Entities the recording's blueprint shows with a visible time range up to the cursor."""
    reader = rr.chunk.RrdReader(path)
    found = set()
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
        batch = chunk.to_record_batch()
        if "VisibleTimeRanges:ranges" not in batch.schema.names:
            continue
        for ranges in batch.column("VisibleTimeRanges:ranges").to_pylist():
            if any(r["timeline"] == "time" and r["range"]["end"] == 0 for r in ranges):
                entity = str(chunk.entity_path).split("/overrides", 1)[1]
                found.add(entity.removesuffix("/visualizers"))
    return found


@pytest.mark.parametrize("fraction", [0.0, 0.37, 1.0])
def test_the_actual_path_at_a_time_holds_no_point_of_later(run, rrd, fraction):
    """At a time t the view draws the rows up to t (its visible range ends at the cursor):
    every point of those is where the tip was at a time <= t, and the last is the tip at t."""
    _, tr = run
    assert "/paths/actual" in _growing_overrides(rrd)
    rows = animation_rows(tr)
    tip, _ = tip_pose(tr.robot, tr.xi[rows], tr.q[rows])
    t = fraction * float(tr.t[-1])
    shown = [points for time, points in _actual_path_rows(rrd) if time <= t + 1e-12]
    assert shown, "nothing drawn at the start"
    points = np.vstack(shown)
    # the time of each drawn point: that of the tip position it is
    distance = np.linalg.norm(points[:, None, :] - tip[None, :, :], axis=2)
    assert np.all(distance.min(axis=1) < 1e-6)
    when = tr.t[rows][distance.argmin(axis=1)]
    assert when.max() <= t + 1e-12
    last = np.flatnonzero(tr.t[rows] <= t + 1e-12)[-1]
    np.testing.assert_allclose(shown[-1][-1], tip[last], atol=1e-6)


@pytest.mark.parametrize(
    ("values", "top"),
    [([0.0, 0.391], 0.42), ([-38.6, 38.6], 43.3), ([0.0, 7.5e-4], 8.4e-4), ([-1.6, 1.2], 2.2)],
)
def test_a_plot_range_follows_its_data(values, top):
    """The range ends at a round value just past the data, not at the next power of ten."""
    lo, hi = nice_range(np.array(values))
    assert max(values) <= hi <= top
    assert lo <= min(min(values), 0.0) and (lo == 0.0 or -lo <= 1.1 * top)
    assert nice_range(np.array([np.nan])) is None and nice_range(np.zeros(3)) is None


@pytest.mark.parametrize(
    "values", [[0.0, 6.89], [0.0, 3.2], [0.0, 1.0], [-6.0, 6.0], [0.0, 0.02], [-1e-4, 4.5e-4]]
)
def test_a_plot_range_has_two_values_the_viewer_labels(values):
    """The viewer labels a y axis at multiples of a power of ten whose lines are not too
    close (at most 5.5 steps in a plot) and not at the top edge: 0 to 8.3 (det(J J^T) of
    trep_r_exact, 6.89) had lines at every 1, too close, and at 10, past the top: "0" was
    the only label.  Each range now holds two such values, and the data."""
    lo, hi = labelled_range(*nice_range(np.array(values)))
    assert lo <= min(values) and max(values) <= hi
    step = 10.0 ** math.ceil(math.log10((hi - lo) / 5.5))
    top = lo + 0.92 * (hi - lo)
    labelled = [k * step for k in range(math.ceil(lo / step - 1e-9), math.floor(top / step) + 1)]
    assert len(labelled) >= 2, (lo, hi, labelled)
    assert (hi - lo) <= 2.5 * (max(values) - min(min(values), 0.0))  # not framed on air


def test_plots_name_their_units_and_draw_the_limit_only_near_it(run):
    exp, tr = run
    units = plot_units(tr)
    assert units.base == ["mm"]
    assert units.det_JJt[1] == "m⁴" and units.det_Jvs[1] == "kg·m³"
    assert power_label(*units.det_JJt).startswith("10⁻")  # TREP-R: det(J Jᵀ) about 7e-4 m⁴
    values, names = deflection_limits(tr, exp)  # far from 5 cm: no line
    assert values.shape == (tr.t.shape[0], 0) and names == []
    near = _experiment(limits=Limits(max_deflection=1.5 * np.abs(tr.xi).max()))
    values, names = deflection_limits(tr, near)
    assert names and values.shape == (tr.t.shape[0], len(names))
    np.testing.assert_allclose(np.abs(values + (tr.xi - tr.dxi) * 1e3).max(axis=0),
                               near.limits.max_deflection * 1e3)  # fmt: skip


def test_the_orientation_error_is_plotted_for_a_pose_task():
    robot = Robot.from_urdf(URDF, ["base_x"], Task("tip", ("x", "rz")))
    q0 = np.deg2rad([139.0, -53.0, -60.0])
    kin = robot.kinematics(np.zeros(1), q0)
    path = TaskPath(robot.task, Hold(kin.p[:1], 6.0), OrientationHold(kin.R, 6.0))
    resolver = make_resolver("pinv", {})
    exp = Experiment(robot, path, resolver, 10.0, 10.0, q0, 0.2, Simulator(robot), name="x_rz")
    tr = simulate(exp)
    errors, names = tracking_errors(tr)
    assert errors.shape == (tr.t.shape[0], 2) and "orientation [mrad]" in names[1]
    np.testing.assert_allclose(errors[:, 1], tr.e_rot * 1e3)
    # the title gives each line's peak in its own unit, not one peak of mm and mrad mixed
    title = next(v.name for v in run_plot_views(tr, exp) if "Tracking" in str(v.name))
    position, orientation = (np.abs(c).max() for c in errors.T)
    assert str(title) == f"Tracking error, peak {position:.3g} mm, {orientation:.3g} mrad"


def test_dark_parts_are_lightened_and_the_camera_sees_the_base(run):
    """TREP-R's motors (15 % grey) read on the dark background; its beams hang 0.445 m down."""
    _, tr = run
    tree = rr.urdf.UrdfTree.from_file_path(tr.robot.source)
    chunks = robot_chunks(tree)
    for chunk in chunks:
        batch = chunk.to_record_batch()
        for name in (n for n in batch.schema.names if n.endswith(":colors")):
            for rgba in (c for row in batch.column(name).to_pylist() for c in row):
                rgb = np.array([(rgba >> 24) & 255, (rgba >> 16) & 255, (rgba >> 8) & 255])
                assert np.dot([0.2126, 0.7152, 0.0722], rgb) / 255 >= MIN_LUMINANCE - 0.01
    points = visual_points(chunks, tr.robot, tr.xi[0], tr.q[0])
    assert points[:, 2].min() == pytest.approx(-0.445, abs=1e-6)
    box = workspace_box(tr, _experiment())
    assert box[0][2] > -0.1  # the workspace itself: the arm's plane


def test_a_comparisons_plots_share_one_time_range_when_its_runs_end_apart(run):
    """A linked axis opens on each plot's own data (a diverged run's plot would end early):
    where runs end at different times, every plot is drawn from 0 to the duration."""
    from trep_pin.recording.comparison_plots import PlottedRun, comparison_plot_views, det_decades

    _, tr = run
    short = SimpleNamespace(
        **{
            k: getattr(tr, k)[: tr.t.size // 2]
            for k in ("t", "dxi", "e_track", "det_JJt", "det_Jvs")
        },  # fmt: skip
        robot=tr.robot,
        completed=False,
    )
    units = {"det_JJt": "m⁴", "det_Jvs": "kg·m³"}

    def links(trajectories):
        runs = [PlottedRun(f"r{i}", f"r{i}", t) for i, t in enumerate(trajectories)]
        containers, _ = comparison_plot_views(runs, 0.3, det_decades(trajectories), units)
        views = [v for c in containers for v in (c.contents if isinstance(c, rrb.Grid) else [c])]
        return {v.properties["TimeAxis"].link.as_arrow_array().to_pylist()[0] for v in views}

    assert links([tr, tr]) == {rrb.components.LinkAxis.LinkToGlobal.value}
    assert links([tr, short]) == {rrb.components.LinkAxis.Independent.value}


def test_a_comparisons_run_panels_name_the_run_and_its_status_first(run):
    """A narrow panel cuts its title's end: 'Δξ [mm] peak 50.1: trep_r_pinv (diverged a▸'
    hid the divergence; the run and its status now come first, the peak after."""
    from trep_pin.recording.comparison_plots import PlottedRun, comparison_plot_views, det_decades

    _, tr = run
    units = {"det_JJt": "m⁴", "det_Jvs": "kg·m³"}
    runs = [PlottedRun("a (diverged at 0.15 s)", "a", tr), PlottedRun("b", "b", tr)]
    containers, _ = comparison_plot_views(runs, 0.3, det_decades([tr, tr]), units)
    names = [str(v.name) for c in containers if isinstance(c, rrb.Grid) for v in c.contents]
    peak = f"{np.abs(tr.dxi).max() * 1e3:.3g}"
    assert names[0] == f"a (diverged at 0.15 s): Δξ peak {peak} mm"
    assert names[2].startswith("a (diverged at 0.15 s): ‖e_p‖ peak ")
    assert names[1].startswith("b: Δξ peak ")


def test_a_link_and_a_joint_of_one_name_are_drawn_at_the_link(run, tmp_path):
    """A fixed joint named after its child link (the Z1's ``gripperStator``) gives two frames
    of one name; the visuals and the comparison's shared meshes take the link's.  The same
    TREP-R with the joint ``tip_mount`` renamed ``tip`` frames and records as the original."""
    from trep_pin.recording import RecordedRun, write_comparison_recording

    _, tr = run
    urdf = tmp_path / "trep_r_tip.urdf"
    urdf.write_text(URDF.read_text().replace('<joint name="tip_mount"', '<joint name="tip"'))
    exp = _experiment(urdf=urdf)
    robot = exp.robot
    assert [f.type for f in robot.model.frames if f.name == "tip"] == [
        pin.FrameType.FIXED_JOINT, pin.FrameType.BODY
    ]  # fmt: skip
    chunks = robot_chunks(rr.urdf.UrdfTree.from_file_path(urdf))
    np.testing.assert_allclose(
        visual_points(chunks, robot, tr.xi[0], tr.q[0]),
        visual_points(robot_chunks(rr.urdf.UrdfTree.from_file_path(URDF)), tr.robot, tr.xi[0],
                      tr.q[0]),
    )  # fmt: skip
    renamed = simulate(exp)
    write_recording(tmp_path / "recording.rrd", renamed, exp)
    runs = [RecordedRun("a", "a", renamed, exp), RecordedRun("b", "b", renamed, exp)]
    write_comparison_recording(tmp_path / "comparison.rrd", runs, name="tip")
    assert (tmp_path / "comparison.rrd").stat().st_size > 0


def test_a_two_coordinate_bases_peak_is_the_summarys_norm(tmp_path):
    """The planar 4R's base deflects along x and y: the status tab gave the peaks per
    coordinate only (1 mm, 0.808 mm) where the summary's max |Δξ| is the norm's (1.26 mm)."""
    from trep_pin.metrics import summarize

    exp = build_experiment(
        load_recipe(RECIPES / "planar_4r_pinv_sc.yaml").with_overrides({"simulation.duration": 0.3})
    )
    tr = simulate(exp)
    path = tmp_path / "p4r.rrd"
    write_recording(path, tr, exp)
    texts = [
        v
        for chunk in rr.chunk.RrdReader(path).store().stream().to_chunks()
        if str(chunk.entity_path) == "/docs/status"
        for v in chunk.to_record_batch().column("TextDocument:text").to_pylist()
    ]
    norm = summarize(tr).max_abs_xi * 1e3
    per = np.max(np.abs(tr.dxi), axis=0) * 1e3
    assert norm > per.max()  # the norm is not a coordinate's peak
    assert any(f"max |Δξ|: {norm:.3g} mm (the norm; per coordinate: base_x {per[0]:.3g} mm" in str(t)
               for t in texts), texts  # fmt: skip


def test_a_diagnostic_without_a_value_is_named_not_drawn_empty(run):
    """TALOS's pinv_sc (the projector form) has no scalar b_b: its series was all nan, an
    empty line under a legend entry; the view's title names it instead."""
    from trep_pin.recording.run_plots import diagnostics_view

    exp, tr = run
    nan = np.full(tr.t.shape, np.nan)
    empty = SimpleNamespace(diagnostics={"b_b": nan, "limit_scale": np.ones(tr.t.shape)})
    view = diagnostics_view(empty, exp)
    assert str(view.name) == "Resolver diagnostics (b_b: no value in this run)"
    assert str(diagnostics_view(tr, exp).name) == "Resolver diagnostics"  # b_b has values


def test_a_legend_raises_the_top_only_over_data_and_a_taller_plot_labels_closer_values():
    """The joint velocities' legend raised the top though the run ended at rest below it,
    and the range so raised went past what a stacked plot labels, to 0 and 10: the data in
    its lower third.  Raised only where the last fifth of the rows reaches the legend's
    corner; the plot 1.6 times as tall labels the steps of 1 over -2.2 to 4.2."""
    from trep_pin.recording.series import y_axis

    t = np.linspace(0.0, 8.0, 8001)
    rest = np.c_[3.1 * np.sin(3 * t) * (t < 6), -1.5 * np.sin(t) * (t < 6), 0 * t]
    grows = np.c_[np.sin(5 * t) * np.exp(t / 2) / 30, 0 * t, 0 * t]

    def span(axis):
        return axis.range.as_arrow_array().to_pylist()[0]

    lo, hi = span(y_axis(rest, max_steps=8, legend=3, height=1.6))
    assert -5 < lo and hi < 5  # not raised (it would be past 7), labelled at every 1
    lo, hi = span(y_axis(grows, max_steps=8, legend=3, height=1.6))
    assert hi > 1.5 * np.abs(grows).max()  # raised over the growing end
    lo, hi = span(y_axis(rest, max_steps=8, legend=3))  # as short as the others: to 10
    assert lo <= -10 or hi >= 10


def test_a_diagnostic_named_with_blanks_is_one_plot_without_a_warning(run, tmp_path, capfd):
    """A diagnostic 'a b,c' made the entity path /plots/diagnostics/a b,c, which Rerun
    escaped with a coloured WARN line on the terminal; its name is escaped first."""
    import copy

    exp, tr = run
    named = copy.copy(tr)
    named.diagnostics = {"a b,c": np.ones(tr.t.shape)}
    path = tmp_path / "named.rrd"
    capfd.readouterr()
    write_recording(path, named, exp)
    assert "WARN" not in capfd.readouterr().err
    rows, static, _ = _temporal_rows(path)
    assert rows.get("/plots/diagnostics/a\\ b\\,c") == tr.t.shape[0]
