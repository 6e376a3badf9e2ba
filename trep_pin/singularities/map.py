r"""One singularity map: :class:`SingularityMap` and :func:`singularity_map`.

The held joints are checked against the robot, the free joints span a grid
over their ranges, and the fields of :mod:`.measures` sampled on it give the
algorithmic and kinematic singularities (:mod:`.contours`, :mod:`.zeros`) and
the workspace boundary (:mod:`.outline`), all mapped to task coordinates.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..exceptions import TrepPinError
from ..robot import Robot
from .contours import through_points, zero_curves
from .measures import Measures, Sampler
from .outline import limit_edges, workspace_outline
from .zeros import find_zeros


class SingularityMapError(TrepPinError):
    """Bad input to a singularity map: joints, fixed values, ranges or dimensions."""


@dataclass(frozen=True, eq=False)
class SingularityMap:
    r"""Singular sets of one map, in task and joint coordinates.

    Attributes:
        fixed: The held arm joints and their values [rad or m], in arm order.
        algorithmic: Algorithmic singularities in task coordinates [m], each
            curve of shape (N, m).  An isolated point (general measure,
            non-square :math:`J_{vs}`) is a curve of one vertex.
        algorithmic_q: The same curves in arm joint coordinates, (N, n).
        kinematic: Isolated kinematic singularities, tip positions (K, m) [m].
        kinematic_q: The same points in arm joint coordinates, (K, n).
        boundary: Outline of the reachable region (N, m) [m]: pieces of the
            fold curves :math:`\det J_{free} = 0`, then of the joint-limit edges.
        boundary_q: The same curves in arm joint coordinates, (N, n).
        joints: Arm joint names, the order of the columns of the ``*_q`` arrays.
        axes: Task axes, the order of the columns of the task arrays.
        label: Human-readable fixed values, e.g. ``"joint1 = 45°"``.
        measure: ``"det_Jvs"`` (square :math:`J_{vs}`) or ``"det_HPH"``
            (:math:`\det(H_{bm} P H_{bm}^T)`).
        ranges: Grid range of each free joint [rad or m].
        kinematic_curves: Kinematic singularities that form curves (N, m), usually none.
        kinematic_curves_q: The same in arm joint coordinates, (N, n).
    """

    fixed: dict[str, float]
    algorithmic: list[np.ndarray]
    algorithmic_q: list[np.ndarray]
    kinematic: np.ndarray
    kinematic_q: np.ndarray
    boundary: list[np.ndarray]
    boundary_q: list[np.ndarray]
    joints: tuple[str, ...]
    axes: tuple[str, ...]
    label: str
    measure: str = "det_Jvs"
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    kinematic_curves: list[np.ndarray] = field(default_factory=list)
    kinematic_curves_q: list[np.ndarray] = field(default_factory=list)

    @property
    def free(self) -> tuple[str, ...]:
        """The joints that span the map, in arm order."""
        return tuple(j for j in self.joints if j not in self.fixed)

    @property
    def name(self) -> str:
        """The fixed values in ASCII, e.g. ``joint1=45deg`` (the CSV's ``map`` column)."""
        text = self.label.replace(" = ", "=").replace("°", "deg").replace(" m", "m")
        return text.replace(", ", ";")

    @property
    def slug(self) -> str:
        """The fixed values as an entity path part, e.g. ``joint1_45deg``."""
        text = self.name.replace("=", "_").replace(";", "__")
        return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)

    def __repr__(self) -> str:
        return f"SingularityMap({self.label}: {counts_text(self)})"


def plural(count: int, word: str) -> str:
    """``count`` and ``word``, with an ``s`` unless the count is one: ``"3 curves"``."""
    return f"{count} {word}" + ("" if count == 1 else "s")


def counts_text(smap: SingularityMap) -> str:
    """What a map holds, in words: ``"3 algorithmic curves (893 points), 1 kinematic point,
    5 boundary curves"`` (isolated algorithmic points and kinematic curves only if any)."""
    alg_curves = sum(1 for c in smap.algorithmic if len(c) > 1)
    alg_points = sum(1 for c in smap.algorithmic if len(c) == 1)
    vertices = sum(len(c) for c in smap.algorithmic if len(c) > 1)
    parts = [f"{plural(alg_curves, 'algorithmic curve')} ({plural(vertices, 'point')})"]
    if alg_points:
        parts.append(plural(alg_points, "isolated algorithmic point"))
    parts.append(plural(len(smap.kinematic), "kinematic point"))
    if smap.kinematic_curves:
        parts.append(plural(len(smap.kinematic_curves), "kinematic curve"))
    parts.append(plural(len(smap.boundary), "boundary curve"))
    return ", ".join(parts)


