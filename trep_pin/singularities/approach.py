"""How close a reference path comes to a map's algorithmic singularities."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .map import SingularityMap
from .outline import true_runs

#: Default distance [m] under which the reference path counts as close to a singularity.
NEAR = 0.005


def distance_to_curves(points: np.ndarray, curves: Sequence[np.ndarray]) -> np.ndarray:
    """Distance [m] from each point (P, m) to the nearest of the polylines ``curves``.

    A curve of one vertex counts as a point.  Returns ``inf`` when there are no curves.
    """
    points = np.asarray(points, dtype=float)
    curves = [np.asarray(c, dtype=float) for c in curves if len(c)]
    if not curves:
        return np.full(points.shape[0], np.inf)
    A = np.concatenate([c[:-1] if len(c) > 1 else c for c in curves])
    B = np.concatenate([c[1:] if len(c) > 1 else c for c in curves])
    D = B - A
    DD = np.maximum(np.sum(D * D, axis=1), 1e-300)
    out = np.empty(points.shape[0])
    chunk = max(1, 2_000_000 // max(1, A.shape[0]))
    for s in range(0, points.shape[0], chunk):
        P = points[s : s + chunk, None, :]
        t = np.clip(np.sum((P - A) * D, axis=2) / DD, 0.0, 1.0)
        d = P - A - t[:, :, None] * D
        out[s : s + chunk] = np.sqrt(np.min(np.sum(d * d, axis=2), axis=1))
    return out


class Passage(NamedTuple):
    """A stretch of a path within the tolerance of an algorithmic singularity.

    Attributes:
        start: First path time within the tolerance [s].
        end: Last path time within the tolerance [s].
        distance: Closest approach in the stretch [m].
        time: Path time of that closest approach [s].
    """

    start: float
    end: float
    distance: float
    time: float


@dataclass(frozen=True)
class Approach:
    """Where a reference path comes closest to a map's algorithmic singularities.

    Attributes:
        distance: Closest approach [m].
        time: Path time of the closest approach [s].
        point: Reference point there [m].
        passages: The stretches of the path within ``tolerance``, in time order.
        tolerance: The threshold [m].
    """

    distance: float
    time: float
    point: np.ndarray
    passages: list[Passage]
    tolerance: float


def closest_approach(
    smap: SingularityMap,
    reference: np.ndarray,
    times: np.ndarray,
    tolerance: float = NEAR,
    sample: Callable[[float], np.ndarray] | None = None,
) -> Approach | None:
    """Closest approach of a path to the algorithmic singularities of a map.

    Args:
        smap: The map.
        reference: Path points (P, m) [m] at ``times`` (P,) [s].
        tolerance: Distance [m] under which a stretch of the path is reported.
        sample: The path as a function of time, to resample each closest
            approach finely (optional).

    Returns:
        ``None`` when the map has no algorithmic singularity.
    """
    if not smap.algorithmic:
        return None
    reference = np.asarray(reference, dtype=float)
    times = np.asarray(times, dtype=float)
    d = distance_to_curves(reference, smap.algorithmic)
    minima = [int(np.argmin(d))]
    runs = true_runs(d < tolerance, 1)
    minima += [r.start + int(np.argmin(d[r])) for r in runs]
    found = {}
    for i in set(minima):
        t, p, dist = float(times[i]), reference[i].copy(), float(d[i])
        if sample is not None and len(times) > 1:
            a, b = times[max(i - 1, 0)], times[min(i + 1, len(times) - 1)]
            ts = np.linspace(a, b, 201)
            ps = np.array([np.asarray(sample(float(u)), dtype=float) for u in ts])
            ds = distance_to_curves(ps, smap.algorithmic)
            j = int(np.argmin(ds))
            if ds[j] < dist:
                t, p, dist = float(ts[j]), ps[j], float(ds[j])
        found[i] = (dist, t, p)
    passages = []
    for r in runs:
        i = r.start + int(np.argmin(d[r]))
        dist, t, _ = found[i]
        passages.append(Passage(float(times[r.start]), float(times[r.stop - 1]), dist, t))
    dist, t, p = found[minima[0]]
    return Approach(dist, t, p, passages, float(tolerance))
