r"""The ``<compliance stiffness=.. damping=..>`` element of compliant joints: read, checked,
and the base's stiffness and damping from it.

This element is trep-pin's one place for the stiffness and damping of a
compliant (base) joint; other URDF tools ignore it.  Errors are
:class:`~trep_pin.exceptions.ModelError` with field ``urdf`` (the element
itself) or ``base.joints`` (which joints carry one).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

from .exceptions import ModelError

__all__ = ["base_compliance", "parsed_compliance", "read_compliance"]


def read_compliance(urdf_path: str | Path) -> dict[str, tuple[float | None, float | None]]:
    """Read ``<compliance stiffness=".." damping=".."/>`` elements of URDF joints.

    This element is trep-pin's one place for the stiffness [N/m or N m/rad]
    and damping [N s/m or N m s/rad] of a compliant joint; other URDF tools
    ignore it.  Returns ``{joint name: (stiffness, damping)}``, None for an
    attribute the element does not give (it has no default: a base joint
    needs both, from the URDF or the recipe).
    """
    path = Path(urdf_path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"{path}: cannot read URDF: {exc}", field="urdf") from exc
    return parsed_compliance(root, path)


def parsed_compliance(root: ET.Element, path: Path) -> dict[str, tuple[float | None, float | None]]:
    """:func:`read_compliance` of a parsed URDF (``path`` for messages)."""
    out = {}
    for joint in root.iter("joint"):
        c = joint.find("compliance")
        if c is None:
            continue
        name = joint.get("name")
        if len(joint.findall("compliance")) > 1:  # which one would be a guess
            raise ModelError(
                f"{path}: joint {name!r} has {len(joint.findall('compliance'))} <compliance> "
                "elements; expected one",
                field="urdf",
            )
        try:
            out[name] = tuple(
                float(c.get(key)) if c.get(key) is not None else None
                for key in ("stiffness", "damping")
            )
        except ValueError as exc:
            raise ModelError(
                f"{path}: joint {name!r}: <compliance> stiffness and damping must be numbers",
                field="base.joints",
            ) from exc
        for key, value in zip(("stiffness", "damping"), out[name]):
            if value is not None and not (math.isfinite(value) and value >= 0.0):
                raise ModelError(
                    f'{path}: joint {name!r}: <compliance> {key}="{c.get(key)}": expected a '
                    "finite number >= 0 (a spring, a damper)",
                    field="base.joints",
                )
    return out


def base_compliance(
    compliance: Mapping[str, tuple[float | None, float | None]],
    base_joints: tuple[str, ...],
    stiffness,
    damping,
    path: Path,
    joints: set[str],
    locked=(),
) -> tuple:
    """The base stiffness and damping: those given, else the ``<compliance>`` elements'.

    Each must come from one or the other: a base joint (among ``joints``, the
    model's) without ``<compliance>``, or whose element lacks an attribute
    that is not given, is an error naming the joint and the attribute; so is a
    ``<compliance>`` on a joint of the model that is not a base joint, or on a
    fixed one (but those ``locked``, held fixed by the recipe).
    """
    given = {"stiffness": stiffness, "damping": damping}
    fixed = [j for j in compliance if j not in joints and j not in locked]
    if fixed:  # a spring on a joint that does not move: dropped, silently
        raise ModelError(
            f"{path}: joint {fixed[0]!r} carries a <compliance> element but does not move "
            "(fixed): make it prismatic or revolute and name it in base.joints, or remove "
            "its <compliance>",
            field="base.joints",
        )
    stray = [j for j in compliance if j in joints and j not in base_joints]
    if stray and base_joints and set(base_joints) <= joints:  # else Robot names the base's
        # a spring the run would drop, on a joint its servo would drive
        raise ModelError(
            f"{path}: joint{'s' if len(stray) > 1 else ''} {stray} carr"
            f"{'y' if len(stray) > 1 else 'ies'} a <compliance> element (a compliant base "
            f"joint) but base.joints names {list(base_joints)}: as an arm joint its spring "
            "would be dropped and a servo would drive it; add it to base.joints, hold it "
            "fixed (locked_joints) or remove its <compliance>",
            field="base.joints",
        )
    for b in base_joints:
        for i, key in enumerate(given):
            if (
                b not in joints
                or given[key] is not None
                or compliance.get(b, (None,) * 2)[i] is not None
            ):
                continue
            found = (
                f"has a <compliance> element without {key}; give {key} there"
                if b in compliance
                else 'has no <compliance stiffness=".." damping=".."/> element; add one'
            )
            raise ModelError(
                f"{path}: base joint {b!r} {found}, or give {key} in the recipe (base.{key})",
                field="base.joints",
            )
    values = [given[key] for key in given]
    for i, value in enumerate(values):
        if value is None:  # a joint that does not exist: Robot names it
            values[i] = [compliance.get(b, (0.0, 0.0))[i] or 0.0 for b in base_joints]
    return tuple(values)
