"""Collada meshes the Rerun viewer would not draw as they mean, converted to GLB (trep_pin.collada).

Hand-written files, one trait each (a node placed by reference, a ``Y_UP``
tag, a unit other than the metre, polygons, a tag written by MeshLab): the
GLB holds the file's triangles as the Collada specification places them, in
metres, z up, computed here from the numbers written into the file and
checked against pycollada's and trimesh's own reading of the file.  Then
the survey: every mesh file of the example-robot-data arms, once composed,
is one the viewer draws as it is.
"""

from __future__ import annotations

import os
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh
from conftest import robot_data_file
from lxml import etree

from trep_pin.collada import convert, drawable, read_collada, up_axis_rotation, viewer_problems
from trep_pin.composition import cache_dir, compose
from trep_pin.mount import Mount

# pycollada (read here as trimesh reads a Collada file) still builds numpy.matrix objects
pytestmark = pytest.mark.filterwarnings("ignore::PendingDeprecationWarning")

#: A box 0.1 x 0.2 x 0.6 [m] standing on z = 0 at (0.3, 0, 0): every axis tells apart.
BOX = np.array([[x, y, z] for x in (0.25, 0.35) for y in (-0.1, 0.1) for z in (0.0, 0.6)])
#: Its faces, outward normals (corners counterclockwise seen from outside).
FACES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])  # fmt: skip
#: The same box as quadrilaterals.
QUADS = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4],
                  [1, 5, 7, 3]])  # fmt: skip
#: A node transform: 90° about z, then 1 m along x [m].
MATRIX = np.array([[0.0, -1.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0],
                   [0.0, 0.0, 0.0, 1.0]])  # fmt: skip


def collada_text(vertices, faces=FACES, *, up="Z_UP", unit=None, tool=None, primitive="triangles",
                 by_reference=False, matrix=None, colour=(0.8, 0.4, 0.2, 1.0),
                 version="1.4.1") -> str:  # fmt: skip
    """A Collada document of one geometry, placed by one node of the visual scene."""
    asset = "<created>2020-01-01T00:00:00</created><modified>2020-01-01T00:00:00</modified>"
    if tool is not None:
        asset = f"<contributor><authoring_tool>{tool}</authoring_tool></contributor>" + asset
    if unit is not None:
        asset += f'<unit name="u" meter="{unit}"/>'
    asset += f"<up_axis>{up}</up_axis>"
    faces = np.asarray(faces)
    inp = '<input semantic="VERTEX" source="#g-v" offset="0"/>'
    flat = " ".join(map(str, faces.ravel()))
    if primitive == "triangles":
        prims = f'<triangles material="red" count="{len(faces)}">{inp}<p>{flat}</p></triangles>'
    elif primitive == "polylist":
        counts = " ".join([str(faces.shape[1])] * len(faces))
        prims = (f'<polylist material="red" count="{len(faces)}">{inp}<vcount>{counts}</vcount>'
                 f"<p>{flat}</p></polylist>")  # fmt: skip
    else:  # polygons
        ps = "".join(f"<p>{' '.join(map(str, f))}</p>" for f in faces)
        prims = f'<polygons material="red" count="{len(faces)}">{inp}{ps}</polygons>'
    inst = ('<instance_geometry url="#g"><bind_material><technique_common><instance_material '
            'symbol="red" target="#red-material"/></technique_common></bind_material>'
            "</instance_geometry>")  # fmt: skip
    numbers = " ".join(f"{x:.17g}" for x in np.ravel(matrix)) if matrix is not None else ""
    place = f"<matrix>{numbers}</matrix>" if matrix is not None else ""
    library = ""
    if by_reference:
        library = f'<library_nodes><node id="part" name="part">{inst}</node></library_nodes>'
        inst = '<instance_node url="#part"/>'
    positions = " ".join(f"{x:.17g}" for x in np.ravel(vertices))
    r, g, b, a = colour
    return f"""<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="{version}">
  <asset>{asset}</asset>
  <library_effects><effect id="red-effect"><profile_COMMON><technique sid="common"><lambert>
    <diffuse><color>{r} {g} {b} {a}</color></diffuse></lambert></technique></profile_COMMON>
  </effect></library_effects>
  <library_materials><material id="red-material"><instance_effect url="#red-effect"/></material>
  </library_materials>
  <library_geometries><geometry id="g" name="g"><mesh>
    <source id="g-p"><float_array id="g-p-a" count="{np.size(vertices)}">{positions}</float_array>
      <technique_common><accessor source="#g-p-a" count="{len(vertices)}" stride="3">
        <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
      </accessor></technique_common></source>
    <vertices id="g-v"><input semantic="POSITION" source="#g-p"/></vertices>
    {prims}
  </mesh></geometry></library_geometries>
  {library}
  <library_visual_scenes><visual_scene id="s"><node id="n" name="n">{place}{inst}</node>
  </visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
"""


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def triangles(vertices, faces) -> np.ndarray:
    """The triangles as corners (m, 3, 3) [m], each turned to start at its least corner
    (winding kept), sorted: equal for equal surfaces whatever the vertex numbering."""
    corners = np.round(np.asarray(vertices, dtype=float)[np.asarray(faces)], 6) + 0.0
    turned = []
    for tri in corners:
        first = min(range(3), key=lambda i: tuple(tri[i]))
        turned.append(np.roll(tri, -first, axis=0))
    turned = np.array(turned)
    return turned[np.lexsort(turned.reshape(len(turned), -1).T[::-1])]


