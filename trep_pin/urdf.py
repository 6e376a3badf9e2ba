r"""URDF files: reading, editing and loading them into a Pinocchio model.

What :class:`~trep_pin.robot.Robot` and :mod:`trep_pin.mount` need of a URDF
before it is a model: a tree of well-formed joints and physical bodies
(:mod:`trep_pin.urdf_checks`; what else Pinocchio's parser refuses, it says in
the error: :mod:`trep_pin.native_stderr`), the
``<compliance stiffness=.. damping=..>`` element of
compliant joints (:mod:`trep_pin.compliance`; other tools ignore it),
link masses replaced, ``continuous`` joints loaded as revolute ones without
limits, locked joints (and their mimics) held at a value
(:mod:`trep_pin.locked_joints`), position limits set from a recipe, a warning
for arm joints whose velocity or effort limit is 0 (no limit) and one for the
mesh files it names that cannot be found (:mod:`trep_pin.meshes`;
:func:`load_model` puts it together).  Errors are
:class:`~trep_pin.exceptions.ModelError` whose ``field`` names the recipe key
they are about (``urdf``, ``masses``, ``locked_joints``, ``base.joints``,
``joint_limits.<joint>``).
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from . import packages
from .compliance import base_compliance, parsed_compliance, read_compliance
from .exceptions import JointLimitError, ModelError
from .locked_joints import joint_locks, reduce_model
from .meshes import warn_missing_meshes
from .native_stderr import captured_stderr, parser_messages
from .urdf_checks import check_inertials, check_tree, zero_limits

__all__ = [
    "LoadedModel",
    "base_compliance",
    "check_moving_inertia",
    "load_model",
    "read_compliance",
    "set_position_limits",
]


class LoadedModel(NamedTuple):
    """A URDF loaded by :func:`load_model`.

    Attributes:
        model: The Pinocchio model (locked joints reduced away).
        path: The URDF file.
        compliance: ``{joint: (stiffness, damping)}`` of its ``<compliance>`` elements
            (None where an attribute is not given).
        locks: ``{joint: value}`` of the joints held fixed, mimics included.
    """

    model: pin.Model
    path: Path
    compliance: dict[str, tuple[float | None, float | None]]
    locks: dict[str, float]


def load_model(
    urdf: str | Path,
    base_joints: tuple[str, ...],
    masses: Mapping[str, float] | None = None,
    locked_joints: Mapping[str, float] | None = None,
    joint_limits: Mapping[str, tuple[float, float]] | None = None,
) -> LoadedModel:
    """Load a URDF whose compliant base joints are in the file (see ``Robot.from_urdf``).

    Raises:
        ModelError: The file is missing or does not parse, is not a tree of
            well-formed joints (:func:`~trep_pin.urdf_checks.check_tree`), a base
            joint is not prismatic or revolute, a link is not a physical body, a
            locked or limited joint cannot be, or Pinocchio cannot build the model.

    Warns:
        UserWarning: Arm joints whose ``velocity`` or ``effort`` is 0 (taken as
            no limit), once per kind; mesh files that cannot be found.
    """
    path = packages.resolve(urdf, "URDF")  # a path, or a package:// URI
    if path.is_dir():
        raise ModelError(f"{path} is a folder; expected a URDF file", field="urdf")
    if not path.is_file():
        raise ModelError(f"{path}: URDF file not found", field="urdf")
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"{path}: cannot read URDF: {exc}", field="urdf") from exc
    check_tree(root, path)
    compliance = parsed_compliance(root, path)
    kinds = {j.get("name"): j.get("type") for j in root.iter("joint")}
    for b in base_joints:
        if kinds.get(b) not in (None, "prismatic", "revolute"):
            raise ModelError(
                f"{path}: base joint {b!r} is a {kinds[b]} joint; expected a prismatic or "
                "revolute joint",
                field="base.joints",
            )
    warn_missing_meshes(path)
    if masses:
        _set_masses(root, masses, path)
    check_inertials(root, path)
    locks = joint_locks(root, dict(locked_joints or {}), tuple(base_joints), path)
    _warn_zero_limits(root, path, {*base_joints, *locks}, set(joint_limits or ()))
    continuous = _continuous_to_revolute(root)
    model = _build(root, path, rewritten=bool(masses or continuous))
    for name in continuous:
        if model.existJointName(name):
            i = model.joints[model.getJointId(name)].idx_q
            model.lowerPositionLimit[i], model.upperPositionLimit[i] = -np.inf, np.inf
    if locks:
        model = reduce_model(model, locks, path)
    if joint_limits:
        set_position_limits(model, joint_limits, tuple(base_joints), str(path), locks)
    return LoadedModel(model, path, compliance, locks)


def _build(root: ET.Element, path: Path, rewritten: bool) -> pin.Model:
    """Pinocchio's model of the URDF (of its tree ``root`` where it was ``rewritten``).

    What the URDF parser writes to the standard error stream (its reasons
    for refusing a file) is captured and goes into the error, or a warning.
    """
    with captured_stderr() as out:
        try:
            if rewritten:
                model = pin.buildModelFromXML(ET.tostring(root, encoding="unicode"))
            else:
                model = pin.buildModelFromUrdf(str(path))
        except Exception as exc:  # Pinocchio raises ValueError or RuntimeError
            error = exc
        else:
            error = None
    said = "; ".join(parser_messages(out.text))
    if error is not None:
        reason = f"the URDF parser says: {said}" if said else str(error)
        raise ModelError(
            f"{path}: Pinocchio cannot build a model: {reason}", field="urdf"
        ) from error
    if said:
        warnings.warn(f"{path}: the URDF parser says: {said}", stacklevel=4)
    return model


def _warn_zero_limits(root: ET.Element, path: Path, skip: set[str], ranged=()) -> None:
    """Warn once about arm joints whose URDF velocity or effort limit is 0 (no limit), once
    about the continuous ones without a ``<limit>`` (no limit either), and once about those
    with an empty range, but those given one (``ranged``, ``joint_limits``)."""
    for key, joints in zero_limits(root, skip).items():
        if key == "range":
            joints = [j for j in joints if j not in ranged]
        if joints:
            s, names = "s" if len(joints) > 1 else "", ", ".join(repr(j) for j in joints)
            warnings.warn(
                {
                    "none": f"{path}: continuous joint{s} {names} without <limit>: no "
                    "velocity or effort limit",
                    "range": f"{path}: joint{s} {names}: an empty range (lower = upper): "
                    "it cannot move; hold it fixed (locked_joints) or give it a range "
                    "(joint_limits)",
                }.get(key, f"{path}: joint{s} {names}: {key} limit 0 taken as no limit"),
                stacklevel=4,
            )


#: Position limit written for a ``continuous`` joint loaded as revolute [rad];
#: the model's limits are then set to infinity.
_UNLIMITED = 1.0e9


def _set_masses(root: ET.Element, masses: dict[str, float], path: Path) -> None:
    """Replace link masses in a URDF tree, scaling the inertia with them."""
    links = {link.get("name"): link for link in root.iter("link")}
    for name, mass in masses.items():
        if name not in links:
            raise ModelError(
                f"{path}: masses: link {name!r} does not exist; links are {list(links)}",
                field="masses",
            )
        el = links[name].find("inertial/mass")
        old = float(el.get("value", "0")) if el is not None else 0.0
        if not old > 0.0 or not float(mass) > 0.0:
            raise ModelError(
                f"{path}: masses: link {name!r}: expected a positive mass [kg] "
                f"replacing a positive <inertial> mass, got {mass} for {old}",
                field="masses",
            )
        el.set("value", repr(float(mass)))
        inertia = links[name].find("inertial/inertia")
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            if inertia is not None and inertia.get(key) is not None:
                inertia.set(key, repr(float(inertia.get(key)) * float(mass) / old))


def check_moving_inertia(model: pin.Model, path: Path) -> None:
    """Refuse a model in which some joint moves no mass: a singular joint-space inertia.

    The inertia matrix :math:`M(q)` of eq. (1) must be positive definite for
    the forward dynamics (ABA); it is checked at the neutral configuration.
    A joint whose links beyond it carry no mass and no inertia about its
    axis makes it singular.  (Statics need no such check: a run does, see
    :func:`trep_pin.recipe.build_robot`.)
    """
    M = pin.crba(model, model.createData(), pin.neutral(model))
    M = np.triu(M) + np.triu(M, 1).T  # Pinocchio fills the upper triangle
    eig, vec = np.linalg.eigh(M)
    if model.nv and not eig[0] > 1e-12 * max(float(eig[-1]), 0.0):
        i = int(np.argmax(np.abs(vec[:, 0])))
        joint = next(
            model.names[j]
            for j in range(1, model.njoints)
            if model.idx_vs[j] <= i < model.idx_vs[j] + model.nvs[j]
        )
        raise ModelError(
            f"{path}: joint {joint!r} moves no mass: the joint-space inertia matrix is singular "
            f"(smallest eigenvalue {eig[0]:.3g} of {eig[-1]:.3g}); expected the links it carries "
            "to have a mass > 0 or an inertia about its axis",
            field="urdf",
        )


def _continuous_to_revolute(root: ET.Element) -> list[str]:
    """Make ``continuous`` joints revolute (one coordinate); returns their names."""
    names = []
    for joint in root.iter("joint"):
        if joint.get("type") != "continuous":
            continue
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit", effort="0", velocity="0")
        limit.set("lower", repr(-_UNLIMITED))
        limit.set("upper", repr(_UNLIMITED))
        names.append(joint.get("name"))
    return names


def set_position_limits(
    model: pin.Model,
    position_limits: Mapping[str, tuple[float, float]],
    base_joints: tuple[str, ...],
    source: str,
    locked: Mapping[str, float] | None = None,
) -> None:
    """Set arm joints' position limits in a Pinocchio model (in place).

    For :meth:`Robot.from_urdf <trep_pin.robot.Robot.from_urdf>`: the
    robot's ``q_min``, ``q_max`` are read from the model.  The values may
    narrow the URDF's range or replace it (a continuous joint, say).

    Args:
        model: The model, before the :class:`~trep_pin.robot.Robot` is built.
        position_limits: ``{joint name: (lower, upper)}`` [rad or m].
        base_joints: The compliant joints (their range is the base's).
        source: The URDF, for messages.
        locked: Joints held fixed (not in the model any more).

    Raises:
        JointLimitError: An unknown, base or locked joint, or values that are
            not finite numbers with lower < upper.
    """
    names = list(model.names)[1:]
    arm = [j for j in names if j not in base_joints]
    for joint, value in position_limits.items():
        if joint in base_joints:
            raise JointLimitError(
                source,
                joint,
                "is a compliant base joint; its range is the base's (the URDF's limit, or "
                "robot.mount.max_deflection)",
            )
        if locked and joint in locked:
            raise JointLimitError(source, joint, "is held fixed (locked_joints)")
        if joint not in arm:
            raise JointLimitError(source, joint, f"unknown joint; arm joints are {arm}")
        try:
            lower, upper = (float(x) for x in value)
        except (TypeError, ValueError):
            raise JointLimitError(
                source, joint, f"expected [lower, upper] [rad or m], got {value!r}"
            ) from None
        if not (math.isfinite(lower) and math.isfinite(upper)):
            raise JointLimitError(source, joint, f"expected finite numbers, got {value!r}")
        if not lower < upper:
            raise JointLimitError(source, joint, f"expected lower < upper, got {value!r}")
        i = model.joints[model.getJointId(joint)].idx_q
        model.lowerPositionLimit[i] = lower
        model.upperPositionLimit[i] = upper
