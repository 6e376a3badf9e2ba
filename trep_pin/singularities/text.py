"""The printed report of ``trep-pin singularities``: what the joint path and the slices do.

The same lines go to the terminal and, verbatim, into the recording's summary
(:func:`~trep_pin.singularities.recording.write_map_recording`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..robot import Robot
from ..rollout import RolloutResult
from .crossings import PathCrossings, SliceVisit
from .map import SingularityMap, counts_text, is_revolute, plural
from .plane_map import PlaneMap, reference_crossings


def _deg(robot: Robot, joint: str, value: float) -> str:
    """A joint value as the report shows it: degrees, or millimetres for a prismatic joint."""
    if is_revolute(robot, joint):
        return f"{math.degrees(value):.1f}°"
    return f"{value * 1e3:.1f} mm"


def _of_median(value: float, median: float) -> str:
    """``value`` as a share of the median of its measure along the path (none to give where
    the median is zero: a path at a singularity half of its time or more)."""
    if median == 0.0:
        return "its median along the path is 0 too"
    return f"{100 * value / median:.2g} % of its median along the path"


def path_lines(robot: Robot, path: RolloutResult, pc: PathCrossings) -> list[str]:
    """What the joint path does in full joint space: the sign changes of det J_vs (or the
    smallest algorithmic measure), the closest approach to a kinematic singularity, and
    where the path leaves a joint's range."""
    arm = list(robot.arm_joints)
    lines = []
    if pc.square:
        if pc.count:
            t1 = pc.first
            q1 = [float(np.interp(t1, path.t, path.q[:, i])) for i in range(robot.n)]
            where = ", ".join(f"{j} = {_deg(robot, j, v)}" for j, v in zip(arm, q1))
            lines.append(
                f"  along the path (full joint space): det J_vs changes sign "
                f"{plural(pc.count, 'time')}, first at t = {t1:.3f} s ({where})"
            )
            if pc.count > 1:
                lines.append(
                    "    all sign changes at t = "
                    + ", ".join(f"{c:.3f}" for c in pc.crossings[:20])
                    + (" ..." if pc.count > 20 else "")
                    + " s"
                )
        else:
            ta, va = pc.closest_algorithmic
            lines.append(
                f"  along the path (full joint space): det J_vs does not change sign; smallest "
                f"|det J_vs| {va:.3g} at t = {ta:.3f} s ({_of_median(va, pc.algorithmic_median)})"
            )
    else:
        ta, va = pc.closest_algorithmic
        lines.append(
            f"  along the path (full joint space): J_vs is not square, no sign to change; the "
            f"algorithmic measure w_as is smallest at t = {ta:.3f} s ({va:.3g}, "
            f"{_of_median(va, pc.algorithmic_median)})"
        )
    tk, vk = pc.closest_kinematic
    lines.append(
        f"    closest to a kinematic singularity at t = {tk:.3f} s: det(J Jᵀ) = {vk:.3g} "
        f"({_of_median(vk, pc.kinematic_median)})"
    )
    for i, j in enumerate(arm):  # a path past a joint limit is no path the arm can take
        lo, hi = robot.q_min[i], robot.q_max[i]
        out = (path.q[:, i] < lo) | (path.q[:, i] > hi)
        if out.any():
            first = float(path.t[np.argmax(out)])
            worst = float(path.q[out, i][np.argmax(np.abs(path.q[out, i] - 0.5 * (lo + hi)))])
            lines.append(
                f"    the path leaves {j}'s range [{_deg(robot, j, lo)}, {_deg(robot, j, hi)}] "
                f"at t = {first:.3f} s (up to {_deg(robot, j, worst)})"
            )
    return lines


def _slice_lines(robot: Robot, visit: SliceVisit) -> list[str]:
    """When the path lies in one slice, and which of its crossings happen there."""
    tol = ", ".join(
        f"|{j} - {_deg(robot, j, v)}| <= {_deg(robot, j, visit.tolerance[j])}"
        for j, v in visit.held.items()
    )
    if not visit.visited:
        ranges = ", ".join(
            f"{j} from {_deg(robot, j, lo)} to {_deg(robot, j, hi)}"
            for j, (lo, hi) in visit.held_range.items()
        )
        return [
            f"    the path never lies in this slice ({tol} nowhere; {ranges} along it): "
            "none of its curves is crossed, the reference drawn on this map is not the arm's path"
        ]
    spans = "; ".join(f"[{a:.3f}, {b:.3f}]" for a, b in visit.intervals)
    lines = [f"    the path lies in this slice ({tol}) for t in {spans} s"]
    if len(visit.crossings):
        times = ", ".join(f"{c:.3f}" for c in visit.crossings)
        lines.append(f"    and crosses this slice's algorithmic curves there, at t = {times} s")
    else:
        lines.append("    and crosses none of this slice's algorithmic curves there")
    return lines


