r"""What a URDF must be before Pinocchio reads it: a tree of links and joints, bodies.

:func:`check_tree` refuses, naming the link or joint, what Pinocchio's URDF
parser (urdfdom) would refuse with lines of its own on the terminal: links
or joints without a name or named twice, a joint of unknown type, a joint
whose parent or child link does not exist, a link that is the child of two
joints, joints that close a loop (a link its own parent, or a detached cycle), a revolute or prismatic joint without ``<limit>``, a ``<limit>``
without ``velocity`` or ``effort``; and what it would accept but trep-pin
cannot use: a ``<limit>`` whose ``lower`` is above its ``upper``, or a
negative or non-numeric limit.  :func:`check_inertials` refuses a link whose
``<inertial>`` is not a physical body (:func:`inertia_problem`).
:func:`zero_limits` lists the joints whose ``velocity`` or ``effort`` is 0,
which trep-pin, as Pinocchio, takes as no limit.  Errors are
:class:`~trep_pin.exceptions.ModelError` with field ``urdf``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .exceptions import ModelError

__all__ = ["check_inertials", "check_tree", "inertia_problem", "zero_limits"]

#: Joint types of the URDF format.
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")

#: Rounding allowed in the triangle inequality of principal moments, relative
#: to the largest (the moments of URDFs are often given to 3 or 4 digits).
TRIANGLE_TOLERANCE = 1.0e-3


def check_tree(root: ET.Element, path: Path) -> None:
    """Refuse a URDF that is not a tree of named links and well-formed joints.

    Raises:
        ModelError: Naming the link or joint and what was expected.
    """
    links = _names(root, "link", path)
    _names(root, "joint", path)
    parent_of: dict[str, str] = {}  # link -> its parent joint
    above: dict[str, str] = {}  # link -> its parent link
    for joint in root.findall("joint"):
        name = joint.get("name")
        where = f"{path}: joint {name!r}"
        kind = joint.get("type")
        if kind not in JOINT_TYPES:
            raise ModelError(
                f"{where}: type {kind!r}; expected one of {list(JOINT_TYPES)}", field="urdf"
            )
        for end in ("parent", "child"):
            el = joint.find(end)
            link = el.get("link") if el is not None else None
            if link is None:
                raise ModelError(f'{where}: expected a <{end} link=".."/> element', field="urdf")
            if link not in links:
                raise ModelError(
                    f"{where}: {end} link {link!r} does not exist; expected a <link> of the URDF",
                    field="urdf",
                )
        child = joint.find("child").get("link")
        if child in parent_of:
            raise ModelError(
                f"{where}: link {child!r} is already the child of joint {parent_of[child]!r}; "
                "expected a tree (one parent joint per link)",
                field="urdf",
            )
        parent_of[child] = name
        above[child] = joint.find("parent").get("link")
        if above[child] == child:
            raise ModelError(
                f"{where}: link {child!r} is both its parent and its child; expected a tree",
                field="urdf",
            )
        _check_limit(joint, kind, where)
        _check_axis(joint, kind, where)
    _check_acyclic(above, parent_of, path)


def _check_acyclic(above: dict[str, str], parent_of: dict[str, str], path: Path) -> None:
    """Refuse links whose parent joints close a loop (``above``: link -> its parent link,
    ``parent_of``: link -> its parent joint): the links of a loop have no root, and
    the URDF parser drops them, their masses with them."""
    rooted: set[str] = set()
    for start in above:
        chain, link = [], start
        while link in above and link not in rooted:
            if link in chain:
                loop = chain[chain.index(link) :]
                raise ModelError(
                    f"{path}: joints {[parent_of[k] for k in loop]} close a loop through links "
                    f"{loop}; expected a tree (every link below the root)",
                    field="urdf",
                )
            chain.append(link)
            link = above[link]
        rooted.update(chain)


def _check_axis(joint: ET.Element, kind: str, where: str) -> None:
    """A moving joint's ``<axis xyz>``: three finite numbers, not all zero (URDF's default
    when the element is missing is ``1 0 0``)."""
    axis = joint.find("axis")
    if kind in ("fixed", "floating", "planar") or axis is None:
        return
    text = axis.get("xyz", "1 0 0")
    try:
        xyz = [float(v) for v in text.split()]
    except ValueError:
        xyz = []
    if len(xyz) != 3 or not all(math.isfinite(v) for v in xyz):
        raise ModelError(f"{where}: <axis xyz={text!r}>; expected three numbers", field="urdf")
    if not any(xyz):
        raise ModelError(
            f"{where}: <axis xyz={text!r}> has no direction; expected a nonzero axis (its "
            "length does not matter: it is normalised)",
            field="urdf",
        )


def _names(root: ET.Element, tag: str, path: Path) -> set[str]:
    """The names of the URDF's ``<link>`` or ``<joint>`` elements, each given once."""
    names: set[str] = set()
    for el in root.findall(tag):
        name = el.get("name")
        if not name:
            raise ModelError(f'{path}: a <{tag}> without a name; expected name=".."', field="urdf")
        if name in names:
            raise ModelError(
                f"{path}: {tag} {name!r} is defined twice; expected unique {tag} names",
                field="urdf",
            )
        names.add(name)
    return names


