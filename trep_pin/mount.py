r"""Put any URDF arm on a compliant base: the combined URDF, composed with yourdfpy.

A :class:`Mount` describes the base: ``k`` = 1 to 6 compliant coordinates
:math:`\Delta\xi` (translations ``x``, ``y``, ``z`` along and rotations
``rx``, ``ry``, ``rz`` about the axes of the base frame), their stiffness
:math:`K_b` and damping :math:`D_b` (scalar, one value per coordinate or a
k x k symmetric matrix), the base's mass and inertia, and the pose of the
arm's root link on the base.  :func:`compose` builds the whole system as one
URDF; :func:`mount` writes it to a file and loads it as a
:class:`~trep_pin.robot.Robot`, whose ``source`` is that file, so the Rerun
recording and any other URDF tool see the mounted robot.

The composed URDF, from its root::

    world --base_x--> base_x_link --base_y--> ... --base_rz--> base --base_mount--> <arm root>

* one 1-DoF joint per coordinate, named ``base_<axis>``: prismatic for
  ``x``, ``y``, ``z``, revolute for ``rx``, ``ry``, ``rz``, chained in the
  order x, y, z, rx, ry, rz whatever the order given (the base point
  translates along the world axes, then the base turns about axes through
  it); :math:`\Delta\xi` and the rows of :math:`K_b` and :math:`D_b` follow
  the order of :attr:`Mount.axes`.  At :math:`\xi = 0` the base frame is the
  world frame.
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

Meshes: ``package://`` mesh files are looked up in the package roots
(:mod:`trep_pin.packages`), then, like any other, the way yourdfpy does
(relative to the URDF, ``package://`` stripped, parent folders) and written with absolute paths, so
the composed file can live anywhere.  A mesh that cannot be found is left
out of the composed URDF (its ``<visual>`` or ``<collision>`` is dropped),
with a warning naming the files: the dynamics do not need meshes, and the
recording then simply does not draw them.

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
import math
import os
import tempfile
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from lxml import etree

from . import packages
from .exceptions import JointLimitError, ModelError, MountError, TrepPinError
from .linalg import symmetric_matrix
from .meshes import keep_found_meshes
from .robot import Robot
from .task import Task

if TYPE_CHECKING:  # yourdfpy is imported where it is used: it takes 0.6 s (trimesh)
    import yourdfpy

__all__ = [
    "MOUNT_AXES",
    "Composition",
    "Mount",
    "MountError",
    "cache_dir",
    "compose",
    "from_recipe_section",
    "mount",
]

#: Compliant base coordinates, in the order of the joint chain.
MOUNT_AXES = ("x", "y", "z", "rx", "ry", "rz")
#: Default joint limits :math:`\pm` [m] for translations and [rad] for rotations.
DEFAULT_MAX_DEFLECTION = {"translation": 0.1, "rotation": 0.5}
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


def _vector3(value, key: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float) if value is not None else np.zeros(3)
    except (TypeError, ValueError):
        a = np.full(1, np.nan)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise MountError(key, f"{key}: expected 3 finite numbers, got {value!r}")
    return a


@dataclass(frozen=True, eq=False, repr=False)
class Mount:
    r"""A compliant base to put an arm on.

    Args:
        axes: The compliant coordinates, in the order of :math:`\Delta\xi`:
            distinct entries of ``x``, ``y``, ``z`` (translations [m]) and
            ``rx``, ``ry``, ``rz`` (rotations [rad]), in the base frame.
        stiffness: :math:`K_b` [N/m, N m/rad]: a scalar, one value per axis
            or a k x k symmetric positive semi-definite matrix.
        damping: :math:`D_b` [N s/m, N m s/rad], same forms.
        mass: Base mass [kg], > 0 (keyword only).
        inertia: Base rotational inertia about its centre of mass [kg m^2]:
            a scalar (isotropic), 3 diagonal values or a 3 x 3 symmetric
            positive semi-definite matrix, in the base frame.
        com: Base centre of mass in the base frame [m].
        xyz: Position of the arm's root link in the base frame [m].
        rpy: Orientation of the arm's root link (roll, pitch, yaw) [rad].
        max_deflection: Joint limits :math:`\pm` of each coordinate [m or
            rad]: a scalar or one value per axis; default 0.1 m for
            translations and 0.5 rad for rotations.
        plate: Size ``[lx, ly, lz]`` [m] of a box drawn for the base (visual
            only), centred under the base frame's origin with its top face
            at ``z = 0``, so that the recording shows the base move; default
            none.

    Raises:
        MountError: A value that is not what is expected; its ``key`` names
            the parameter.
    """

    axes: tuple[str, ...]
    stiffness: np.ndarray
    damping: np.ndarray = 0.0
    mass: float = field(kw_only=True)
    inertia: np.ndarray = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    xyz: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rpy: np.ndarray = field(default_factory=lambda: np.zeros(3))
    max_deflection: np.ndarray | None = None
    plate: np.ndarray | None = None

    def __post_init__(self):
        axes = (self.axes,) if isinstance(self.axes, str) else tuple(self.axes)
        if not 1 <= len(axes) <= len(MOUNT_AXES):
            raise MountError("axes", f"axes: expected 1 to 6 of {list(MOUNT_AXES)}, got {axes}")
        for a in axes:
            if a not in MOUNT_AXES:
                raise MountError("axes", f"axes: unknown axis {a!r}; expected {list(MOUNT_AXES)}")
        if len(set(axes)) != len(axes):
            raise MountError("axes", f"axes: repeated axis in {list(axes)}")
        k = len(axes)
        set_ = object.__setattr__
        set_(self, "axes", axes)
        for key in ("stiffness", "damping"):
            try:
                set_(self, key, symmetric_matrix(getattr(self, key), k, key))
            except (TrepPinError, TypeError, ValueError) as exc:
                raise MountError(key, str(exc)) from None
            if not np.all(np.isfinite(getattr(self, key))):
                raise MountError(key, f"{key}: expected finite numbers")
        try:
            mass = float(self.mass)
        except (TypeError, ValueError):
            raise MountError("mass", f"mass: expected a number [kg], got {self.mass!r}") from None
        if not (mass > 0.0 and math.isfinite(mass)):
            raise MountError("mass", f"mass: expected a positive mass [kg], got {self.mass!r}")
        set_(self, "mass", mass)
        try:
            inertia = symmetric_matrix(self.inertia, 3, "inertia")
        except (TrepPinError, TypeError, ValueError) as exc:
            raise MountError("inertia", str(exc)) from None
        if not np.all(np.isfinite(inertia)):
            raise MountError("inertia", "inertia: expected finite numbers")
        set_(self, "inertia", inertia)
        for key in ("com", "xyz", "rpy"):
            set_(self, key, _vector3(getattr(self, key), key))
        if self.max_deflection is None:
            limits = [
                DEFAULT_MAX_DEFLECTION["translation" if len(a) == 1 else "rotation"] for a in axes
            ]
        else:
            try:
                limits = np.broadcast_to(np.asarray(self.max_deflection, dtype=float), (k,))
            except (TypeError, ValueError):
                limits = np.full(k, np.nan)
            if not np.all(np.isfinite(limits) & (limits > 0.0)):
                raise MountError(
                    "max_deflection",
                    f"max_deflection: expected a positive limit [m or rad], or {k} of them, "
                    f"got {self.max_deflection!r}",
                )
        set_(self, "max_deflection", np.asarray(limits, dtype=float))
        if self.plate is not None:
            plate = _vector3(self.plate, "plate")
            if not np.all(plate > 0.0):
                raise MountError(
                    "plate", f"plate: expected 3 positive sizes [m], got {self.plate!r}"
                )
            set_(self, "plate", plate)

    @property
    def k(self) -> int:
        """Number of compliant coordinates."""
        return len(self.axes)

    def __repr__(self) -> str:
        def short(a):
            return np.round(a, 12).tolist()

        return (
            f"Mount(axes={list(self.axes)}, stiffness={short(self.stiffness)}, "
            f"damping={short(self.damping)}, mass={self.mass!r}, "
            f"inertia={short(self.inertia)}, com={short(self.com)}, xyz={short(self.xyz)}, "
            f"rpy={short(self.rpy)}, max_deflection={short(self.max_deflection)}"
            + ("" if self.plate is None else f", plate={short(self.plate)}")
            + ")"
        )

    @property
    def joint_names(self) -> tuple[str, ...]:
        r"""The compliant joints, in the order of :math:`\Delta\xi`."""
        return tuple(joint_name(a) for a in self.axes)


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


def cache_dir() -> Path:
    """Folder for composed URDFs: ``$TREP_PIN_CACHE``, ``$XDG_CACHE_HOME/trep-pin``
    or ``~/.cache/trep-pin``, subfolder ``mounted``."""
    root = os.environ.get("TREP_PIN_CACHE")
    if not root:
        xdg = os.environ.get("XDG_CACHE_HOME")
        root = Path(xdg) / "trep-pin" if xdg else Path.home() / ".cache" / "trep-pin"
    return Path(root) / "mounted"


# ------------------------------------------------------------------ compose
def _arm_file(arm_urdf: str | Path) -> Path:
    """The arm's URDF file: a path, or a ``package://`` URI (:mod:`trep_pin.packages`)."""
    if not packages.is_package_uri(arm_urdf):
        return Path(arm_urdf)
    try:
        return packages.resolve(arm_urdf, "URDF")
    except ModelError as exc:
        raise MountError("urdf", str(exc)) from None


