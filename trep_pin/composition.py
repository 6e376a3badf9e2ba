r"""An arm on a compliant base as one URDF, composed with yourdfpy.

:func:`compose` puts the arm of a URDF on the compliant base a
:class:`~trep_pin.mount.Mount` describes; the :class:`Composition` it returns
writes the composed URDF to a file (:meth:`Composition.write`), which
:func:`~trep_pin.mount.mount` loads as a :class:`~trep_pin.robot.Robot`.

The composed URDF, from its root::

    world --base_x--> base_x_link --base_y--> ... --base_rz--> base --base_mount--> <arm root>

* one 1-DoF joint per coordinate, named ``base_<axis>``: prismatic for
  ``x``, ``y``, ``z``, revolute for ``rx``, ``ry``, ``rz``, chained in the
  order x, y, z, rx, ry, rz whatever the order given (the base point
  translates along the world axes, then the base turns about axes through
  it); :math:`\Delta\xi` and the rows of :math:`K_b` and :math:`D_b` follow
  the order of :attr:`Mount.axes <trep_pin.mount.Mount.axes>`.  At
  :math:`\xi = 0` the base frame is the world frame.
* each joint has limits :math:`\pm` ``max_deflection`` (default 0.1 m and
  0.5 rad) and a ``<compliance stiffness=".." damping=".."/>`` element with
  the diagonal of :math:`K_b` and :math:`D_b` (what
  :func:`~trep_pin.urdf.read_compliance` reads; other URDF tools ignore it).
  Off-diagonal terms of full matrices are in a comment beside it and are
  passed to the :class:`~trep_pin.robot.Robot` directly.
* the links between the joints (``base_<axis>_link``) are massless: Pinocchio
  needs no inertia on them, as the base and the arm carry mass beyond them.
* ``base`` carries the base mass and inertia (about its centre of mass
  ``com``, in the base frame); the fixed joint ``base_mount`` places the
  arm's root link on it at ``xyz`` [m] and ``rpy`` [rad] (URDF convention).

Names: an arm link or joint that already has one of the names the mount
generates (``world``, ``base``, ``base_x``, ..., ``base_mount``) is renamed
``arm_<name>``, with a warning; an arm whose joints already carry
``<compliance>`` elements is refused (it has a compliant base already: use
it as it is, naming its joints in the recipe's ``robot.base.joints``).

Meshes: the arm's mesh files are looked up as :func:`~trep_pin.meshes.resolve_mesh`
does (``package://`` URIs in the package roots of :mod:`trep_pin.packages`,
then the way yourdfpy does: relative to the URDF, ``package://`` stripped,
parent folders) and written with absolute paths, so the composed file can
live anywhere.  A mesh that cannot be found is left out of the composed URDF
(its ``<visual>`` or ``<collision>`` is dropped), with a warning naming the
files: the dynamics do not need meshes, and the recording then simply does
not draw them.  A Collada file the Rerun viewer would not draw as the file
means (polygons other than triangles, nodes placed by reference, a unit other
than the metre, an up axis it should not read: :mod:`trep_pin.collada`) is
converted to GLB, once, in :func:`cache_dir` ``("meshes")``; the composed URDF
names the GLB.

What yourdfpy does not keep is lost in the composed file: ``<transmission>``
and ``<gazebo>`` elements, joint calibration and safety controllers (none of
them matter to trep-pin); ``<mimic>`` elements are written back.

The composed file goes to a cache folder (:func:`cache_dir`: the environment
variable ``TREP_PIN_CACHE``, else ``$XDG_CACHE_HOME/trep-pin``, else
``~/.cache/trep-pin``; subfolder ``mounted``), named after the arm and a hash
of its text, so that the same arm and base give the same file.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from lxml import etree

from .arm_urdf import load_arm, rename_clashes, root_link
from .meshes import keep_found_meshes
from .signals import import_held

if TYPE_CHECKING:  # yourdfpy is imported where it is used: it takes 0.6 s (trimesh)
    import yourdfpy

    from .mount import Mount

__all__ = [
    "BASE",
    "MOUNT_AXES",
    "MOUNT_JOINT",
    "WORLD",
    "Composition",
    "cache_dir",
    "compose",
    "joint_name",
]

#: Compliant base coordinates, in the order of the joint chain.
MOUNT_AXES = ("x", "y", "z", "rx", "ry", "rz")

#: Root link and base link of the composed URDF.
WORLD, BASE = "world", "base"
#: The fixed joint from the base to the arm's root link.
MOUNT_JOINT = "base_mount"

_AXIS_VECTOR = {
    "x": (1.0, 0.0, 0.0),
    "y": (0.0, 1.0, 0.0),
    "z": (0.0, 0.0, 1.0),
    "rx": (1.0, 0.0, 0.0),
    "ry": (0.0, 1.0, 0.0),
    "rz": (0.0, 0.0, 1.0),
}
#: Colour of the base plate (a warm grey, apart from most arms' white or black).
_PLATE_RGBA = (0.55, 0.5, 0.42, 1.0)
_BASE_JOINT_VELOCITY = 10.0  # [m/s, rad/s]: a URDF limit trep-pin does not use


def joint_name(axis: str) -> str:
    """Name of the compliant joint of a base coordinate: ``base_x``, ..., ``base_rz``."""
    return f"{BASE}_{axis}"


@dataclass(frozen=True, eq=False)
class Composition:
    """An arm on a compliant base, as one URDF.

    Attributes:
        urdf: The composed model (a :class:`yourdfpy.URDF`, no scene built).
        xml: Its text, with trep-pin's ``<compliance>`` elements.
        base_joints: The compliant joints, in the order of the mount's axes.
        arm: The arm's URDF file.
        missing_meshes: Mesh files of the arm that could not be found (their
            visuals and collisions are left out).
        renamed: Arm links and joints renamed to free the mount's names.
    """

    urdf: yourdfpy.URDF
    xml: str
    base_joints: tuple[str, ...]
    arm: Path
    missing_meshes: tuple[str, ...] = ()
    renamed: dict[str, str] = field(default_factory=dict)

    @property
    def name(self) -> str:
        """The composed robot's name (``<arm>_mounted``)."""
        return self.urdf.robot.name

    def write(self, directory: str | Path | None = None) -> Path:
        """Write the URDF to ``directory`` (default: :func:`cache_dir`); return its path.

        The file is named ``<name>-<hash of the text>.urdf``: writing the
        same composition twice gives the same file (written atomically).
        """
        folder = Path(directory) if directory is not None else cache_dir()
        folder.mkdir(parents=True, exist_ok=True)
        digest = hashlib.sha256(self.xml.encode()).hexdigest()[:16]
        path = folder / f"{self.name}-{digest}.urdf"
        if not path.is_file():
            fd, tmp = tempfile.mkstemp(dir=folder, suffix=".urdf.tmp")
            with os.fdopen(fd, "w") as f:
                f.write(self.xml)
            os.replace(tmp, path)
        return path


