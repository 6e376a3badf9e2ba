"""Maps as files: a CSV table (:func:`write_csv`) and a figure like Fig. 2 (:func:`plot_maps`)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..outputs import csv_header
from ..robot import Robot
from ..rollout import RolloutResult
from .crossings import PathCrossings, SliceVisit
from .map import SingularityMap, SingularityMapError, counts_text

#: The ``kind`` column of the CSV file.
KINDS = ("algorithmic", "kinematic", "boundary")

_COLORS = {
    "algorithmic": "#d62728",
    "kinematic": "#111111",
    "boundary": "#8c8c8c",
    "reference": "#1f5fd6",
}


def write_csv(path: str | Path, maps: Sequence[SingularityMap]) -> None:
    """Write maps in long format, one row per point.

    Columns: ``map`` (the fixed values, e.g. ``joint1=45deg``), ``kind``
    (``algorithmic``, ``kinematic`` or ``boundary``), ``curve`` (index within
    the map and kind; each isolated kinematic point is a curve of one point,
    kinematic curves follow them), ``point`` (index along the curve),
    ``q_<joint>`` for every arm joint [rad or m], ``p_<axis>`` [m].
    """
    if not maps:
        raise SingularityMapError("write_csv: expected at least one map")
    joints, axes = maps[0].joints, maps[0].axes
    for smap in maps:
        if smap.joints != joints or smap.axes != axes:
            raise SingularityMapError("write_csv: the maps are of different robots or tasks")
    header = [
        "map",
        "kind",
        "curve",
        "point",
        *(f"q_{j}" for j in joints),
        *(f"p_{a}" for a in axes),
    ]
    lines = [csv_header(header)]
    for smap in maps:
        name = csv_header([smap.name])  # quoted if it holds a comma
        groups = {
            "algorithmic": list(zip(smap.algorithmic_q, smap.algorithmic)),
            "kinematic": [
                (q[None, :], p[None, :]) for q, p in zip(smap.kinematic_q, smap.kinematic)
            ]
            + list(zip(smap.kinematic_curves_q, smap.kinematic_curves)),
            "boundary": list(zip(smap.boundary_q, smap.boundary)),
        }
        for kind in KINDS:
            for c, (Q, P) in enumerate(groups[kind]):
                values = np.hstack((Q, P))
                for i, row in enumerate(values):
                    lines.append(
                        f"{name},{kind},{c},{i}," + ",".join(f"{v:.12g}" for v in row.tolist())
                    )
    Path(path).write_text("\n".join(lines) + "\n")


def write_path_csv(path: str | Path, joint_path: RolloutResult, robot: Robot) -> None:
    """Write the joint path the crossings come from, one row per sample.

    Columns: ``t`` [s], ``q_<joint>`` [rad or m], ``p_<axis>`` (tip, base at
    equilibrium) [m], ``det_JJt``, ``det_Jvs`` (empty where :math:`J_{vs}` is
    not square), ``as_measure``: the names of ``timeseries.csv``.
    """
    header = ["t", *(f"q_{j}" for j in robot.arm_joints), *(f"p_{a}" for a in robot.task.axes)]
    header += ["det_JJt", "det_Jvs", "as_measure"]
    jp = joint_path
    table = np.column_stack((jp.t, jp.q, jp.p, jp.det_JJt, jp.det_Jvs, jp.as_measure))
    rows = [
        ",".join("" if not math.isfinite(v) else f"{v:.12g}" for v in r) for r in table.tolist()
    ]
    Path(path).write_text(",".join(header) + "\n" + "\n".join(rows) + "\n")


def _finite(v):
    return float(v) if v is not None and math.isfinite(v) else None


def write_summary_json(
    path: str | Path,
    name: str,
    source: str,
    crossings: PathCrossings,
    maps: Sequence[SingularityMap],
    visits: Sequence[SliceVisit],
    plane: dict | None = None,
) -> None:
    r"""Write ``singularities.json``: the path's crossings, then each slice's geometry and visits.

    ``path`` holds what the joint path does in full joint space (the
    crossings of :math:`\det J_{vs} = 0`, the closest approach to a
    kinematic singularity); ``slices`` the geometry of each map (counts of
    its curves, from ``singularities.csv``) and, separately, when the path
    lies in that slice and which of its crossings happen there; ``plane``, if
    given, the figures of a spatial task's plane map
    (:func:`~.plane_outputs.plane_summary`).  Times [s], joint values [rad or m].
    """
    pc = crossings
    data = {
        "recipe": name,
        "path": {
            "what": "crossings along the joint path, in full joint space",
            "source": pc.source,
            "description": source,
            "t_end": pc.t_end,
            "det_Jvs_square": pc.square,
            "crossings_t": [float(c) for c in pc.crossings],
            "crossings": pc.count,
            "first_crossing_t": pc.first,
            "closest_algorithmic": {
                "t": _finite(pc.closest_algorithmic[0]),
                "value": _finite(pc.closest_algorithmic[1]),
                "median": _finite(pc.algorithmic_median),
                "measure": "abs_det_Jvs" if pc.square else "as_measure",
            },
            "closest_kinematic": {
                "t": _finite(pc.closest_kinematic[0]),
                "det_JJt": _finite(pc.closest_kinematic[1]),
                "median": _finite(pc.kinematic_median),
            },
        },
        "slices": [_slice_summary(smap, visit) for smap, visit in zip(maps, visits)],
    }
    if plane is not None:
        data["plane"] = plane
    Path(path).write_text(json.dumps(data, indent=2) + "\n")


def _slice_summary(smap: SingularityMap, visit: SliceVisit) -> dict:
    """One slice in ``singularities.json``: its geometry, and when the path is in it."""
    return {
        "map": smap.name,
        "label": smap.label,
        "geometry": {
            "what": "slice geometry (singularities.csv)",
            "counts": counts_text(smap),
        },
        "held": visit.held,
        "tolerance": visit.tolerance,
        "path_in_slice": [[a, b] for a, b in visit.intervals],
        "held_range_along_path": {j: list(r) for j, r in visit.held_range.items()},
        "crossings_in_slice_t": [float(c) for c in visit.crossings],
    }


def view_limits(maps: Sequence[SingularityMap], reference: np.ndarray | None) -> tuple:
    """Axis limits ``(x_lo, x_hi), (y_lo, y_hi)`` [m] that show every map and the reference.

    The box around all boundary, algorithmic and kinematic points and the
    reference path, padded by 5 % of its larger side (at least 0.05 mm).
    """
    pts = [c for m in maps for c in (*m.boundary, *m.algorithmic) if len(c)]
    pts += [m.kinematic for m in maps if len(m.kinematic)]
    if reference is not None:
        pts.append(reference)
    P = np.concatenate(pts) if pts else np.zeros((1, 2))
    lo, hi = P.min(axis=0), P.max(axis=0)
    pad = 0.05 * max(float(np.max(hi - lo)), 1e-3)
    return (lo[0] - pad, hi[0] + pad), (lo[1] - pad, hi[1] + pad)


def plot_maps(
    path_png: str | Path,
    maps: Sequence[SingularityMap],
    reference: np.ndarray | None = None,
    title: str = "",
) -> None:
    """Draw the maps side by side, like Fig. 2 (a), (b) of the paper; write a PNG.

    Each subplot shows the workspace boundary (grey), the algorithmic
    singularities (red), the kinematic ones (black) and, on top, the
    reference path (blue, dashed) with its start marked.  Equal aspect,
    shared axes in metres.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if not maps:
        raise SingularityMapError("plot_maps: expected at least one map")
    cols = min(len(maps), 3)
    rows = math.ceil(len(maps) / cols)
    fig, axs = plt.subplots(
        rows, cols, figsize=(max(5.2 * cols, 7.8), 5.0 * rows + 1.1), squeeze=False,
        sharex=True, sharey=True, layout="constrained",
    )  # fmt: skip
    xlim, ylim = view_limits(maps, reference)
    ax_names = maps[0].axes
    handles = {}
    for n, (ax, smap) in enumerate(zip(axs.flat, maps)):
        _draw_map(ax, smap, reference, handles)
        letter = chr(ord("a") + n) if n < 26 else str(n)
        ax.set_title(f"({letter}) {smap.label}")
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.set_xlabel(f"{ax_names[0]} [m]")
        ax.set_ylabel(f"{ax_names[1]} [m]")
        ax.tick_params(labelbottom=True, labelleft=True)
    for ax in list(axs.flat)[len(maps) :]:
        ax.set_visible(False)
    order = [
        k
        for k in ("algorithmic", "kinematic", "boundary", "reference", "start", "origin")
        if k in handles
    ]
    fig.legend(
        [handles[k] for k in order], [handles[k].get_label() for k in order],
        loc="outside lower center", ncols=min(3 if cols > 1 else 2, len(order)), frameon=False,
    )  # fmt: skip
    if title:
        fig.suptitle(title, fontsize="large")
        fig.get_layout_engine().set(h_pad=0.08)  # room between the title and the subplots'
    fig.savefig(path_png, dpi=130)
    plt.close(fig)