def _load_arm(path: Path) -> tuple[yourdfpy.URDF, ET.Element]:
    import yourdfpy

    if not path.is_file():
        raise MountError("urdf", f"{path}: URDF file not found")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise MountError("urdf", f"{path}: the URDF does not parse: {exc}") from None
    if root.tag != "robot":
        raise MountError(
            "urdf", f"{path}: the URDF does not parse: root element <{root.tag}>, expected <robot>"
        )
    try:
        arm = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
    except Exception as exc:  # yourdfpy raises KeyError, AttributeError, ValueError, ...
        raise MountError(
            "urdf", f"{path}: the URDF does not parse: {type(exc).__name__}: {exc}"
        ) from None
    errors = [str(e) for e in arm.errors] if arm.validate() is False else []
    if errors:
        raise MountError("urdf", f"{path}: the URDF does not parse: {'; '.join(errors)}")
    return arm, root


def _root_link(arm: yourdfpy.URDF, path: Path) -> str:
    children = {j.child for j in arm.robot.joints}
    roots = [link.name for link in arm.robot.links if link.name not in children]
    if len(roots) != 1:
        raise MountError(
            "urdf", f"{path}: expected one root link to mount on the base, found {roots}"
        )
    return roots[0]


def _rename_clashes(arm: yourdfpy.URDF, taken: set[str]) -> dict[str, str]:
    """Rename arm links and joints that use the mount's names to ``arm_<name>``."""
    names = {link.name for link in arm.robot.links} | {j.name for j in arm.robot.joints}
    renamed = {}
    for old in sorted(names & taken):
        new = f"arm_{old}"
        while new in names or new in taken:
            new = f"arm_{new}"
        renamed[old] = new
        names.add(new)
    if not renamed:
        return renamed
    for link in arm.robot.links:
        link.name = renamed.get(link.name, link.name)
    for j in arm.robot.joints:
        j.name = renamed.get(j.name, j.name)
        j.parent = renamed.get(j.parent, j.parent)
        j.child = renamed.get(j.child, j.child)
        if j.mimic is not None:
            j.mimic.joint = renamed.get(j.mimic.joint, j.mimic.joint)
    return renamed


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


