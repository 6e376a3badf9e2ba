r"""Where a joint path crosses singularities: along the path, and inside each map's slice.

A :class:`~.map.SingularityMap` is a *slice* of joint space: the held joints
at fixed values, the free ones over a grid.  A path :math:`q(t)` (a
simulated run, a run's ``timeseries.csv`` or a kinematic rollout,
:class:`~trep_pin.rollout.RolloutResult`) moves every joint, held ones
included, so where its task-space trace meets a curve drawn on a slice says
nothing unless the arm is in that slice at that moment.  Here:

* **Along the path**, in full joint space: the crossings of algorithmic
  singularities are the sign changes of :math:`\det J_{vs}(q(t))`
  (:func:`~trep_pin.rollout.sign_changes`, linear interpolation between
  samples); the closest approach to a kinematic singularity is the minimum of
  :math:`\det(JJ^T)(q(t))`.  Where :math:`J_{vs}` is not square there is no
  sign to change: the minimum of the measure :math:`w_{as}` is reported.
* **In a slice**: the path lies in a slice at the times where every held
  joint is within a tolerance of its held value,
  :math:`|q_j(t) - v_j| \le \delta_j` (revolute joints modulo :math:`2\pi`;
  :data:`SLICE_TOLERANCE` by default).  A crossing of the path counts as a
  crossing of the slice's curves only at such a time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..robot import Robot
from ..rollout import RolloutResult
from .map import SingularityMap, SingularityMapError, is_revolute
from .outline import true_runs
from .tolerance import SLICE_TOLERANCE


class Interval(NamedTuple):
    """A stretch of time [s], both ends included."""

    start: float
    end: float


@dataclass(frozen=True)
class PathCrossings:
    r"""Singularities along a joint path, in full joint space.

    Attributes:
        source: Where the path came from (``"simulation"``, ``"rollout"``, a run folder).
        t_end: Last time of the path [s].
        crossings: Times [s] where :math:`\det J_{vs}` changes sign (empty
            where :math:`J_{vs}` is not square).
        square: Whether :math:`J_{vs}` is square (``det_Jvs`` defined).
        closest_algorithmic: Time [s] and value of the smallest
            :math:`|\det J_{vs}|` (or :math:`w_{as}`) along the path.
        algorithmic_median: Median of :math:`|\det J_{vs}|` (or :math:`w_{as}`) along the path.
        closest_kinematic: Time [s] and value of the smallest :math:`\det(JJ^T)`.
        kinematic_median: Median of :math:`\det(JJ^T)` along the path.
    """

    source: str
    t_end: float
    crossings: np.ndarray
    square: bool
    closest_algorithmic: tuple[float, float]
    algorithmic_median: float
    closest_kinematic: tuple[float, float]
    kinematic_median: float

    @property
    def count(self) -> int:
        """Number of crossings of algorithmic singularities."""
        return len(self.crossings)

    @property
    def first(self) -> float | None:
        """Time of the first crossing [s], ``None`` without one."""
        return float(self.crossings[0]) if len(self.crossings) else None


@dataclass(frozen=True)
class SliceVisit:
    """When a path lies in one map's slice, and the crossings it makes there.

    Attributes:
        name: The map's name (``joint1=139deg``).
        label: The map's label (``joint1 = 139°``).
        held: The held joints and their values [rad or m].
        tolerance: Tolerance of each held joint [rad or m].
        intervals: Times the path lies in the slice.
        crossings: Times [s] of the path's crossings made while in the slice.
        held_range: Smallest and largest value of each held joint along the path [rad or m].
    """

    name: str
    label: str
    held: dict[str, float]
    tolerance: dict[str, float]
    intervals: list[Interval]
    crossings: np.ndarray
    held_range: dict[str, tuple[float, float]]

    @property
    def visited(self) -> bool:
        """Whether the path lies in the slice at some time."""
        return bool(self.intervals)


def _abs_min(t: np.ndarray, x: np.ndarray) -> tuple[tuple[float, float], float]:
    a = np.abs(np.asarray(x, dtype=float))
    ok = np.isfinite(a)
    if not ok.any():
        return (math.nan, math.nan), math.nan
    i = int(np.flatnonzero(ok)[np.argmin(a[ok])])
    return (float(t[i]), float(a[i])), float(np.median(a[ok]))


def path_crossings(path: RolloutResult) -> PathCrossings:
    """Crossings of algorithmic singularities and closest kinematic approach along ``path``."""
    t = np.asarray(path.t, dtype=float)
    if t.size == 0:
        raise SingularityMapError(f"{path.source}: the joint path is empty")
    square = bool(np.isfinite(path.det_Jvs).any())
    alg = path.det_Jvs if square else path.as_measure
    closest_alg, alg_median = _abs_min(t, alg)
    closest_kin, kin_median = _abs_min(t, path.det_JJt)
    return PathCrossings(
        source=path.source,
        t_end=float(t[-1]),
        crossings=path.crossings() if square else np.empty(0),
        square=square,
        closest_algorithmic=closest_alg,
        algorithmic_median=alg_median,
        closest_kinematic=closest_kin,
        kinematic_median=kin_median,
    )


def slice_tolerance(robot: Robot, smap: SingularityMap, revolute: float, prismatic: float):
    """Tolerance of each held joint of ``smap``: ``revolute`` [rad] or ``prismatic`` [m]."""
    for what, v in (("revolute", revolute), ("prismatic", prismatic)):
        if not (v > 0.0 and math.isfinite(v)):
            raise SingularityMapError(f"slice tolerance ({what}): expected > 0, got {v}")
    return {j: revolute if is_revolute(robot, j) else prismatic for j in smap.fixed}


def _offset(robot: Robot, joint: str, values: np.ndarray, held: float) -> np.ndarray:
    d = np.asarray(values, dtype=float) - held
    if is_revolute(robot, joint):
        d = (d + math.pi) % (2.0 * math.pi) - math.pi
    return d


def slice_visit(
    robot: Robot,
    smap: SingularityMap,
    path: RolloutResult,
    tolerance: dict[str, float] | None = None,
) -> SliceVisit:
    """When ``path`` lies in the slice of ``smap`` and which of its crossings happen there.

    Args:
        robot: The robot of the map and the path.
        smap: The map (its held joints and values).
        path: The joint path and the measures along it.
        tolerance: Tolerance of each held joint [rad or m]; default :data:`SLICE_TOLERANCE`.
    """
    if tolerance is None:
        tolerance = slice_tolerance(robot, smap, **SLICE_TOLERANCE)
    arm = list(robot.arm_joints)
    t = np.asarray(path.t, dtype=float)
    inside = np.ones(t.shape[0], dtype=bool)
    crossings = path.crossings()
    at_crossing = np.ones(crossings.shape[0], dtype=bool)
    held_range = {}
    for j, v in smap.fixed.items():
        col = path.q[:, arm.index(j)]
        held_range[j] = (float(np.min(col)), float(np.max(col)))
        inside &= np.abs(_offset(robot, j, col, v)) <= tolerance[j]
        at_crossing &= np.abs(_offset(robot, j, np.interp(crossings, t, col), v)) <= tolerance[j]
    intervals = [Interval(float(t[r.start]), float(t[r.stop - 1])) for r in true_runs(inside, 1)]
    return SliceVisit(
        name=smap.name,
        label=smap.label,
        held=dict(smap.fixed),
        tolerance=dict(tolerance),
        intervals=intervals,
        crossings=crossings[at_crossing],
        held_range=held_range,
    )