def cache_dir(kind: str = "mounted") -> Path:
    """Folder for composed URDFs (``kind`` ``mounted``) or converted meshes (``meshes``):
    subfolder ``kind`` of ``$TREP_PIN_CACHE``, ``$XDG_CACHE_HOME/trep-pin`` or
    ``~/.cache/trep-pin``."""
    root = os.environ.get("TREP_PIN_CACHE")
    if not root:
        xdg = os.environ.get("XDG_CACHE_HOME")
        root = Path(xdg) / "trep-pin" if xdg else Path.home() / ".cache" / "trep-pin"
    return Path(root) / kind


# ------------------------------------------------------------------ the arm
def _free_names(arm: yourdfpy.URDF, taken: set[str], path: Path) -> dict[str, str]:
    """:func:`~trep_pin.arm_urdf.rename_clashes`, with a warning naming the caller of :func:`compose`."""
    renamed = rename_clashes(arm, taken)
    if renamed:
        pairs = ", ".join(f"{a!r} -> {b!r}" for a, b in renamed.items())
        warnings.warn(
            f"{path}: arm links or joints renamed to free the mount's names: {pairs}",
            stacklevel=3,
        )
    return renamed


def _leave_out_missing_meshes(arm: yourdfpy.URDF, path: Path) -> list[str]:
    """:func:`~trep_pin.meshes.keep_found_meshes` of the arm (Collada files converted for
    the viewer in ``cache_dir("meshes")``), with a warning naming the caller of
    :func:`compose`; returns the missing files."""
    missing = keep_found_meshes(arm.robot.links, path.parent, cache_dir("meshes"))
    if missing:
        warnings.warn(
            f"{path}: mesh files not found, left out of the composed URDF (the run works "
            f"without them, the recording does not draw them): {missing}",
            stacklevel=3,
        )
    return missing