def slices_lines(
    robot: Robot,
    maps: Sequence[SingularityMap],
    visits: Sequence[SliceVisit],
    resolution: int,
    seconds: float,
) -> list[str]:
    """The report's slice geometry: the grid, then each map's counts and the path's visits."""
    free = ", ".join(maps[0].free)
    held = ", ".join(maps[0].fixed)
    lines = [
        f"slice geometry: {plural(len(maps), 'map')} of {robot!r}, {resolution} x "
        f"{resolution} grid over {free} with {held} held, base at equilibrium, "
        f"in {seconds:.2f} s"
    ]
    for smap, visit in zip(maps, visits):
        lines.append(f"  {smap.label}: {counts_text(smap)}")
        lines += _slice_lines(robot, visit)
    return lines


def _at(pmap: PlaneMap, field: np.ndarray) -> tuple[float, str]:
    """The smallest ``|field|`` over the reached nodes and where it is, in world metres."""
    a = np.where(pmap.reached, np.abs(field), np.inf)
    j, i = np.unravel_index(int(np.argmin(a)), a.shape)
    p = ", ".join(f"{c:.3f}" for c in pmap.grid.points[j, i])
    return float(field[j, i]), f"({p}) m"


def plane_lines(robot: Robot, pmap: PlaneMap, units: dict[str, str], seconds: float) -> list[str]:
    """The report's plane map: the plane and its grid, what the IK reached, where each
    measure is smallest."""
    g = pmap.grid
    held = "orientation held at the path's start, " if robot.task.orientation_axes else ""
    reached, nodes = int(pmap.reached.sum()), pmap.reached.size
    unit = {k: f" {u}" if u else "" for k, u in units.items()}
    lines = [
        f"plane map: {g.plane.describe()}, a {g.side:.3g} m square around the path "
        f"({g.us.size} x {g.vs.size} nodes, {g.spacing * 1e3:.3g} mm apart), {held}base at "
        f"equilibrium, in {seconds:.2f} s",
        f"  the damped IK continued from the start reaches {reached} of {nodes} nodes "
        f"({100.0 * reached / nodes:.0f} %); the others are out of the arm's reach, past a "
        "joint limit, or reachable only in another configuration (another branch of the "
        "inverse kinematics, another self-motion)",
    ]
    if pmap.path_offset > 1e-6:
        lines.append(
            f"  the path is up to {pmap.path_offset * 1e3:.3g} mm off the plane (drawn projected)"
        )
    v, where = _at(pmap, pmap.det_JJt)
    top = float(np.nanmax(pmap.det_JJt))
    lines.append(f"  det(J Jᵀ): smallest {v:.3g}{unit['det_JJt']} at {where} (largest {top:.3g})")
    v, where = _at(pmap, pmap.algorithmic)
    if pmap.square:
        lines.append(
            f"  det J_vs changes sign along {plural(len(pmap.zero_curves), 'curve')} of the "
            f"plane; smallest |det J_vs| {abs(v):.3g}{unit['det_Jvs']} at {where}"
        )
    else:
        top = float(np.nanmax(pmap.det_HPH))
        lines.append(
            f"  det(H_bm P H_bmᵀ) (J_vs not square): smallest {v:.3g}{unit['det_HPH']} at "
            f"{where} (largest {top:.3g})"
        )
    return lines + _along_reference(pmap)


def _along_reference(pmap: PlaneMap) -> list[str]:
    """Where the map's det J_vs changes sign along the reference, to set beside the joint
    path's crossings (nothing unless J_vs is square and the reference lies in the plane)."""
    if not pmap.square or pmap.path_t is None or pmap.path_offset > 1e-6:
        return []
    times = reference_crossings(pmap)
    if not len(times):
        return ["    on the map, the reference crosses no curve of det J_vs = 0"]
    shown = ", ".join(f"{c:.3f}" for c in times[:20]) + (" ..." if len(times) > 20 else "")
    return [f"    on the map, the reference crosses det J_vs = 0 at t = {shown} s"]
