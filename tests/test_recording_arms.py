"""Recordings of real arms: locked joints drawn at their values, framing at arm size.

The Panda of example-robot-data (skipped where it is not installed) has its
two finger joints locked at 0.02 m (``robot.locked_joints`` of
``recipes/panda_pinv_sc.yaml``): no joints of the Pinocchio model, but still
prismatic joints of the URDF that the recording draws.
"""

from __future__ import annotations

import hashlib
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from conftest import PANDA_URI, ROOT, rerun_cli, robot_data_file

from trep_pin.recipe import build_experiment, load_recipe
from trep_pin.recording import RecordedRun, write_comparison_recording, write_recording
from trep_pin.recording.framing import frame_axes_length, is_flat, workspace_box
from trep_pin.recording.stream import animation_rows
from trep_pin.run import simulate

FINGERS = {"panda_finger_joint1": "panda_leftfinger", "panda_finger_joint2": "panda_rightfinger"}
OPENING = 0.02  # [m], each finger (the recipe's robot.locked_joints)


@pytest.fixture(scope="module")
def panda():
    """50 ms of the Panda recipe: (experiment, trajectory)."""
    robot_data_file(PANDA_URI)
    recipe = load_recipe(ROOT / "recipes" / "panda_pinv_sc.yaml")
    exp = build_experiment(recipe.with_overrides({"simulation.duration": 0.05}))
    assert exp.robot.locked_joints == dict.fromkeys(FINGERS, OPENING)
    return exp, simulate(exp)


@pytest.fixture(scope="module")
def single(panda, tmp_path_factory) -> Path:
    exp, tr = panda
    path = tmp_path_factory.mktemp("panda") / "recording.rrd"
    write_recording(path, tr, exp)
    return path


@pytest.fixture(scope="module")
def multi(panda, tmp_path_factory) -> Path:
    exp, tr = panda
    path = tmp_path_factory.mktemp("panda_compare") / "comparison.rrd"
    runs = [RecordedRun("first", "a", tr, exp), RecordedRun("second", "b", tr, exp)]
    write_comparison_recording(path, runs, name="panda")
    return path


def _transforms(path: Path) -> dict[str, list[tuple[str, bool, list, list]]]:
    """Per child frame: (entity, static, translation, parent frame) of each logged row."""
    out: dict[str, list] = {}
    for chunk in rr.chunk.RrdReader(path).store().stream().to_chunks():
        batch = chunk.to_record_batch()
        if "Transform3D:child_frame" not in batch.schema.names:
            continue
        columns = (
            batch.column(f"Transform3D:{name}").to_pylist()
            for name in ("child_frame", "translation", "parent_frame")
        )
        for child, translation, parent in zip(*columns):
            row = (str(chunk.entity_path), chunk.is_static, translation[0], parent[0])
            out.setdefault(child[0], []).append(row)
    return out


def _static_chunks(path: Path, entity: str) -> int:
    chunks = rr.chunk.RrdReader(path).store().stream().to_chunks()
    return sum(1 for c in chunks if str(c.entity_path) == entity and c.is_static)


def _check_fingers(path: Path, urdf: Path, prefix: str, entity: str) -> None:
    """Each finger: one static row on ``entity``, opened by OPENING along its joint axis."""
    tree = rr.urdf.UrdfTree.from_file_path(urdf)
    transforms = _transforms(path)
    for joint_name, link in FINGERS.items():
        joint = tree.get_joint_by_name(joint_name)
        ((where, static, translation, parent),) = transforms[f"{prefix}{link}"]
        assert (where, static, parent) == (entity, True, f"{prefix}panda_hand")
        moved = np.asarray(translation) - np.asarray(joint.origin_xyz)
        np.testing.assert_allclose(moved, OPENING * np.asarray(joint.axis), atol=1e-7)
        assert np.linalg.norm(moved) == pytest.approx(OPENING, abs=1e-7)
    # one chunk, and no child frame given statically on two entities (a viewer error)
    assert _static_chunks(path, entity) == 1
    for child, rows in transforms.items():
        assert len({e for e, static, _, _ in rows if static}) <= 1, child