def glb_triangles(path: Path) -> np.ndarray:
    mesh = trimesh.load(path, force="mesh")
    return triangles(mesh.vertices, mesh.faces)


def pycollada_triangles(path: Path) -> np.ndarray:
    """The file's triangles as pycollada places them (node transforms; no unit, no up axis)."""
    import collada

    doc = collada.Collada(str(path))
    out = []
    for geometry in doc.scene.objects("geometry"):
        for prim in geometry.primitives():
            if not isinstance(prim, collada.triangleset.BoundTriangleSet):
                prim = prim.triangleset()
            out.append(prim.vertex[prim.vertex_index].reshape(-1, 3))
    corners = np.concatenate(out)
    return triangles(corners, np.arange(len(corners)).reshape(-1, 3))


def trimesh_triangles(path: Path) -> np.ndarray:
    """The file's triangles as trimesh (yourdfpy's loader) reads it: no unit, no up axis."""
    mesh = trimesh.load(path, force="mesh")
    return triangles(mesh.vertices, mesh.faces)


# ------------------------------------------------------------------ one trait each
def test_a_node_placed_by_reference_is_drawn_where_its_instance_puts_it(tmp_path):
    """<instance_geometry> inside <library_nodes>, placed by <instance_node> under a moved node:
    the viewer leaves it out without a word; the GLB has it at MATRIX · BOX."""
    dae = write(tmp_path / "part.dae", collada_text(BOX, by_reference=True, matrix=MATRIX))
    assert viewer_problems(dae) == ("<instance_node>",)
    glb = drawable(dae, tmp_path / "converted")
    assert glb.suffix == ".glb" and glb.parent == tmp_path / "converted"
    placed = BOX @ MATRIX[:3, :3].T + MATRIX[:3, 3]
    expected = triangles(placed, FACES)
    np.testing.assert_allclose(glb_triangles(glb), expected, atol=1e-6)
    np.testing.assert_allclose(pycollada_triangles(dae), expected, atol=1e-6)


def test_a_y_up_file_stands_up(tmp_path):
    """A Y_UP file whose box stands along +y: the GLB's stands along +z, (x, y, z) -> (x, -z, y)."""
    lying = BOX[:, [0, 2, 1]] * [1.0, 1.0, -1.0]  # the box with its height along +y
    dae = write(tmp_path / "y_up.dae", collada_text(lying, up="Y_UP"))
    assert viewer_problems(dae) == ()  # the viewer reads this tag itself
    expected = triangles(BOX, FACES)
    np.testing.assert_allclose(glb_triangles(convert(dae, tmp_path)), expected, atol=1e-6)
    R = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    read = trimesh.load(dae, force="mesh")  # trimesh reads the numbers, not the tag
    np.testing.assert_allclose(triangles(read.vertices @ R.T, read.faces), expected, atol=1e-6)
    np.testing.assert_array_equal(up_axis_rotation("Y_UP"), R)