def _draw_map(ax, smap: SingularityMap, reference: np.ndarray | None, handles: dict) -> None:
    """Draw one map and the reference path on ``ax``; ``handles`` gets one line per legend entry."""
    for c in smap.boundary:
        (handles["boundary"],) = ax.plot(
            c[:, 0], c[:, 1], color=_COLORS["boundary"], lw=0.9,
            label=f"workspace boundary ({', '.join(smap.fixed)} held)",
        )  # fmt: skip
    alg_label = (
        "algorithmic singularity (det J_vs = 0)"
        if smap.measure == "det_Jvs"
        else "algorithmic singularity (det H_bm P H_bmᵀ = 0)"
    )
    for c in smap.algorithmic:
        style = dict(lw=1.8) if len(c) > 1 else dict(ls="none", marker="D", ms=6)
        (handles["algorithmic"],) = ax.plot(
            c[:, 0], c[:, 1], color=_COLORS["algorithmic"], label=alg_label, **style
        )
    for c in smap.kinematic_curves:
        (handles["kinematic"],) = ax.plot(
            c[:, 0], c[:, 1], color=_COLORS["kinematic"], lw=2.2,
            label="kinematic singularity (det J Jᵀ = 0)",
        )  # fmt: skip
    if len(smap.kinematic):
        (handles["kinematic"],) = ax.plot(
            smap.kinematic[:, 0], smap.kinematic[:, 1], ls="none", marker="o", ms=7,
            mfc=_COLORS["kinematic"], mec="white", mew=1.2, zorder=5,
            label="kinematic singularity (det J Jᵀ = 0)",
        )  # fmt: skip
    if reference is not None and len(reference):
        (handles["reference"],) = ax.plot(
            reference[:, 0], reference[:, 1], color=_COLORS["reference"], lw=1.5, ls="--",
            label="reference path", zorder=6,
        )  # fmt: skip
        (handles["start"],) = ax.plot(
            reference[0, 0], reference[0, 1], ls="none", marker="o", ms=7,
            mfc=_COLORS["reference"], mec="white", mew=1.0, zorder=7, label="start of the path",
        )  # fmt: skip
    (handles["origin"],) = ax.plot(
        0.0, 0.0, marker="+", ms=9, color="0.35", ls="none", zorder=4, label="world origin"
    )
