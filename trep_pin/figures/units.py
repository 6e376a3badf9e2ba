r"""Units of the plotted quantities: :math:`\Delta\xi`, :math:`\det(J J^T)`, :math:`\det J_{vs}`."""

from __future__ import annotations

from ..outputs import milli
from ..robot import Robot
from ..task import POSITION_AXES

__all__ = ["det_JJt_unit", "det_Jvs_unit", "deflection_unit", "units"]

_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def _power(base: str, exponent: int) -> str:
    if exponent == 0:
        return ""
    return base if exponent == 1 else base + str(exponent).translate(_SUPERSCRIPT)


def deflection_unit(robot: Robot) -> str:
    r"""Unit of the base deflection :math:`\Delta\xi` as plotted (scaled by 1e3).

    ``mm`` for a prismatic base, ``mrad`` for a revolute one, ``mm, mrad`` for both.
    """
    return milli(robot.deflection_unit)


def _row_metres(robot: Robot) -> list[int]:
    """Length exponent of each task row: 1 for a position axis [m], 0 for an orientation axis."""
    return [1 if a in POSITION_AXES else 0 for a in robot.task.axes]


def det_JJt_unit(robot: Robot) -> str:
    r"""Unit of :math:`\det(J J^T)`.

    An entry of :math:`J` is (task row unit) / (joint unit): m or 1 per rad
    for a revolute joint, 1 or 1/m per metre for a prismatic one.
    :math:`J J^T` has one unit per entry only if the arm joints are all of
    one kind: m^(2 p) for revolute joints (``p`` position axes),
    m^(-2 o) for prismatic ones (``o`` orientation axes); mixed: no unit.
    """
    kinds = {robot.is_prismatic(j) for j in robot.arm_joints}
    rows = _row_metres(robot)
    if kinds == {False}:
        return _power("m", 2 * sum(rows))
    if kinds == {True}:
        return _power("m", -2 * rows.count(0)) or "-"
    return ""


def det_Jvs_unit(robot: Robot) -> str:
    r"""Unit of :math:`\det J_{vs}`, :math:`J_{vs} = [J; H_{bm}]`.

    Length exponents, rows plus columns: a position row of :math:`J` 1, an
    orientation row 0; a row of :math:`H_{bm}` kg m for a prismatic base
    coordinate, kg m^2 for a revolute one; a revolute arm column 0 (per
    rad), a prismatic one -1 (per m).  kg m^3 on TREP-R, kg m^4 for a 6-D
    pose on a translating base.
    """
    metres = sum(_row_metres(robot))
    metres += sum(1 if robot.is_prismatic(b) else 2 for b in robot.base_joints)
    metres -= sum(robot.is_prismatic(j) for j in robot.arm_joints)
    return "·".join(u for u in (_power("kg", robot.k), _power("m", metres)) if u)


def units(found: set[str]) -> str:
    """The units found over several runs in one label, e.g. ``mm / mrad``; empty ones left out."""
    return " / ".join(sorted(u for u in found if u))