def compose(arm_urdf: str | Path, base: Mount) -> Composition:
    """Put the arm of ``arm_urdf`` on the compliant base ``base``, as one URDF.

    Raises:
        MountError: The arm's URDF is missing or does not parse, has no
            single root link, or already has compliant joints.

    Warns:
        UserWarning: Mesh files that cannot be found (left out), arm names
            that had to be renamed.
    """
    import yourdfpy

    path = _arm_file(arm_urdf)
    arm, root = _load_arm(path)
    compliant = [j.get("name") for j in root.iter("joint") if j.find("compliance") is not None]
    if compliant:
        raise MountError(
            "urdf",
            f"{path}: the arm already has compliant joints {compliant} (<compliance> "
            "elements); use that URDF without robot.mount, naming them in robot.base.joints, "
            "or remove them from the arm",
        )
    order = [a for a in MOUNT_AXES if a in base.axes]
    links = [joint_name(a) + "_link" for a in order[:-1]]
    taken = {WORLD, BASE, MOUNT_JOINT, *links, *base.joint_names}
    renamed = _rename_clashes(arm, taken)
    if renamed:
        pairs = ", ".join(f"{a!r} -> {b!r}" for a, b in renamed.items())
        warnings.warn(
            f"{path}: arm links or joints renamed to free the mount's names: {pairs}",
            stacklevel=2,
        )
    arm_root = _root_link(arm, path)
    for j in arm.robot.joints:
        if j.type == "fixed":
            j.axis = None  # yourdfpy fills in x; a fixed joint has no axis
    missing = keep_found_meshes(arm.robot.links, path.parent)
    if missing:
        warnings.warn(
            f"{path}: mesh files not found, left out of the composed URDF (the run works "
            f"without them, the recording does not draw them): {missing}",
            stacklevel=2,
        )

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
    robot = yourdfpy.Robot(
        name=f"{arm.robot.name}_mounted",
        links=base_links + list(arm.robot.links),
        joints=base_joints + list(arm.robot.joints),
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
        f"  base mass {base.mass!r} kg; composed by trep_pin.base.\n"
    )
    root.addprevious(header)
    return etree.tostring(
        root.getroottree(), xml_declaration=True, encoding="utf-8", pretty_print=True
    ).decode()