def is_revolute(robot: Robot, joint: str) -> bool:
    """Whether an arm joint turns (values in radians, shown in degrees) rather than slides."""
    return not robot.is_prismatic(joint)


def _format_value(robot: Robot, joint: str, value: float) -> str:
    if is_revolute(robot, joint):
        return f"{joint} = {math.degrees(value):.6g}°"
    return f"{joint} = {value:.6g} m"


def _check_fixed(robot: Robot, fixed: dict[str, float]) -> dict[str, float]:
    if not isinstance(fixed, dict):
        raise SingularityMapError(
            f"fixed: expected a mapping {{joint: value}}, got {type(fixed).__name__}"
        )
    arm = list(robot.arm_joints)
    for j in fixed:
        if j not in arm:
            raise SingularityMapError(f"fixed: unknown arm joint {j!r}; arm joints are {arm}")
    count = robot.n - robot.m
    if len(fixed) != count:
        raise SingularityMapError(
            f"fixed: expected n - m = {robot.n} - {robot.m} = {count} held arm joints "
            f"(the other {robot.m} span the map), got {len(fixed)}: {list(fixed)}; "
            f"arm joints are {arm}"
        )
    out = {}
    for j in arm:
        if j not in fixed:
            continue
        try:
            v = float(fixed[j])
        except (TypeError, ValueError):
            raise SingularityMapError(f"fixed: {j}: expected a number, got {fixed[j]!r}") from None
        i = arm.index(j)
        lo, hi = robot.q_min[i], robot.q_max[i]
        if not math.isfinite(v):
            raise SingularityMapError(f"fixed: {j}: expected a finite value, got {v}")
        if not lo - 1e-9 <= v <= hi + 1e-9:
            show = (lambda x: f"{math.degrees(x):.4g}°") if is_revolute(robot, j) else str
            raise SingularityMapError(
                f"fixed: {j} = {show(v)} is outside its joint range [{show(lo)}, {show(hi)}]"
            )
        out[j] = v
    return out


def _free_ranges(
    robot: Robot, free: list[str], ranges: dict[str, tuple[float, float]] | None
) -> list[tuple[float, float]]:
    ranges = dict(ranges or {})
    for j in ranges:
        if j not in free:
            raise SingularityMapError(
                f"ranges: {j!r} is not a free joint of this map; free joints are {free}"
            )
    out = []
    arm = list(robot.arm_joints)
    for j in free:
        i = arm.index(j)
        lo, hi = ranges.get(j, (robot.q_min[i], robot.q_max[i]))
        lo, hi = float(lo), float(hi)
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise SingularityMapError(
                f"{j}: the joint has no finite range [{lo}, {hi}]; give ranges={{{j!r}: (lo, hi)}}"
            )
        if not hi > lo:
            raise SingularityMapError(f"ranges: {j}: expected lo < hi, got ({lo}, {hi})")
        out.append((lo, hi))
    return out


def singularity_map(
    robot: Robot,
    fixed: dict[str, float],
    resolution: int = 400,
    *,
    ranges: dict[str, tuple[float, float]] | None = None,
) -> SingularityMap:
    r"""Algorithmic and kinematic singularities and the workspace boundary of one map.

    Args:
        robot: The robot; the map needs ``m = 2`` task coordinates (a plane).
        fixed: Held arm joints and their values [rad or m]: exactly ``n - m``
            of them, inside their joint ranges.
        resolution: Grid nodes along each free joint (``>= 16``).
        ranges: Grid range of some free joints [rad or m] instead of their
            joint limits, e.g. ``{"joint3": (-math.pi, math.pi)}`` for a
            full turn.

    Raises:
        SingularityMapError: Unknown or wrongly counted fixed joints, values
            outside the joint ranges, a task that is not planar, a bad range
            or resolution, or a :math:`J_{vs}` with more rows than columns.
    """
    _check_dimensions(robot, resolution)
    fixed = _check_fixed(robot, fixed)
    arm = list(robot.arm_joints)
    free = [j for j in arm if j not in fixed]
    bounds = _free_ranges(robot, free, ranges)
    periodic = np.array([is_revolute(robot, j) for j in free])
    q_fixed = np.zeros(robot.n)
    for j, v in fixed.items():
        q_fixed[arm.index(j)] = v
    sampler = Sampler(robot, q_fixed, np.array([arm.index(j) for j in free]))
    square = robot.n == robot.m + robot.k
    sets = _singular_sets(Measures(sampler, square), bounds, periodic, resolution)
    alg_q = [sampler.q(C) for C in sets.algorithmic]
    kin_q = sampler.q(sets.kinematic) if len(sets.kinematic) else np.empty((0, robot.n))
    kc_q = [sampler.q(C) for C in sets.kinematic_curves]
    return SingularityMap(
        fixed=fixed,
        algorithmic=[sampler.tips(Q) for Q in alg_q],
        algorithmic_q=alg_q,
        kinematic=sampler.tips(kin_q) if len(kin_q) else np.empty((0, robot.m)),
        kinematic_q=kin_q,
        boundary=sets.boundary,
        boundary_q=sets.boundary_q,
        joints=tuple(arm),
        axes=tuple(robot.task.axes),
        label=", ".join(_format_value(robot, j, v) for j, v in fixed.items()),
        measure="det_Jvs" if square else "det_HPH",
        ranges={j: (float(a), float(b)) for j, (a, b) in zip(free, bounds)},
        kinematic_curves=[sampler.tips(Q) for Q in kc_q],
        kinematic_curves_q=kc_q,
    )


