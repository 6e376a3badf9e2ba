"""Maps as a Rerun recording (:func:`write_map_recording`), one top view per map."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..task import AXES
from .map import SingularityMap, SingularityMapError, counts_text
from .outputs import view_limits

# the viewer's background is dark: kinematic points in amber, the reference a lighter blue
_RR_KINEMATIC = (255, 190, 40)
_RR_REFERENCE = (70, 140, 255)


def _world(points: np.ndarray, axes: Sequence[str]) -> np.ndarray:
    """Task coordinates (N, m) -> world points (N, 3), the other axes at 0."""
    out = np.zeros((points.shape[0], 3))
    out[:, [AXES.index(a) for a in axes]] = points
    return out


def write_map_recording(
    path_rrd: str | Path,
    maps: Sequence[SingularityMap],
    reference: np.ndarray | None,
    name: str,
    notes: Sequence[str] = (),
) -> None:
    """Write the maps as a Rerun recording (``.rrd``), one top view per map.

    Entities: ``/singularities/<map>/algorithmic`` (line strips, isolated
    points as points), ``.../kinematic`` (points), ``.../kinematic_curves``,
    ``.../boundary`` (line strips); ``/reference/path`` and
    ``/reference/start``; ``/docs/summary`` (the maps' counts, then ``notes``,
    e.g. the joint path's crossings, verbatim).  Everything is static, in world
    coordinates [m] (task plane at 0 along the other axis).
    """
    import rerun as rr

    from ..recording import APPLICATION_ID, recording_id, rrd_file

    if not maps:
        raise SingularityMapError("write_map_recording: expected at least one map")
    axes = maps[0].axes
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(f"{name}/singularities"))
    with rrd_file(rec, path_rrd, _blueprint(maps, reference)):
        rec.send_recording_name(f"{name} singularities")
        for smap in maps:
            _log_map(rec, smap, axes)
        if reference is not None and len(reference):
            _log_reference(rec, _world(np.asarray(reference, dtype=float), axes))
        rec.log(
            "docs/summary",
            rr.TextDocument(_summary_markdown(name, maps, notes), media_type=rr.MediaType.MARKDOWN),
            static=True,
        )


def _blueprint(maps: Sequence[SingularityMap], reference: np.ndarray | None):
    """One top view per map, side by side, looking at the task plane; the summary below."""
    import rerun as rr
    import rerun.blueprint as rrb

    axes = maps[0].axes
    views = []
    xlim, ylim = view_limits(maps, reference)
    centre2 = np.array([0.5 * (xlim[0] + xlim[1]), 0.5 * (ylim[0] + ylim[1])])
    span = max(xlim[1] - xlim[0], ylim[1] - ylim[0])
    centre = _world(centre2[None, :], axes)[0]
    up_axis = _world(np.array([[0.0, 1.0]]), axes)[0]
    normal = np.cross(_world(np.array([[1.0, 0.0]]), axes)[0], up_axis)
    for smap in maps:
        views.append(
            rrb.Spatial3DView(
                name=smap.label,
                origin="/",
                contents=[f"+ /singularities/{smap.slug}/**", "+ /reference/**"],
                eye_controls=rrb.EyeControls3D(
                    kind=rrb.Eye3DKind.Orbital,
                    position=centre + 1.25 * span * normal - 1e-3 * span * up_axis,
                    look_target=centre,
                    eye_up=up_axis,
                ),
                line_grid=rrb.LineGrid3D(
                    visible=True, spacing=0.05, plane=rr.components.Plane3D(normal)
                ),
            )
        )
    return views_over_summary(views)


def views_over_summary(views):
    """The maps' layout (an ``rrb.Blueprint``): ``views`` side by side over the summary text
    (``/docs/summary``), the time, selection and blueprint panels collapsed."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(*views),
            rrb.TextDocumentView(name="Summary", origin="/docs/summary"),
            row_shares=[4, 1],
        ),
        rrb.TimePanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        auto_views=False,
        auto_layout=False,
    )


def _log_map(rec, smap: SingularityMap, axes: Sequence[str]) -> None:
    """Log one map's singular sets and boundary, static, under ``singularities/<map>``."""
    import rerun as rr

    thin, thick = rr.Radius.ui_points(1.2), rr.Radius.ui_points(2.2)
    base = f"singularities/{smap.slug}"
    curves = [c for c in smap.algorithmic if len(c) > 1]
    points = [c for c in smap.algorithmic if len(c) == 1]
    if curves:
        rec.log(
            f"{base}/algorithmic",
            rr.LineStrips3D([_world(c, axes) for c in curves], colors=(214, 39, 40), radii=thick),
            static=True,
        )
    if points:
        rec.log(
            f"{base}/algorithmic_points",
            rr.Points3D(_world(np.concatenate(points), axes), colors=(214, 39, 40),
                        radii=rr.Radius.ui_points(5.0)),
            static=True,
        )  # fmt: skip
    if len(smap.kinematic):
        rec.log(
            f"{base}/kinematic",
            rr.Points3D(_world(smap.kinematic, axes), colors=_RR_KINEMATIC,
                        radii=rr.Radius.ui_points(6.0)),
            static=True,
        )  # fmt: skip
    if smap.kinematic_curves:
        rec.log(
            f"{base}/kinematic_curves",
            rr.LineStrips3D([_world(c, axes) for c in smap.kinematic_curves],
                            colors=_RR_KINEMATIC, radii=thick),
            static=True,
        )  # fmt: skip
    if smap.boundary:
        rec.log(
            f"{base}/boundary",
            rr.LineStrips3D([_world(c, axes) for c in smap.boundary],
                            colors=(165, 165, 165), radii=thin),
            static=True,
        )  # fmt: skip


def _log_reference(rec, ref: np.ndarray) -> None:
    """Log the reference path (world points (N, 3) [m]) and its start, static."""
    import rerun as rr

    rec.log(
        "reference/path",
        rr.LineStrips3D([ref], colors=_RR_REFERENCE, radii=rr.Radius.ui_points(1.6)),
        static=True,
    )
    rec.log(
        "reference/start",
        rr.Points3D(ref[:1], colors=_RR_REFERENCE, radii=rr.Radius.ui_points(6.0)),
        static=True,
    )


def _summary_markdown(name: str, maps: Sequence[SingularityMap], notes: Sequence[str] = ()) -> str:
    lines = [
        f"# Singularity maps of {name}",
        "",
        "Red: algorithmic singularities (det J_vs = 0); amber: kinematic singularities; grey: "
        "workspace boundary for the held joints; blue: reference path (dot: its start).",
        "",
    ]
    for smap in maps:
        lines.append(f"- **{smap.label}**: {counts_text(smap)}")
    if notes:
        lines += ["", "```", *notes, "```"]
    return "\n".join(lines) + "\n"