def _check_limit(joint: ET.Element, kind: str, where: str) -> None:
    """A joint's ``<limit>``: required of revolute and prismatic joints, with
    ``velocity`` and ``effort`` >= 0 (0: no limit) and ``lower`` <= ``upper``."""
    limit = joint.find("limit")
    if limit is None:
        if kind in ("revolute", "prismatic"):
            raise ModelError(
                f'{where}: a {kind} joint without <limit>; expected <limit lower=".." '
                'upper=".." velocity=".." effort=".."/> (a joint without position limits is '
                "a continuous one)",
                field="urdf",
            )
        return
    value = {}
    for key in ("lower", "upper", "velocity", "effort"):
        text = limit.get(key)
        if text is None and key in ("velocity", "effort"):
            raise ModelError(
                f'{where}: <limit> without {key}; expected {key}=".." (0: no limit)',
                field="urdf",
            )
        try:
            value[key] = float(text) if text is not None else 0.0
        except ValueError:
            raise ModelError(
                f"{where}: <limit> {key} {text!r}; expected a number", field="urdf"
            ) from None
        if math.isnan(value[key]) or (key in ("velocity", "effort") and value[key] < 0.0):
            raise ModelError(
                f"{where}: <limit> {key} {text}; expected "
                + ("a number" if key in ("lower", "upper") else "a number >= 0 (0: no limit)"),
                field="urdf",
            )
    if kind in ("revolute", "prismatic") and not value["lower"] <= value["upper"]:
        raise ModelError(
            f"{where}: <limit> lower {limit.get('lower')} > upper {limit.get('upper')}; "
            "expected lower <= upper [rad or m]",
            field="urdf",
        )


def zero_limits(root: ET.Element, skip: set[str]) -> dict[str, list[str]]:
    """``{"velocity": [joint, ...], "effort": [...], "none": [...], "range": [...]}``: the
    movable joints, but those in ``skip``, whose ``<limit>`` gives that limit as 0 (taken
    as no limit), (``"none"``) the continuous joints without a ``<limit>`` (no limit
    either) and (``"range"``) the joints whose range is empty (lower = upper)."""
    out: dict[str, list[str]] = {"velocity": [], "effort": [], "none": [], "range": []}
    for joint in root.findall("joint"):
        limit = joint.find("limit")
        if joint.get("name") in skip or joint.get("type") == "fixed":
            continue
        if limit is None:
            if joint.get("type") == "continuous":
                out["none"].append(joint.get("name"))
            continue
        for key in ("velocity", "effort"):
            if limit.get(key) is not None and float(limit.get(key)) == 0.0:
                out[key].append(joint.get("name"))
        if joint.get("type") in ("revolute", "prismatic"):
            if float(limit.get("lower", "0")) == float(limit.get("upper", "0")):
                out["range"].append(joint.get("name"))
    return out


def inertia_problem(inertia: np.ndarray) -> str | None:
    r"""What makes a rotational inertia [kg m^2] not a body's, or None.

    A body's inertia is symmetric positive semi-definite and its principal
    moments :math:`I_1 \le I_2 \le I_3` satisfy the triangle inequality
    :math:`I_1 + I_2 \ge I_3` (each moment is a sum of two of the three
    second moments of the mass, :math:`I_z = \int x^2 + y^2\,dm`), to
    rounding (:data:`TRIANGLE_TOLERANCE` of :math:`I_3`).
    """
    eig = np.linalg.eigvalsh(inertia)
    moments = [float(f"{e:.4g}") for e in eig]
    if eig.min() < -1e-9 * float(np.abs(eig).max()) - 1e-12:  # beyond rounding
        return f"the inertia is not positive semi-definite (eigenvalues {moments} kg m^2)"
    if eig[0] + eig[1] < eig[2] * (1.0 - TRIANGLE_TOLERANCE):
        return (
            f"the principal moments {moments} kg m^2 break the triangle inequality "
            "(the two smaller must add up to at least the largest)"
        )
    return None


def check_inertials(root: ET.Element, path: Path) -> None:
    """Refuse a link whose ``<inertial>`` is not a physical body, naming the link.

    Expected: a finite mass >= 0 [kg] and a finite rotational inertia
    [kg m^2] that a body can have (:func:`inertia_problem`; a point mass has
    a zero inertia).  A zero mass is a massless link (a tool or sensor frame,
    such as the UR arms' ``tool0``) only with a zero inertia.
    """
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        where = f"{path}: link {link.get('name')!r}: <inertial>"
        el = inertial.find("mass")
        text = el.get("value", "") if el is not None else "0"
        el = inertial.find("inertia")
        given = {k: el.get(k, "0") if el is not None else "0" for k in keys}
        try:
            mass = float(text)
            xx, xy, xz, yy, yz, zz = (float(given[k]) for k in keys)
        except ValueError:
            raise ModelError(
                f"{where}: expected numbers, got mass {text!r} and inertia {given}",
                field="urdf",
            ) from None
        inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        if not (math.isfinite(mass) and mass >= 0.0 and np.all(np.isfinite(inertia))):
            raise ModelError(
                f"{where}: expected a finite mass >= 0 [kg] and a finite inertia, got mass "
                f"{text} and inertia {given}",
                field="urdf",
            )
        problem = inertia_problem(inertia)
        if problem:
            raise ModelError(f"{where}: {problem}; expected a physical body", field="urdf")
        if mass == 0.0 and np.any(inertia != 0.0):
            raise ModelError(
                f"{where}: a zero mass with a nonzero inertia {given}; expected a mass > 0 [kg], "
                "or a zero inertia for a massless link",
                field="urdf",
            )