def test_single_recording_draws_the_locked_fingers_open(panda, single):
    exp, tr = panda
    _check_fingers(single, exp.robot.source, "", "/tf_static")
    # the moving joints go on /tf only, the locked ones never do
    transforms = _transforms(single)
    frames = len(animation_rows(tr))
    moving = [e for rows in transforms.values() for e, static, _, _ in rows if not static]
    assert set(moving) == {"/tf"} and len(moving) == (tr.robot.k + tr.robot.n) * frames
    res = subprocess.run([rerun_cli(), "rrd", "verify", str(single)], capture_output=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_multi_recording_draws_the_locked_fingers_open(panda, multi):
    exp, _ = panda
    for key in ("a", "b"):
        _check_fingers(multi, exp.robot.source, f"{key}/", f"/runs/{key}/tf_static")
    res = subprocess.run([rerun_cli(), "rrd", "verify", str(multi)], capture_output=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_other_static_transforms_are_the_sdks(panda, single):
    """Only the locked joints differ from the Rerun SDK's own static transforms."""
    exp, _ = panda
    tree = rr.urdf.UrdfTree.from_file_path(exp.robot.source)
    (sdk,) = [c for c in tree.stream().to_chunks() if str(c.entity_path) == "/tf_static"]
    batch = sdk.to_record_batch()
    expected = dict(
        zip(
            [f[0] for f in batch.column("Transform3D:child_frame").to_pylist()],
            [t[0] for t in batch.column("Transform3D:translation").to_pylist()],
        )
    )
    drawn = {
        child: rows[0][2]
        for child, rows in _transforms(single).items()
        if any(e == "/tf_static" for e, *_ in rows)
    }
    assert drawn.keys() == expected.keys()
    differ = {c for c in drawn if not np.allclose(drawn[c], expected[c], atol=1e-12)}
    assert differ == set(FINGERS.values())


def test_framing_suits_an_arm_of_a_metre(panda):
    exp, tr = panda
    box = workspace_box(tr, exp)
    size = float(np.max(box[1] - box[0]))
    assert 0.5 < size < 1.2  # [m]
    assert not is_flat(box)  # seen from the side, not from above
    assert frame_axes_length(box) == pytest.approx(0.1 * size)


def _mesh_blobs(path: Path) -> list[tuple[str, str]]:
    """(entity, sha1 of the bytes) of every mesh file the recording holds."""
    out = []
    for chunk in rr.chunk.RrdReader(path).store().stream().to_chunks():
        batch = chunk.to_record_batch()
        if "Asset3D:blob" in batch.schema.names:
            for blob in batch.column("Asset3D:blob").to_pylist():
                out.append((str(chunk.entity_path), hashlib.sha1(bytes(blob[0])).hexdigest()))
    return out


def test_a_comparison_holds_each_mesh_file_once(panda, multi):
    """Two Pandas: each visual mesh file of the URDF once (the two fingers share one)."""
    exp, tr = panda
    root = ET.parse(exp.robot.source).getroot()
    files = {m.get("filename") for m in root.iterfind("link/visual/geometry/mesh")}
    blobs = _mesh_blobs(multi)
    assert len({h for _, h in blobs}) == len(blobs) == len(files) >= 10
    assert all(entity.startswith("/meshes/") for entity, _ in blobs)
    # one instance per robot and link, at each animation row
    store = rr.chunk.RrdReader(multi).store()
    for chunk in store.stream().to_chunks():
        if str(chunk.entity_path).startswith("/meshes/") and not chunk.is_static:
            poses = chunk.to_record_batch().column("InstancePoses3D:translations").to_pylist()
            assert {len(p) for p in poses} <= {2, 4}  # the fingers' mesh: 2 links x 2 robots
    assert len(_mesh_blobs(multi)) < len(_mesh_blobs_of_sdk(exp.robot.source))


def _mesh_blobs_of_sdk(urdf: Path) -> list:
    """The mesh files the Rerun SDK logs for one copy of the URDF (visual and collision)."""
    chunks = rr.urdf.UrdfTree.from_file_path(urdf).stream().to_chunks()
    return [c for c in chunks if "Asset3D:blob" in c.to_record_batch().schema.names]


def test_the_comparison_instances_stand_where_the_single_recording_draws_the_links(panda, multi):
    """The instance of a link's mesh is at the link's pose (forward kinematics) in the scene."""
    exp, tr = panda
    import pinocchio as pin

    model, data = exp.robot.model, exp.robot.model.createData()
    pin.framesForwardKinematics(model, data, exp.robot.full_q(tr.xi[0], tr.q[0]))
    link7 = data.oMf[model.getFrameId("panda_link7")].translation
    for chunk in rr.chunk.RrdReader(multi).store().stream().to_chunks():
        if str(chunk.entity_path).endswith("_panda_link7") and not chunk.is_static:
            first = np.array(chunk.to_record_batch().column("InstancePoses3D:translations")
                             .to_pylist()[0])  # fmt: skip
            break
    else:
        raise AssertionError("no instances of panda_link7's mesh")
    # robot "a" at the scene's origin offset, "b" beside it along x: the same y and z
    np.testing.assert_allclose(first[:, 1:], np.tile(link7[1:], (2, 1)), atol=1e-6)
    assert first[1, 0] > first[0, 0]


def test_a_urdf_naming_package_meshes_is_drawn_from_a_copy_with_their_paths():
    """Rerun finds ``package://`` meshes only through ``ROS_PACKAGE_PATH``: a URDF used
    without a mount (TALOS's, whose torso joints are the base) is drawn from a copy with
    each mesh at its absolute path, written once; the mounted URDFs, TREP-R's as they are."""
    from trep_pin.composition import cache_dir
    from trep_pin.recording.geometry import drawn_urdf

    path = robot_data_file(PANDA_URI)  # its meshes: package://example-robot-data/...
    drawn = drawn_urdf(path)
    assert drawn.parent == cache_dir() and drawn.name.startswith("panda-drawn-")
    meshes = [m.get("filename") for m in ET.parse(drawn).getroot().iter("mesh")]
    assert len(meshes) >= 20
    assert all(Path(m).is_absolute() and Path(m).is_file() for m in meshes)
    names = [ln.get("name") for ln in ET.parse(path).getroot().iter("link")]
    assert [ln.get("name") for ln in ET.parse(drawn).getroot().iter("link")] == names
    assert drawn_urdf(path) == drawn and drawn_urdf(drawn) == drawn
    trep_r = ROOT / "robots" / "trep_r.urdf"
    assert drawn_urdf(trep_r) == trep_r
