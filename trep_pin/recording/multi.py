r"""One Rerun recording of several runs: the robots side by side, shared plots.

:func:`write_comparison_recording` writes the ``comparison.rrd`` of
``trep-pin compare`` (:mod:`trep_pin.compare`): all runs on one ``time``
timeline, each robot's root frame (prefixed ``<key>/``) placed along x in
a common frame :data:`SCENE_FRAME`, its visuals drawn once per distinct mesh
or shape with one instance per use, and each run's series in plots of its
own or shared (:mod:`~trep_pin.recording.comparison_plots`).  Colours are those of the comparison figure
(:data:`trep_pin.figures.STYLES`).  The base deflections are drawn in 3D
with one common factor, as in :func:`~trep_pin.recording.write_recording`.

Entity paths: ``/meshes/<n>_<link>`` (each distinct visual of the robots
once, one instance per use, :mod:`~trep_pin.recording.shared_geometry`),
``/runs/<key>/<robot>`` (its root), ``/runs/<key>/tf_static`` (its joints'
static transforms, frames prefixed ``<key>/``; the locked joints at their
values),
``/runs/<key>/placement`` (its offset in the scene), ``/runs/<key>/label``,
``/runs/<key>/paths/{reference,actual,tip,tip_frame}``,
``/runs/<key>/plots/{base_deflection,det_JJt,det_Jvs,tracking_error}``,
``/runs/<key>/docs/recipe``, and ``/docs/comparison`` (the table).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..exceptions import ModelError
from ..experiment import Experiment
from ..trajectory import Trajectory
from .comparison_plots import PlottedRun, comparison_plot_views, det_decades, log_comparison_series
from .documents import code_document
from .framing import (
    auto_deflection_scale,
    check_deflection_scale,
    deflection_note,
    frame_axes_length,
    is_flat,
    orbit_eye,
    with_points,
    workspace_box,
)
from .geometry import drawn_urdf, log_static_transforms, robot_chunks, visual_points
from .motion import GROWING, log_motion
from .shared_geometry import MeshUse, log_shared_geometry, robot_poses, split_visuals
from .stream import (
    APPLICATION_ID,
    TIMELINE,
    Color,
    finite_animation_rows,
    recording_id,
    rrd_file,
)
from .tip import log_reference_path

__all__ = ["SCENE_FRAME", "RecordedRun", "write_comparison_recording"]


class RecordedRun(NamedTuple):
    """One run of a comparison recording."""

    label: str  #: legend and 3D label
    key: str  #: entity path part and frame prefix: ``/runs/<key>/...``, ``<key>/<frame>``
    trajectory: Trajectory
    experiment: Experiment
    recipe_text: str | None = None


#: Common frame of the scene; each robot's root frame hangs from it at an offset.
SCENE_FRAME = "scene"
_REFERENCE_RGB = (150, 150, 150)
#: Camera directions (times the scene's half-diagonal from its centre): in front of
#: and above flat workspaces (so that a base under them shows), in front of (-y) and
#: a little above ones that rise.
_TOP_VIEW = (0.0, -1.3, 1.4)
_SIDE_VIEW = (0.0, -2.0, 0.9)
Box = tuple[np.ndarray, np.ndarray]


def write_comparison_recording(
    path: Path,
    runs: Sequence[RecordedRun],
    table: str = "",
    name: str = "compare",
    deflection_scale: float | None = None,
) -> None:
    """Write one Rerun recording of several runs (entities: see the module docstring).

    The robots stand side by side along x, each with its own frames; the
    series of all runs share the plot views; a tab shows ``table``.  Series
    are sent column-wise, the scalars at up to 500 Hz
    (:data:`~trep_pin.recording.comparison_plots.PLOT_RATE`), the 3D
    animation thinned as in :func:`~trep_pin.recording.stream.animation_rows`.

    Args:
        path: Output file; its folder must exist.
        runs: The runs, with distinct keys.
        table: Markdown for the comparison tab.
        name: Recording name; the recording id is derived from it.
        deflection_scale: One factor on every run's base deflection in the 3D
            view (:func:`~trep_pin.recording.motion.shown_base`); ``None``: the
            smallest of the runs' automatic factors
            (:func:`~trep_pin.recording.framing.auto_deflection_scale`, every run's,
            a diverged one's too), stated in the 3D view's name and the
            comparison tab.

    Raises:
        ModelError: A robot's URDF file does not exist.
        ValueError: ``deflection_scale`` is not a finite number of at least 1.
    """
    check_deflection_scale(deflection_scale)
    trees = [_urdf_tree(run) for run in runs]
    colors = _run_colors(len(runs))
    boxes = [workspace_box(run.trajectory, run.experiment) for run in runs]
    chunks = [robot_chunks(tree, f"runs/{run.key}") for run, tree in zip(runs, trees)]
    seen = [_seen(run, c, box) for run, c, box in zip(runs, chunks, boxes)]
    if deflection_scale is None:
        deflection_scale = _common_deflection_scale(runs, boxes)
    offsets = _side_by_side(seen, _scaled_sway(runs, deflection_scale))
    decades = det_decades([run.trajectory for run in runs])

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(f"compare:{name}"))
    blueprint = _blueprint(
        runs, trees, seen, offsets, all(map(is_flat, boxes)), deflection_scale, decades
    )
    with rrd_file(rec, path, blueprint):
        rec.send_recording_name(f"compare: {name}")
        # the text first: the viewer shows it while the robots' meshes load
        _log_table(rec, runs, table, deflection_scale)
        _log_robots(rec, runs, chunks, offsets, deflection_scale)
        for i, (run, tree, offset) in enumerate(zip(runs, trees, offsets)):
            boxes_i = (boxes[i], seen[i])
            _log_run(rec, i, run, tree, boxes_i, offset, colors[i], deflection_scale, decades)


def _log_table(
    rec: rr.RecordingStream, runs: Sequence[RecordedRun], table: str, deflection_scale: float
) -> None:
    """``/docs/comparison``: the table, the runs' colours, the 3D view's deflection factor."""
    text = f"{table.rstrip()}\n\n{_colour_key(runs)}\n{deflection_note(deflection_scale)}\n"
    doc = rr.TextDocument(text.lstrip(), media_type=rr.MediaType.MARKDOWN)
    rec.log("docs/comparison", doc, static=True)


def _urdf_tree(run: RecordedRun) -> rr.urdf.UrdfTree:
    """The run's URDF, its frames prefixed ``<key>/``."""
    urdf = Path(run.experiment.robot.source)
    if not urdf.is_file():
        raise ModelError(f"{urdf}: URDF file of run {run.label!r} not found")
    return rr.urdf.UrdfTree.from_file_path(drawn_urdf(urdf), frame_prefix=f"{run.key}/")


def _run_colors(count: int) -> list[Color]:
    """The comparison figure's colours of ``count`` runs, black made light for the viewer."""
    from ..figures import STYLES  # matplotlib is imported only when needed

    colors = [_rgb(STYLES[i % len(STYLES)][0]) for i in range(count)]
    return [(225, 225, 225) if c == (0, 0, 0) else c for c in colors]


#: Names of the runs' colours in the viewer (the figure's black is drawn light).
_COLOUR_NAMES = ("white", "vermilion", "blue", "green", "pink", "orange", "sky blue", "grey")


def _colour_key(runs: Sequence[RecordedRun]) -> str:
    """One Markdown line naming each run's colour in the 3D view and the plots."""
    names = [_COLOUR_NAMES[i % len(_COLOUR_NAMES)] for i in range(len(runs))]
    return "- colours: " + ", ".join(f"**{r.label}** {c}" for r, c in zip(runs, names))


def _common_deflection_scale(runs: Sequence[RecordedRun], boxes: Sequence[Box]) -> float:
    """The smallest automatic factor of the runs, a diverged one's too: taken over the
    completed runs only, a diverged run's swing was drawn 5 times its 50 mm, its stand
    torn from its foot, its arm 10 cm off its own tip's path."""
    factors = [auto_deflection_scale(run.trajectory, box) for run, box in zip(runs, boxes)]
    return min(factors, default=1.0)


def _rgb(hex_color: str) -> tuple[int, int, int]:
    h = hex_color.lstrip("#")
    return tuple(int(h[i : i + 2], 16) for i in (0, 2, 4))


def _scaled_sway(runs: Sequence[RecordedRun], scale: float) -> float:
    r"""How far a drawn robot can stray from its place [m]: the largest extra
    :math:`(s - 1)\,|\Delta\xi|` of a translational base coordinate over the runs."""
    sway = 0.0
    for run in runs:
        tr = run.trajectory
        for j, b in enumerate(tr.robot.base_joints):
            dxi = np.abs(tr.dxi[:, j][np.isfinite(tr.dxi[:, j])])
            if tr.robot.is_prismatic(b) and dxi.size:
                sway = max(sway, (scale - 1.0) * float(dxi.max()))
    return sway


def _side_by_side(boxes: Sequence[Box], sway: float = 0.0) -> list[np.ndarray]:
    """Offsets [m] that put the boxes in a row along x, with gaps between them
    (wider by twice ``sway`` [m], so that robots drawn with a scaled deflection never meet)."""
    width = max(float(hi[0] - lo[0]) for lo, hi in boxes)
    gap = 0.35 * width + 0.1 + 2.0 * sway  # [m]
    offsets, x = [], 0.0
    for lo, hi in boxes:
        offsets.append(np.array([x - lo[0], 0.0, 0.0]))
        x += float(hi[0] - lo[0]) + gap
    return offsets


def _label_position(box: Box, index: int) -> np.ndarray:
    """Where the label of run ``index`` goes, in its robot's root frame [m].

    On the floor in front of (-y) the robot and its base (``box``: all that
    the camera frames of it), where the label covers no part of it and no
    path.  Every other label a little farther out, so that long ones do not
    overlap.
    """
    lo, hi = box
    ahead = (0.3 + 0.12 * (index % 2)) * float(np.max(hi - lo))
    return np.array([0.5 * (lo[0] + hi[0]), lo[1] - ahead, lo[2]])


def _seen(run: RecordedRun, chunks: list[rr.chunk.Chunk], box: Box) -> Box:
    """What the camera frames of a run: its workspace and its robot's visuals at the start."""
    exp = run.experiment
    return with_points(box, visual_points(chunks, exp.robot, exp.xi0, exp.q0, f"{run.key}/"))


def _log_robots(
    rec: rr.RecordingStream,
    runs: Sequence[RecordedRun],
    chunks: Sequence[list[rr.chunk.Chunk]],
    offsets: Sequence[np.ndarray],
    deflection_scale: float,
) -> None:
    """The robots' geometry: each distinct visual once (:mod:`~trep_pin.recording.shared_geometry`),
    the rest per run under ``/runs/<key>/``.  A run with no finite row keeps its own, drawn
    at its joints' static transforms."""
    uses, poses = [], []
    for run, robot, offset in zip(runs, chunks, offsets):
        rows = finite_animation_rows(run.trajectory)
        if rows.size == 0:
            rr.send_chunks(robot, recording=rec)
            continue
        keep, visuals = split_visuals(robot, f"{run.key}/")
        rr.send_chunks(keep, recording=rec)
        links = sorted({v.link for v in visuals})
        uses += [MeshUse(len(poses), v) for v in visuals]
        poses.append(robot_poses(run.trajectory, rows, links, offset, deflection_scale))
    log_shared_geometry(rec, uses, poses, SCENE_FRAME)


def _log_run(
    rec: rr.RecordingStream,
    index: int,
    run: RecordedRun,
    tree: rr.urdf.UrdfTree,
    boxes: tuple[Box, Box],
    offset: np.ndarray,
    color: tuple[int, int, int],
    deflection_scale: float,
    decades: dict[str, int],
) -> None:
    """One run: its transforms, placement, label, recipe, paths, motion and series (not its
    meshes, see :func:`_log_robots`); ``boxes``: its workspace and what the camera frames."""
    label, key, tr, exp, recipe_text = run
    box, seen = boxes
    prefix = f"runs/{key}"
    log_static_transforms(rec, tree, exp.robot, prefix)
    root = f"{key}/{tree.root_link().name}"
    placement = rr.Transform3D(translation=offset, parent_frame=SCENE_FRAME, child_frame=root)
    rec.log(f"{prefix}/placement", placement, static=True)
    frame = rr.CoordinateFrame(root)
    above = _label_position(seen, index)
    name = rr.Points3D([above], labels=[label], colors=[color], radii=rr.Radius.ui_points(4.0))
    rec.log(f"{prefix}/label", name, frame, static=True)
    if recipe_text is not None:
        rec.log(f"{prefix}/docs/recipe", code_document(label, "yaml", recipe_text), static=True)

    log_reference_path(rec, f"{prefix}/paths/reference", exp, frame, _REFERENCE_RGB, 1.5)
    if tr.t.shape[0] == 0:
        return
    log_motion(
        rec,
        tr,
        exp,
        tree,
        paths=f"{prefix}/paths",
        transforms=None,  # the robots are drawn without their link frames
        frame=frame,
        color=color,
        radius=1.5,
        deflection_scale=deflection_scale,
        axes_length=frame_axes_length(box),
    )
    log_comparison_series(rec, prefix, PlottedRun(label, key, tr), color, decades)


def _units(runs: Sequence[RecordedRun]) -> dict[str, str]:
    """The units of the shared plots over all runs (``m⁴ / m⁶`` where they differ)."""
    from ..figures.units import det_JJt_unit, det_Jvs_unit, units

    robots = [run.experiment.robot for run in runs]
    return {
        "det_JJt": units({det_JJt_unit(r) for r in robots}),
        "det_Jvs": units({det_Jvs_unit(r) for r in robots if r.n == r.m + r.k}),
    }


def _blueprint(
    runs: Sequence[RecordedRun],
    trees: Sequence[rr.urdf.UrdfTree],
    seen: Sequence[Box],
    offsets: Sequence[np.ndarray],
    flat: bool,
    deflection_scale: float,
    decades: dict[str, int],
) -> rrb.Blueprint:
    """The layout; the camera frames the boxes ``seen``, from above and in front for
    ``flat`` (planar) workspaces, else from the front."""
    contents = []
    for run in runs:
        k = run.key
        contents += [f"+ /runs/{k}/**", f"- /runs/{k}/plots/**", f"- /runs/{k}/docs/**"]
    contents.append("+ /meshes/**")
    hidden = {
        f"/runs/{run.key}/{tree.name}/collision_geometries": rrb.EntityBehavior(visible=False)
        for run, tree in zip(runs, trees)
    }
    growing = {f"/runs/{run.key}/paths/actual": GROWING for run in runs}
    lo = np.min([box[0] + o for box, o in zip(seen, offsets)], axis=0)
    hi = np.max([box[1] + o for box, o in zip(seen, offsets)], axis=0)
    scene = rrb.Spatial3DView(
        name=f"Robots and end-tip paths (base deflection ×{deflection_scale:g})",
        origin="/",
        contents=contents,
        overrides={**hidden, **growing},
        eye_controls=orbit_eye(lo, hi, _TOP_VIEW if flat else _SIDE_VIEW),
    )
    duration = max(run.experiment.duration for run in runs)
    plotted = [PlottedRun(run.label, run.key, run.trajectory) for run in runs]
    plots, shares = comparison_plot_views(plotted, duration, decades, _units(runs))
    docs = rrb.TextDocumentView(name="Comparison", origin="/docs/comparison")
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(scene, docs, row_shares=[2, 1]),
            rrb.Vertical(*plots, row_shares=shares),
            column_shares=[1, 1],
        ),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        auto_views=False,
        auto_layout=False,
    )