def test_the_up_axis_meshlab_writes_is_not_read(tmp_path):
    """MeshLab writes Y_UP whatever its data: a box standing along z stays so (the viewer
    would lay it on its side)."""
    dae = write(tmp_path / "meshlab.dae", collada_text(BOX, up="Y_UP", tool="VCGLib | MeshLab"))
    assert viewer_problems(dae) == ("Y_UP written by VCGLib | MeshLab",)
    expected = triangles(BOX, FACES)
    np.testing.assert_allclose(glb_triangles(drawable(dae, tmp_path)), expected, atol=1e-6)
    np.testing.assert_allclose(trimesh_triangles(dae), expected, atol=1e-6)
    np.testing.assert_array_equal(up_axis_rotation("Y_UP", ["VCGLib | MeshLab"]), np.eye(3))


@pytest.mark.parametrize("unit", [0.001, 0.0254])
def test_a_unit_other_than_the_metre_is_read(tmp_path, unit):
    """A file in millimetres (inches): the GLB in metres, the file's numbers times the unit."""
    dae = write(tmp_path / "mm.dae", collada_text(BOX / unit, unit=unit, up="Y_UP"))
    assert viewer_problems(dae) == (f"unit {unit} m",)
    R = up_axis_rotation("Y_UP")
    read = trimesh.load(dae, force="mesh")  # in the file's unit, its own axes
    expected = triangles(unit * read.vertices @ R.T, read.faces)
    np.testing.assert_allclose(glb_triangles(drawable(dae, tmp_path)), expected, atol=1e-6)
    np.testing.assert_allclose(expected, triangles(BOX @ R.T, FACES), atol=1e-6)


@pytest.mark.parametrize("primitive", ["polylist", "polygons"])
def test_polygons_become_triangles(tmp_path, primitive):
    """Quadrilaterals (<polylist> is left out by the viewer, <polygons> stops it): the GLB is
    the same closed box, its volume and area, outward faces."""
    dae = write(tmp_path / f"{primitive}.dae", collada_text(BOX, QUADS, primitive=primitive))
    assert viewer_problems(dae) == (f"<{primitive}>",)
    mesh = trimesh.load(drawable(dae, tmp_path), force="mesh")
    assert len(mesh.faces) == 12 and mesh.is_watertight
    assert mesh.volume == pytest.approx(0.1 * 0.2 * 0.6)  # positive: faces point outward
    assert mesh.area == pytest.approx(2 * (0.02 + 0.06 + 0.12))
    np.testing.assert_allclose(np.unique(mesh.vertices.round(6), axis=0), np.unique(BOX, axis=0))
    np.testing.assert_allclose(pycollada_triangles(dae), glb_triangles(drawable(dae, tmp_path)))


def test_the_materials_diffuse_colour_is_kept(tmp_path):
    dae = write(tmp_path / "red.dae", collada_text(BOX, primitive="polylist"))
    mesh = trimesh.load(convert(dae, tmp_path), force="mesh")
    np.testing.assert_array_equal(mesh.visual.material.baseColorFactor, [204, 102, 51, 255])


def test_an_old_version_is_converted(tmp_path):
    """COLLADA 1.4.0 (the ASR two-DoF arm's files): the viewer refuses the file."""
    dae = write(tmp_path / "old.dae", collada_text(BOX, version="1.4.0"))
    assert viewer_problems(dae) == ("version 1.4.0",)
    np.testing.assert_allclose(glb_triangles(drawable(dae, tmp_path)), triangles(BOX, FACES))


