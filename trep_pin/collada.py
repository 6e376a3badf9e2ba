r"""Collada meshes the Rerun viewer would not draw as the file means, converted to GLB.

The viewer (Rerun 0.47) reads a subset of Collada (``.dae``), as a file
logged to it with ``rr.Asset3D`` shows:

* only ``<triangles>``: a geometry of ``<polylist>`` is left out (the viewer
  warns ``<instance_geometry> references unknown geometry``), ``<polygons>``
  stops the file (``unexpected element polygons``); ``<tristrips>`` and
  ``<trifans>`` are not read either;
* only version 1.4.1 (``Unsupported COLLADA version`` for 1.4.0);
* no ``<instance_node>``: a node of ``<library_nodes>`` placed by reference
  is not drawn, without a word;
* ``<unit meter="...">`` is not read: a file in millimetres is drawn a
  thousand times too large;
* ``<up_axis>`` is read: a ``Y_UP`` file is turned by +90° about x, so that
  its +y is up (``X_UP``: file (x, y, z) -> (-y, -z, x)), as the Collada
  specification says.

Up axis.  The tools a URDF is drawn with disagree about the tag: the Rerun
viewer and assimp by default honour it; RViz ignores it (it sets assimp's
``AI_CONFIG_IMPORT_COLLADA_IGNORE_UP_DIRECTION``), as do Pinocchio's mesh
loader (coal, which skips assimp's root transform) and trimesh (so yourdfpy);
MuJoCo reads no Collada at all.  Neither choice is right for every file:
iCub's ``Y_UP`` files (example-robot-data) have y-up vertices, its links are
assembled only with the tag honoured; but MeshLab's exporter (VCGLib) writes
``Y_UP`` whatever the data (its ``UpAxisTag`` defaults to ``Y_UP``, MeshLab
has no up axis), and the MeshLab files of example-robot-data (Baxter's torso,
go1's trunk, Borinot's and Hextilt's links, the ASR two-DoF arm's qbmove
frame) have z-up vertices: honouring their tag lays them on their side.  So
the tag is read, except in a file written by one of :data:`UNREAD_UP_AXIS`,
which is read z up.  The unit is always read (as assimp and RViz do).

:func:`drawable` gives the file itself where the viewer draws it as it means
(:func:`viewer_problems` finds nothing), else the GLB of :func:`convert`: the
file's triangles in metres, z up, with the diffuse colours of their materials
(textures are left out, as the viewer leaves them out of a Collada file).
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import tempfile
import warnings
from pathlib import Path

import numpy as np

from .signals import import_held

__all__ = [
    "UNREAD_UP_AXIS",
    "convert",
    "drawable",
    "read_collada",
    "up_axis_rotation",
    "viewer_problems",
]

#: Authoring tools (``<authoring_tool>``, a substring) whose ``<up_axis>`` does not
#: describe their data: VCGLib, MeshLab's library, always writes ``Y_UP``.
UNREAD_UP_AXIS = ("VCGLib",)

#: Part of the converted file's name: a new reading gives new files.
_READER_VERSION = b"trep-pin collada 1"

#: What the viewer does not read, found in the file's text (see the module docstring).
_UNREAD_ELEMENTS = {
    b"<polylist": "<polylist>",
    b"<polygons": "<polygons>",
    b"<tristrips": "<tristrips>",
    b"<trifans": "<trifans>",
    b"<instance_node": "<instance_node>",
}
_VERSION = re.compile(rb"<COLLADA\b[^>]*?\bversion\s*=\s*[\"']([^\"']*)[\"']")
_UNIT = re.compile(rb"<unit\b[^>]*?\bmeter\s*=\s*[\"']([^\"']*)[\"']")
_UP_AXIS = re.compile(rb"<up_axis>\s*([A-Z_]+)\s*</up_axis>")
_TOOL = re.compile(rb"<authoring_tool>([^<]*)</authoring_tool>")

#: File axes -> z-up axes, per ``<up_axis>`` (COLLADA 1.4.1, the ``up_axis`` element).
_UP_ROTATIONS = {
    "Z_UP": np.eye(3),
    "Y_UP": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
    "X_UP": np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]),
}


def up_axis_rotation(up_axis: str, authoring_tools: list[str] | tuple[str, ...] = ()) -> np.ndarray:
    r"""The rotation :math:`R` (3, 3) that takes a file's coordinates to z up, :math:`p = R p_{file}`.

    ``Y_UP``: :math:`(x, y, z) \mapsto (x, -z, y)`; ``X_UP``:
    :math:`(x, y, z) \mapsto (-y, -z, x)`; ``Z_UP``, an unknown value, and a
    file written by one of :data:`UNREAD_UP_AXIS`: the identity.
    """
    if any(unread in tool for tool in authoring_tools for unread in UNREAD_UP_AXIS):
        return np.eye(3)
    return _UP_ROTATIONS.get(up_axis, np.eye(3)).copy()


def viewer_problems(path: str | Path) -> tuple[str, ...]:
    """What the Rerun viewer would draw otherwise than the Collada file means (empty: none).

    Read from the file's text, not parsed: a few searches over its bytes
    (Panda's files are up to 1.7 MB each, and every mount looks at them:
    35 ms for its ten).  A file that is not Collada (by its suffix) has none.
    """
    path = Path(path)
    if path.suffix.lower() != ".dae":
        return ()
    stat = path.stat()
    return _problems(str(path.resolve()), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=1024)
def _problems(path: str, mtime_ns: int, size: int) -> tuple[str, ...]:
    """:func:`viewer_problems` of a file as it is (its time and size in the key): a
    process that mounts an arm many times (a comparison, a sweep) reads each file once."""
    text = Path(path).read_bytes()
    problems = [name for tag, name in _UNREAD_ELEMENTS.items() if tag in text]
    version = _VERSION.search(text)
    if version is not None and version.group(1).strip() != b"1.4.1":
        problems.append(f"version {version.group(1).decode(errors='replace')}")
    unit = _UNIT.search(text)
    if unit is not None and not _is_one(unit.group(1)):
        problems.append(f"unit {unit.group(1).decode(errors='replace')} m")
    up = _UP_AXIS.search(text)
    if up is not None:
        axis = up.group(1).decode()
        tools = [t.decode(errors="replace") for t in _TOOL.findall(text)]
        if axis not in _UP_ROTATIONS:
            problems.append(f"up axis {axis}")
        elif not np.array_equal(up_axis_rotation(axis, tools), _UP_ROTATIONS[axis]):
            problems.append(f"{axis} written by {' / '.join(tools)}")
    return tuple(problems)


def _is_one(text: bytes) -> bool:
    try:
        return float(text) == 1.0
    except ValueError:
        return False


def read_collada(path: str | Path):
    r"""The file's triangles, one :class:`trimesh.Trimesh` per primitive, in metres, z up.

    Each vertex is :math:`p = s\,R\,T_{node}\,p_{file}`: the transforms of the
    nodes that place the geometry (``<instance_node>`` included), the
    rotation of :func:`up_axis_rotation`, the unit :math:`s` [m].  Polygons
    are split into triangles (pycollada); lines and points are left out.
    Vertices are shared where the file shares their position and normal.

    Returns:
        A :class:`trimesh.Scene` of the meshes (no transforms: they are baked in).
    """
    trimesh = import_held("trimesh")  # a Ctrl-C in its import: not swallowed
    import collada  # pycollada, a dependency of trimesh[easy] (yourdfpy): imported on use

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PendingDeprecationWarning)  # pycollada's numpy.matrix
        doc = collada.Collada(
            str(path), ignore=[collada.common.DaeUnsupportedError, collada.common.DaeBrokenRefError]
        )
    tools = [c.authoring_tool or "" for c in doc.assetInfo.contributors]
    R = up_axis_rotation(str(doc.assetInfo.upaxis), tools)
    s = float(doc.assetInfo.unitmeter or 1.0)
    scene = trimesh.Scene()
    root = doc.scene if doc.scene is not None else (doc.scenes[0] if doc.scenes else None)
    for geometry in root.objects("geometry") if root is not None else ():
        for primitive in geometry.primitives():
            mesh = _triangles(primitive, collada)
            if mesh is None:
                continue
            vertices, faces, normals, rgba = mesh
            scene.add_geometry(
                trimesh.Trimesh(
                    vertices=s * vertices @ R.T,
                    faces=faces,
                    vertex_normals=None if normals is None else normals @ R.T,
                    visual=_colour_visual(rgba, trimesh),
                    process=False,
                )
            )
    return scene


def _triangles(primitive, collada):
    """(vertices (n, 3), faces (m, 3), normals (n, 3) or None, rgba or None) of a bound
    primitive, or None for lines, points and empty primitives."""
    if not isinstance(primitive, collada.triangleset.BoundTriangleSet):
        if not hasattr(primitive, "triangleset"):
            return None  # lines
        primitive = primitive.triangleset()
    if primitive.vertex is None or len(primitive.vertex_index) == 0:
        return None
    index = np.asarray(primitive.vertex_index).reshape(-1, 1)
    have_normals = primitive.normal is not None and primitive.normal_index is not None
    if have_normals:
        index = np.hstack([index, np.asarray(primitive.normal_index).reshape(-1, 1)])
    corners, faces = np.unique(index, axis=0, return_inverse=True)
    vertices = np.asarray(primitive.vertex, dtype=float)[corners[:, 0]]
    normals = None
    if have_normals:
        normals = np.asarray(primitive.normal, dtype=float)[corners[:, 1]]
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    return vertices, faces.reshape(-1, 3), normals, _diffuse(primitive.material)


def _diffuse(material) -> tuple[float, ...] | None:
    """The RGBA diffuse colour of a pycollada material, if it has one (not a texture)."""
    diffuse = getattr(getattr(material, "effect", None), "diffuse", None)
    if isinstance(diffuse, tuple) and len(diffuse) in (3, 4):
        return tuple(float(c) for c in diffuse) + (() if len(diffuse) == 4 else (1.0,))
    return None


def _colour_visual(rgba, trimesh):
    if rgba is None:
        return None
    material = trimesh.visual.material.PBRMaterial(
        baseColorFactor=np.round(np.clip(rgba, 0.0, 1.0) * 255).astype(np.uint8)
    )
    return trimesh.visual.TextureVisuals(material=material)


def convert(path: str | Path, folder: str | Path) -> Path:
    """The GLB of :func:`read_collada`, in ``folder``: ``<stem>-<hash of the file>.glb``.

    Written once (atomically): the same file gives the same GLB, which later
    calls find.
    """
    path, folder = Path(path), Path(folder)
    digest = hashlib.sha256(_READER_VERSION + path.read_bytes()).hexdigest()[:16]
    out = folder / f"{path.stem}-{digest}.glb"
    if out.is_file():
        return out
    data = read_collada(path).export(file_type="glb")
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".glb.tmp")
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, out)
    return out


def drawable(path: str | Path, folder: str | Path) -> Path:
    """``path`` where the viewer draws it as it means, else its GLB (:func:`convert`).

    A file that cannot be converted is kept, with a warning (the viewer then
    draws what it can of it).
    """
    path = Path(path)
    if not viewer_problems(path):
        return path
    try:
        return convert(path, folder)
    except Exception as exc:  # a file pycollada cannot read: the viewer may read some of it
        warnings.warn(f"{path}: not converted for the viewer ({exc})", stacklevel=2)
        return path
