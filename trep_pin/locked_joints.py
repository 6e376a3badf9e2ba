"""Joints held fixed (a recipe's ``robot.locked_joints``): checked, and reduced away.

:func:`joint_locks` checks the values asked for against the URDF and adds
the joints that mimic a locked one; :func:`reduce_model` holds them at their
values in the Pinocchio model.  :func:`trep_pin.urdf.load_model` does both.
Errors are :class:`~trep_pin.exceptions.ModelError` with field
``locked_joints``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pinocchio as pin

from .exceptions import ModelError

__all__ = ["joint_locks", "reduce_model"]


def joint_locks(
    root: ET.Element, locked: dict[str, float], base_joints: tuple[str, ...], path: Path
) -> dict[str, float]:
    """Validate ``locked_joints`` against the URDF; add the mimics of locked joints."""
    joints = {j.get("name"): j for j in root.iter("joint")}
    movable = [n for n, j in joints.items() if j.get("type") not in ("fixed", "floating", "planar")]
    out = {}
    for name, value in locked.items():
        if name not in movable:
            raise ModelError(
                f"{path}: locked_joints: joint {name!r} does not exist or is fixed; movable "
                f"joints are {movable}",
                field="locked_joints",
            )
        if name in base_joints:
            raise ModelError(
                f"{path}: locked_joints: {name!r} is a base joint; it cannot be locked",
                field="locked_joints",
            )
        try:
            v = float(value)
        except (TypeError, ValueError):
            v = float("nan")
        if not math.isfinite(v):
            raise ModelError(
                f"{path}: locked_joints: {name}: expected a number [rad or m], got {value!r}",
                field="locked_joints",
            )
        limit = joints[name].find("limit")
        if joints[name].get("type") != "continuous" and limit is not None:
            lo, hi = float(limit.get("lower", "0")), float(limit.get("upper", "0"))
            if (lo, hi) != (0.0, 0.0) and not lo - 1e-12 <= v <= hi + 1e-12:
                raise ModelError(
                    f"{path}: locked_joints: {name} = {v} is outside its limits [{lo}, {hi}]",
                    field="locked_joints",
                )
        out[name] = v
    return _with_mimics(joints, out, base_joints, movable, path)


def _with_mimics(joints, locked, base_joints, movable, path) -> dict[str, float]:
    """The locks with the joints that mimic a locked one, along chains in any order
    (``multiplier * value + offset``); a mimic joint locked by value must agree with its
    leader, and one whose leader moves is refused (trep-pin does not couple joints)."""
    mimics = {}
    for name, joint in joints.items():
        mimic = joint.find("mimic")
        if mimic is not None and name not in base_joints and name in movable:
            # a fixed joint's <mimic> moves nothing
            mimic_of = (float(mimic.get("multiplier", "1")), float(mimic.get("offset", "0")))
            mimics[name] = (mimic.get("joint"), *mimic_of)
    out = {k: v for k, v in locked.items() if k not in mimics}
    pending = dict(mimics)
    while pending:
        ready = {n: m for n, m in pending.items() if m[0] in out}
        if not ready:
            break
        for name, (leader, k, c) in ready.items():
            value = k * out[leader] + c
            given = locked.get(name)
            if given is not None and not math.isclose(given, value, rel_tol=1e-9, abs_tol=1e-12):
                raise ModelError(
                    f"{path}: locked_joints: {name} = {given} but it mimics {leader!r} "
                    f"({k:g} x {out[leader]:g} + {c:g} = {value:g}): give {value:g} or leave "
                    f"{name!r} out (it follows {leader!r})",
                    field="locked_joints",
                )
            out[name] = value
            del pending[name]
    for name in pending:
        root, seen = name, [name]
        while root in mimics and mimics[root][0] not in seen:
            root = mimics[root][0]
            seen.append(root)
        if root in mimics:
            why = "a cycle of <mimic> elements: remove one"
        elif root in base_joints:
            why = f"{root!r} is a base joint; trep-pin does not couple joints: remove the <mimic>"
        else:
            why = (
                f"{root!r} moves; trep-pin does not couple joints: lock {root!r} in "
                "locked_joints (robot.locked_joints), its mimics follow"
            )
        raise ModelError(
            f"{path}: joint {' mimics '.join(repr(j) for j in seen)}: {why}",
            field="locked_joints",
        )
    return out


def reduce_model(model: pin.Model, locks: dict[str, float], path: Path) -> pin.Model:
    """The model with ``locks`` held at their values (``pinocchio.buildReducedModel``).

    A locked joint named like a link (the SO-100's ``gripper``) is renamed
    for the reduction, which looks its frame up by name and cannot tell the
    two apart, and its frame gets its name back after.
    """
    q_ref = pin.neutral(model)
    ids = []
    names = [f.name for f in model.frames]
    renamed = {}
    for name, value in locks.items():
        if not model.existJointName(name):
            raise ModelError(
                f"{path}: locked_joints: {name!r} is not a joint of the model",
                field="locked_joints",
            )
        jid = model.getJointId(name)
        joint = model.joints[jid]
        if joint.nq != 1:
            raise ModelError(
                f"{path}: locked_joints: {name!r} is not a 1-DoF joint", field="locked_joints"
            )
        q_ref[joint.idx_q] = value
        ids.append(jid)
        if names.count(name) > 1:
            tmp = f"{name}#locked"
            while tmp in names:
                tmp += "#"
            model.names[jid] = tmp
            for i, f in enumerate(model.frames):
                if f.name == name and f.type == pin.FrameType.JOINT:
                    f.name = tmp
                    model.frames[i] = f
            renamed[tmp] = name
    reduced = pin.buildReducedModel(model, ids, q_ref)
    for i, f in enumerate(reduced.frames):
        if f.name in renamed:
            f.name = renamed[f.name]
            reduced.frames[i] = f
    return reduced