# ------------------------------------------------------------------ the base
def _transform(xyz: np.ndarray, rpy: np.ndarray | None = None) -> np.ndarray:
    """Homogeneous transform of a URDF origin (rpy: fixed axes x, y, z)."""
    T = np.eye(4)
    if rpy is not None:
        r, p, y = rpy
        cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
        T[:3, :3] = np.array(
            [
                [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                [-sp, cp * sr, cp * cr],
            ]
        )
    T[:3, 3] = xyz
    return T


def _base_links(base: Mount, links: list[str]) -> list[yourdfpy.Link]:
    """``world``, the massless links between the base joints, and ``base`` (with its plate)."""
    yourdfpy = import_held("yourdfpy")

    base_links = [yourdfpy.Link(name=WORLD)] + [yourdfpy.Link(name=n) for n in links]
    visuals = []
    if base.plate is not None:
        visuals.append(
            yourdfpy.Visual(
                name="plate",
                origin=_transform(np.array([0.0, 0.0, -0.5 * base.plate[2]])),
                geometry=yourdfpy.Geometry(box=yourdfpy.Box(size=base.plate.copy())),
                material=yourdfpy.Material(
                    name="trep_pin_base", color=yourdfpy.Color(rgba=np.array(_PLATE_RGBA))
                ),
            )
        )
    base_links.append(
        yourdfpy.Link(
            name=BASE,
            inertial=yourdfpy.Inertial(
                origin=_transform(base.com), mass=base.mass, inertia=base.inertia.copy()
            ),
            visuals=visuals,
        )
    )
    return base_links


def _base_joints(
    base: Mount, order: list[str], links: list[str], arm_root: str
) -> list[yourdfpy.Joint]:
    """The compliant joints, chained in ``order`` through ``links``, and ``base_mount``."""
    yourdfpy = import_held("yourdfpy")

    base_joints = []
    parents = [WORLD, *links]
    children = [*links, BASE]
    for axis, parent, child in zip(order, parents, children):
        limit = float(base.max_deflection[base.axes.index(axis)])
        base_joints.append(
            yourdfpy.Joint(
                name=joint_name(axis),
                type="prismatic" if len(axis) == 1 else "revolute",
                parent=parent,
                child=child,
                origin=np.eye(4),
                axis=np.array(_AXIS_VECTOR[axis]),
                limit=yourdfpy.Limit(
                    effort=0.0, velocity=_BASE_JOINT_VELOCITY, lower=-limit, upper=limit
                ),
            )
        )
    base_joints.append(
        yourdfpy.Joint(
            name=MOUNT_JOINT,
            type="fixed",
            parent=BASE,
            child=arm_root,
            origin=_transform(base.xyz, base.rpy),
        )
    )
    return base_joints


# ------------------------------------------------------------------ compose
def compose(arm_urdf: str | Path, base: Mount) -> Composition:
    """Put the arm of ``arm_urdf`` on the compliant base ``base``, as one URDF.

    Raises:
        MountError: The arm's URDF is missing or does not parse, has no
            single root link, or already has compliant joints.

    Warns:
        UserWarning: Mesh files that cannot be found (left out), arm names
            that had to be renamed.
    """
    yourdfpy = import_held("yourdfpy")  # a Ctrl-C in its 0.6 s import: not swallowed

    arm, path = load_arm(arm_urdf)
    order = [a for a in MOUNT_AXES if a in base.axes]
    links = [joint_name(a) + "_link" for a in order[:-1]]
    renamed = _free_names(arm, {WORLD, BASE, MOUNT_JOINT, *links, *base.joint_names}, path)
    arm_root = root_link(arm, path)
    missing = _leave_out_missing_meshes(arm, path)
    robot = yourdfpy.Robot(
        name=f"{arm.robot.name}_mounted",
        links=_base_links(base, links) + list(arm.robot.links),
        joints=_base_joints(base, order, links, arm_root) + list(arm.robot.joints),
        materials=list(arm.robot.materials),
    )
    urdf = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    xml = _xml_text(urdf, base, path)
    return Composition(urdf, xml, base.joint_names, path, tuple(missing), renamed)


def _xml_text(urdf: yourdfpy.URDF, base: Mount, arm: Path) -> str:
    """The URDF text: yourdfpy's, plus compliance, mimic and a header comment."""
    root = urdf.write_xml().getroot()
    joints = {j.get("name"): j for j in root.iter("joint")}
    K, D = base.stiffness, base.damping
    for i, axis in enumerate(base.axes):
        el = joints[joint_name(axis)]
        etree.SubElement(
            el, "compliance", stiffness=repr(float(K[i, i])), damping=repr(float(D[i, i]))
        )
    coupled = [f"{n} {M.tolist()}" for n, M in (("stiffness", K), ("damping", D)) if _coupled(M)]
    if coupled:
        joints[joint_name(base.axes[0])].append(
            etree.Comment(
                f" full matrices, rows and columns in the order {list(base.joint_names)}: "
                + "; ".join(coupled)
                + " "
            )
        )
    for j in urdf.robot.joints:
        if j.mimic is not None:
            attrs = {"joint": j.mimic.joint}
            for key in ("multiplier", "offset"):
                if getattr(j.mimic, key) is not None:
                    attrs[key] = repr(float(getattr(j.mimic, key)))
            etree.SubElement(joints[j.name], "mimic", **attrs)
    header = etree.Comment(
        f"\n  {urdf.robot.name}: the arm of {arm.resolve()}\n"
        f"  on a compliant base with coordinates {list(base.axes)} (joints "
        f"{list(base.joint_names)}),\n"
        f"  base mass {base.mass!r} kg; composed by trep_pin.composition.\n"
    )
    root.addprevious(header)
    return etree.tostring(
        root.getroottree(), xml_declaration=True, encoding="utf-8", pretty_print=True
    ).decode()


def _coupled(M: np.ndarray) -> bool:
    return bool(np.any(M != np.diag(np.diag(M))))
