"""The arm a mount carries: its URDF loaded with yourdfpy, checked, its names freed.

:func:`load_arm` reads the arm's URDF (a file or a ``package://`` URI) and
refuses one that does not parse, that is not a tree of well-formed joints and
physical bodies (:mod:`trep_pin.urdf_checks`), that yourdfpy finds invalid, or whose
joints already carry ``<compliance>`` elements (it has a compliant base
already); :func:`rename_clashes` frees the names the mount generates and
:func:`root_link` finds the link the base carries.  Errors are
:class:`~trep_pin.exceptions.MountError` with key ``urdf``.
:mod:`trep_pin.composition` puts the arm on its base.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

from . import packages
from .exceptions import ModelError, MountError
from .signals import import_held
from .urdf_checks import check_inertials, check_tree

if TYPE_CHECKING:  # yourdfpy is imported where it is used: it takes 0.6 s (trimesh)
    import yourdfpy

__all__ = ["load_arm", "rename_clashes", "root_link"]


def load_arm(arm_urdf: str | Path) -> tuple[yourdfpy.URDF, Path]:
    """The arm's URDF as yourdfpy loads it (no scene, no meshes), and its file.

    Fixed joints get no axis (yourdfpy fills in x).

    Raises:
        MountError: The file is missing or does not parse, or the arm
            already has compliant joints.
    """
    path = _arm_file(arm_urdf)
    arm, root = _parse(path)
    _refuse_compliant_joints(root, path)
    for j in arm.robot.joints:
        if j.type == "fixed":
            j.axis = None  # yourdfpy fills in x; a fixed joint has no axis
    return arm, path


def _arm_file(arm_urdf: str | Path) -> Path:
    """The arm's URDF file: a path, or a ``package://`` URI (:mod:`trep_pin.packages`)."""
    if not packages.is_package_uri(arm_urdf):
        return Path(arm_urdf)
    try:
        return packages.resolve(arm_urdf, "URDF")
    except ModelError as exc:
        raise MountError("urdf", str(exc)) from None


def _parse(path: Path) -> tuple[yourdfpy.URDF, ET.Element]:
    """The URDF as yourdfpy loads it, and its XML root."""
    yourdfpy = import_held("yourdfpy")  # a Ctrl-C in its 0.6 s import: not swallowed

    if path.is_dir():
        raise MountError("urdf", f"{path} is a folder; expected a URDF file")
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
    try:  # what Pinocchio would refuse in the composed file, named in the arm's
        check_tree(root, path)
        check_inertials(root, path)
    except ModelError as exc:
        raise MountError("urdf", str(exc)) from None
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


def _refuse_compliant_joints(root: ET.Element, path: Path) -> None:
    """Refuse an arm with ``<compliance>`` elements: it has a compliant base already."""
    compliant = [j.get("name") for j in root.iter("joint") if j.find("compliance") is not None]
    if compliant:
        raise MountError(
            "urdf",
            f"{path}: the arm already has compliant joints {compliant} (<compliance> "
            "elements); use that URDF without robot.mount, naming them in robot.base.joints, "
            "or remove them from the arm",
        )


def root_link(arm: yourdfpy.URDF, path: Path) -> str:
    """The arm's one root link, the one the base carries (``path`` for messages)."""
    children = {j.child for j in arm.robot.joints}
    roots = [link.name for link in arm.robot.links if link.name not in children]
    if len(roots) != 1:
        raise MountError(
            "urdf", f"{path}: expected one root link to mount on the base, found {roots}"
        )
    return roots[0]


def rename_clashes(arm: yourdfpy.URDF, taken: set[str]) -> dict[str, str]:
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