def test_a_file_the_viewer_draws_is_kept(tmp_path):
    for dae in (
        write(tmp_path / "z_up.dae", collada_text(BOX)),
        write(tmp_path / "y_up.dae", collada_text(BOX, up="Y_UP", tool="Blender 4.1")),
        write(tmp_path / "nested.dae", collada_text(BOX, matrix=MATRIX, unit=1.0)),
    ):
        assert viewer_problems(dae) == ()
        assert drawable(dae, tmp_path / "converted") == dae
    stl = tmp_path / "box.stl"
    trimesh.Trimesh(BOX, FACES).export(stl)
    assert viewer_problems(stl) == () and drawable(stl, tmp_path) == stl
    assert not (tmp_path / "converted").exists()


def test_a_conversion_is_done_once_per_file_content(tmp_path):
    dae = write(tmp_path / "part.dae", collada_text(BOX, by_reference=True))
    first = convert(dae, tmp_path / "out")
    stamp = first.stat().st_mtime_ns
    assert convert(dae, tmp_path / "out") == first and first.stat().st_mtime_ns == stamp
    write(dae, collada_text(BOX * 2.0, by_reference=True))
    second = convert(dae, tmp_path / "out")
    assert second != first and second.name.startswith("part-")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted([first.name, second.name])


def test_a_file_that_cannot_be_read_is_kept_with_a_warning(tmp_path):
    dae = write(tmp_path / "broken.dae", collada_text(BOX, primitive="polylist")[:-200])
    with pytest.warns(UserWarning, match="not converted for the viewer"):
        assert drawable(dae, tmp_path) == dae


def test_read_collada_leaves_out_lines(tmp_path):
    text = collada_text(BOX).replace(
        "</triangles>",
        '</triangles><lines count="1"><input semantic="VERTEX" source="#g-v" offset="0"/>'
        "<p>0 1</p></lines>",
    )
    scene = read_collada(write(tmp_path / "lines.dae", text))
    assert [len(g.faces) for g in scene.geometry.values()] == [12]


# ------------------------------------------------------------------ composition
def test_the_composed_urdf_names_the_converted_files(tmp_path, monkeypatch):
    """Visual and collision: the composed URDF names the GLB in cache_dir("meshes"); a file
    the viewer draws keeps its own path."""
    monkeypatch.setenv("TREP_PIN_CACHE", str(tmp_path / "cache"))
    write(tmp_path / "polylist.dae", collada_text(BOX, QUADS, primitive="polylist"))
    write(tmp_path / "plain.dae", collada_text(BOX))
    urdf = write(tmp_path / "arm.urdf", """<robot name="arm">
      <link name="a"><visual><geometry><mesh filename="polylist.dae"/></geometry></visual>
        <collision><geometry><mesh filename="polylist.dae"/></geometry></collision>
        <inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/>
        </inertial></link>
      <link name="b"><visual><geometry><mesh filename="plain.dae" scale="2 2 2"/></geometry></visual>
        <inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/>
        </inertial></link>
      <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    </robot>""")  # fmt: skip
    composition = compose(urdf, Mount(("x",), stiffness=100.0, damping=1.0, mass=1.0, inertia=0.1))
    root = ET.fromstring(composition.xml.encode())
    link_a = root.find("link[@name='a']")
    (glb,) = {m.get("filename") for m in link_a.iterfind("*/geometry/mesh")}
    assert Path(glb).parent == cache_dir("meshes") and Path(glb).name.startswith("polylist-")
    assert Path(glb).is_file() and len(list(cache_dir("meshes").iterdir())) == 1
    plain = root.find("link[@name='b']/visual/geometry/mesh")
    assert plain.get("filename") == str((tmp_path / "plain.dae").resolve())
    assert [float(x) for x in plain.get("scale").split()] == [2.0, 2.0, 2.0]
    assert cache_dir("meshes").parent == cache_dir().parent == tmp_path / "cache"