def _coupled(M: np.ndarray) -> bool:
    return bool(np.any(M != np.diag(np.diag(M))))


# -------------------------------------------------------------------- robot
def mount(
    arm_urdf: str | Path,
    base: Mount,
    task: Task,
    masses: dict[str, float] | None = None,
    directory: str | Path | None = None,
    locked_joints: dict[str, float] | None = None,
    joint_limits: dict[str, tuple[float, float]] | None = None,
) -> Robot:
    """The :class:`~trep_pin.robot.Robot` of an arm on a compliant base.

    Composes the URDF (:func:`compose`), writes it (to ``directory``, default
    :func:`cache_dir`) and loads it; ``Robot.source`` is the written file.

    Args:
        arm_urdf: The arm alone: a file, or a ``package://`` URI.
        base: The compliant base.
        task: The controlled frame (a link or joint of the arm) and axes.
        masses: Link masses replacing the URDF's, as in
            :meth:`Robot.from_urdf <trep_pin.robot.Robot.from_urdf>`.
        directory: Where the composed URDF goes.
        locked_joints: Arm joints held fixed (``{name: value}``), as in
            :meth:`Robot.from_urdf <trep_pin.robot.Robot.from_urdf>`.
        joint_limits: Arm joints' position limits (``{name: (lower, upper)}``
            [rad or m]) replacing the URDF's, as in
            :meth:`Robot.from_urdf <trep_pin.robot.Robot.from_urdf>`.
    """
    composition = compose(arm_urdf, base)
    path = composition.write(directory)
    try:
        return Robot.from_urdf(
            path,
            composition.base_joints,
            task,
            base.stiffness,
            base.damping,
            masses,
            locked_joints,
            joint_limits,
        )
    except JointLimitError as exc:  # the same error, naming the arm's file
        raise JointLimitError(f"{arm_urdf} (mounted as {path})", exc.joint, exc.detail) from None
    except ModelError as exc:  # name the arm's file first, the composed one beside it
        message = str(exc).replace(f"{path}: ", f"{arm_urdf} (mounted as {path}): ", 1)
        raise ModelError(message, field=exc.field) from None


def from_recipe_section(section: dict) -> Mount:
    """A :class:`Mount` from a recipe's ``robot.mount`` section (``pose: {xyz, rpy}``)."""
    pose = section.get("pose") or {}

    def given(key, default):
        value = section.get(key)
        return default if value is None else value

    return Mount(
        axes=tuple(section["axes"]),
        stiffness=section["stiffness"],
        damping=given("damping", 0.0),
        mass=section["mass"],
        inertia=given("inertia", 0.0),
        com=section.get("com"),
        xyz=pose.get("xyz"),
        rpy=pose.get("rpy"),
        max_deflection=section.get("max_deflection"),
        plate=section.get("plate"),
    )