def _check_dimensions(robot: Robot, resolution: int) -> None:
    """A planar task, a grid of at least 16 x 16 nodes and a constraint (7) that can be met."""
    if robot.m != 2:
        raise SingularityMapError(
            f"singularity maps are drawn in a plane: expected m = 2 task coordinates, "
            f"got m = {robot.m} ({list(robot.task.axes)})"
        )
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)):
        raise SingularityMapError(f"resolution: expected an integer, got {resolution!r}")
    if resolution < 16:
        raise SingularityMapError(f"resolution: expected at least 16 grid nodes, got {resolution}")
    if robot.k > robot.n - robot.m:
        raise SingularityMapError(
            f"J_vs = [J; H_bm] has {robot.m + robot.k} rows and only {robot.n} columns: "
            f"the vibration suppression constraint (7) cannot be met in any configuration "
            f"(expected k <= n - m = {robot.n - robot.m})"
        )


class _FreeSets(NamedTuple):
    """The singular sets of a map in free-joint coordinates, the boundary also mapped."""

    algorithmic: list[np.ndarray]  # curves (N, 2); an isolated point is a curve of one
    kinematic: np.ndarray  # isolated points (K, 2)
    kinematic_curves: list[np.ndarray]  # (N, 2)
    boundary_q: list[np.ndarray]  # arm joint coordinates (N, n)
    boundary: list[np.ndarray]  # task coordinates (N, 2) [m]


def _singular_sets(
    meas: Measures, bounds: list[tuple[float, float]], periodic: np.ndarray, resolution: int
) -> _FreeSets:
    """Sample the fields on a ``resolution`` x ``resolution`` grid over ``bounds``; find the
    algorithmic and kinematic singularities and the workspace boundary on it."""
    sampler = meas.s
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    xs = np.linspace(lo[0], hi[0], resolution)
    ys = np.linspace(lo[1], hi[1], resolution)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1)  # (ny, nx, 2), grid[j, i] = (xs[i], ys[j])
    fields = {
        key: v.reshape(resolution, resolution, *v.shape[1:])
        for key, v in meas.all(grid.reshape(-1, 2)).items()
    }
    h = np.array([xs[1] - xs[0], ys[1] - ys[0]])

    # algorithmic singularities
    if meas.square:
        alg_F = zero_curves(xs, ys, fields["algorithmic"], meas.det_Jvs)
    else:
        pts, curves = find_zeros(
            grid, fields["algorithmic"], meas.algorithmic_residual, lo, hi, h, periodic
        )
        alg_F = curves + [p[None, :] for p in pts]

    # kinematic singularities: isolated points, and curves where they form curves
    kin_F, kin_curves_F = find_zeros(
        grid, fields["kinematic"], meas.kinematic_residual, lo, hi, h, periodic
    )

    # workspace boundary: the outline of the grid's image, made of pieces of the
    # fold curves det J_free = 0 (which hold the kinematic singularities) and of
    # the joint-limit edges
    folds_F = through_points(zero_curves(xs, ys, fields["free"], meas.det_free), kin_F, h)
    edges_F = limit_edges(xs, ys, bounds, periodic)
    bnd_q, bnd_p = workspace_outline(sampler, folds_F + edges_F, fields["tip"])

    if meas.square:  # J_vs = [J; H_bm] is singular where J is: the curves cross there
        alg_F = through_points(alg_F, kin_F, h)
    return _FreeSets(alg_F, kin_F, kin_curves_F, bnd_q, bnd_p)