# ------------------------------------------------------------------ the survey
ERD = "package://example-robot-data/robots/"
#: The arms of example-robot-data 6.0 trep-pin mounts (fixed-base manipulators; the UR
#: and Panda variants share these URDFs' meshes).
ARMS = {
    "panda": "panda_description/urdf/panda.urdf",
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "z1": "z1_description/urdf/z1.urdf",
    "so100": "so_arm_description/urdf/so100.urdf",
    "so101": "so_arm_description/urdf/so101.urdf",
    "talos_left_arm": "talos_data/robots/talos_left_arm.urdf",
    "asr_twodof": "asr_twodof_description/urdf/TwoDofs.urdf",
    "double_pendulum": "double_pendulum_description/urdf/double_pendulum.urdf",
    "finger_edu": "finger_edu_description/robots/finger_edu.urdf",
    "baxter": "baxter_description/urdf/baxter.urdf",
    "borinot": "borinot_description/urdf/borinot_flying_arm_2.urdf",
    "hextilt": "hextilt_description/urdf/hextilt_flying_arm_5.urdf",
}
#: Formats the viewer reads whole.
DRAWN = {".stl", ".obj", ".glb", ".gltf"}


def drawn_as_is(path: Path) -> list[str]:
    """Why the viewer (Rerun 0.47) would not draw a Collada file as it means, parsed in
    full (the module reads its text only): empty when it would."""
    root = etree.parse(str(path)).getroot()
    ns = {"c": root.nsmap.get(None, "")}
    why = []
    if root.get("version") != "1.4.1":
        why.append("version")
    for tag in ("polylist", "polygons", "tristrips", "trifans", "instance_node"):
        if root.find(f".//c:{tag}", ns) is not None:
            why.append(tag)
    unit = root.find("c:asset/c:unit", ns)
    if unit is not None and float(unit.get("meter", "1")) != 1.0:
        why.append("unit")
    up = root.findtext("c:asset/c:up_axis", "Z_UP", ns).strip()
    tools = [t.text or "" for t in root.iterfind(".//c:authoring_tool", ns)]
    if up != "Z_UP" and any("VCGLib" in t for t in tools):
        why.append("up axis")
    return why


@pytest.fixture(scope="module")
def composed():
    """Each arm composed once on a small base: {arm: its composed URDF's XML root}."""
    base = Mount(("x",), stiffness=2e4, damping=10.0, mass=5.0, inertia=0.05)
    out = {}
    for arm, file in ARMS.items():
        path = robot_data_file(ERD + file)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # renamed links (Baxter's base)
            out[arm] = ET.fromstring(compose(path, base).xml.encode())
    return out


@pytest.mark.parametrize("arm", list(ARMS))
def test_every_mesh_of_a_mounted_arm_is_one_the_viewer_draws(composed, arm):
    files = {m.get("filename") for m in composed[arm].iter("mesh")}
    assert files
    for name in files:
        path = Path(name)
        assert path.is_absolute() and path.is_file(), name
        assert path.suffix.lower() in DRAWN | {".dae"}, name
        if path.suffix.lower() == ".dae":
            assert drawn_as_is(path) == [], name
        assert os.path.getsize(path) > 0


def test_baxter_stands_on_its_pedestal(composed):
    """Baxter's torso (MeshLab, tagged Y_UP, z-up vertices) stands 0.94 m tall above its
    pedestal (polylist), as its URDF places both, and as its arms are mounted on it."""

    def extent(link: str) -> np.ndarray:
        mesh = composed["baxter"].find(f"link[@name='{link}']/visual/geometry/mesh")
        assert mesh.get("filename").endswith(".glb")
        vertices = trimesh.load(mesh.get("filename"), force="mesh").vertices
        return np.array([vertices.min(axis=0), vertices.max(axis=0)])

    torso, pedestal = extent("torso"), extent("pedestal")
    np.testing.assert_allclose(torso[:, 2], [-0.062, 0.875], atol=2e-3)  # [m], z
    np.testing.assert_allclose(pedestal[:, 2], [-0.924, -0.058], atol=2e-3)
    assert pedestal[1, 2] <= torso[0, 2] + 0.01  # the torso on top of it
