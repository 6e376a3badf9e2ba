r"""Mesh files of a URDF: finding them, and what to do about those that are missing.

A URDF names its meshes as a ``package://`` URI, a ``file://`` URL or a
path.  :func:`resolve_mesh` finds one: a ``package://`` URI in the package
roots first (:mod:`trep_pin.packages`, which knows only where packages are),
then, like any other name, the way yourdfpy does (relative to the URDF,
``package://`` stripped, parent folders).  The model needs no meshes: a
URDF whose meshes are missing still loads, with a warning
(:func:`warn_missing_meshes`), and the recording then simply does not draw
them; a composed URDF leaves them out (:func:`keep_found_meshes`), and points
at a GLB in place of a Collada file the Rerun viewer would not draw as the
file means (:func:`trep_pin.collada.drawable`).
"""

from __future__ import annotations

import logging
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

from . import collada, packages
from .exceptions import ModelError
from .signals import import_held

__all__ = ["keep_found_meshes", "missing_meshes", "resolve_mesh", "warn_missing_meshes"]


def resolve_mesh(filename: str, urdf_dir: Path) -> Path | None:
    """The mesh file a URDF names, found as yourdfpy finds it, or None."""
    yourdfpy = import_held("yourdfpy")  # imported where it is used: 0.6 s (trimesh)

    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    if packages.is_package_uri(filename):
        try:
            return packages.resolve(filename, "mesh").resolve()
        except ModelError:
            pass  # not in a known package root: look beside the URDF, as yourdfpy does
    logger = logging.getLogger("yourdfpy")
    level = logger.level
    logger.setLevel(logging.ERROR)  # yourdfpy warns on every miss; we warn once
    try:
        found = yourdfpy.filename_handler_magic(filename, dir=str(urdf_dir))
    finally:
        logger.setLevel(level)
    path = Path(found)
    if not path.is_absolute():
        path = urdf_dir / path
    return path.resolve() if path.is_file() else None


def missing_meshes(urdf_path: str | Path) -> list[str]:
    """Mesh files named in a URDF that cannot be found (looked up as yourdfpy does)."""
    path = Path(urdf_path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return []
    names = [m.get("filename", "") for m in root.iter("mesh")]
    return sorted({n for n in names if resolve_mesh(n, path.parent) is None})


def warn_missing_meshes(urdf_path: str | Path) -> list[str]:
    """Warn (``UserWarning``) about mesh files of a URDF that cannot be found; return them.

    The model needs no meshes: a run works without them, only the recording
    does not draw them.  The warning names the caller of the function that
    calls this one (:func:`trep_pin.urdf.load_model`).
    """
    missing = missing_meshes(urdf_path)
    if missing:
        warnings.warn(
            f"{urdf_path}: mesh files not found; the run works without them, the recording "
            f"does not draw them: {missing}",
            stacklevel=3,
        )
    return missing


def keep_found_meshes(links, urdf_dir: Path, converted: Path | None = None) -> list[str]:
    """Point meshes at absolute paths; drop visuals and collisions whose file is missing.

    Args:
        links: yourdfpy links (:class:`yourdfpy.Link`), changed in place.
        urdf_dir: The folder of their URDF, where relative names start.
        converted: Where Collada files the Rerun viewer would not draw as they
            mean go, converted to GLB (:func:`trep_pin.collada.drawable`); the
            mesh then names the GLB.  None: no conversion.

    Returns:
        The names of the missing files, sorted.
    """
    missing = set()
    for link in links:
        for kind in ("visuals", "collisions"):
            kept = []
            for element in getattr(link, kind):
                mesh = element.geometry.mesh if element.geometry is not None else None
                if mesh is not None:
                    found = resolve_mesh(mesh.filename, urdf_dir)
                    if found is None:
                        missing.add(mesh.filename)
                        continue
                    if converted is not None:
                        found = collada.drawable(found, converted)
                    mesh.filename = str(found)
                kept.append(element)
            setattr(link, kind, kept)
    return sorted(missing)
