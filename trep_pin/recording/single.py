r"""Rerun recording of one run: the robot in 3D, the paths, the time series.

:func:`write_recording` turns a :class:`~trep_pin.trajectory.Trajectory` into an
``.rrd`` file that opens on a layout like the paper's Figs. 6 and 7: the
robot and the desired and actual end-tip paths in 3D on the left; base
deflection, :math:`\det(J J^T)` (kinematic singularity), :math:`\det J_{vs}`
(algorithmic singularity, eq. 8), tracking error and joint velocities
stacked on the right (:mod:`~trep_pin.recording.run_plots`); the recipe and
the run's status in a tab (:mod:`~trep_pin.recording.documents`).

The compliant base's deflection is drawn in 3D scaled up by a factor
(``deflection_scale``, automatic by default, see
:func:`~trep_pin.recording.framing.auto_deflection_scale`) stated in the 3D
view's name and in the status document; the tip's paths, points and frames
stay at their true positions, so with a factor above 1 the drawn arm's tip is
off them by the extra base motion.  Plots and the CSV hold the true values.

Entity paths:

* ``/<robot>/...``: the URDF's geometry (static), ``/tf_static`` its joints'
  static transforms (the fixed joints, and the locked joints of
  ``Robot.locked_joints`` at their values), ``/tf`` the moving joints'
  transforms (all joints on one entity, told apart by their child frame);
* ``/paths/reference``: the planned end-tip path (a static dashed strip);
  ``/paths/actual``: the path the tip took, one segment per animation row,
  shown up to the time cursor;
  ``/paths/reference_point``, ``/paths/tip``: where they are now;
  ``/paths/tip_frame``, ``/paths/reference_frame``: the task frame and, for a
  task with orientation axes, the desired one (x, y, z arrows);
* ``/plots/base_deflection``, ``/plots/det_JJt``, ``/plots/det_Jvs``,
  ``/plots/tracking_error``, ``/plots/joint_velocity/{commanded,measured}``,
  ``/plots/diagnostics/<name>``;
* ``/docs/status``, ``/docs/recipe``: text documents.
"""

from __future__ import annotations

import pathlib

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..exceptions import ModelError
from ..experiment import Experiment
from ..trajectory import Trajectory
from .documents import log_documents, run_properties, run_status
from .framing import (
    auto_deflection_scale,
    check_deflection_scale,
    frame_axes_length,
    is_flat,
    orbit_eye,
    with_points,
    workspace_box,
)
from .geometry import drawn_urdf, log_robot, robot_chunks, visual_points
from .motion import GROWING, log_motion
from .run_plots import (
    ACTUAL_COLOR,
    VELOCITY_SHARE,
    diagnostics_view,
    log_run_series,
    run_plot_views,
)
from .stream import APPLICATION_ID, TIMELINE, TRANSFORMS, recording_id, rrd_file
from .tip import log_reference_path

__all__ = ["run_status", "write_recording"]

#: Camera directions (times the half-diagonal of the robot's box from its centre): above
#: and in front of a flat workspace, about 50 degrees down, so that a base under it
#: shows; beside one that rises (a 3D arm): from -y turned about 23 degrees towards +x,
#: about 25 degrees up.
_TOP_VIEW = (0.25, -1.2, 1.45)
_SIDE_VIEW = (0.75, -1.8, 0.9)
_REFERENCE_COLOR = (40, 120, 255)


def write_recording(
    path: pathlib.Path,
    tr: Trajectory,
    exp: Experiment,
    recipe_text: str | None = None,
    urdf_path: pathlib.Path | None = None,
    status: str = "",
    deflection_scale: float | None = None,
    warnings: list[dict] | None = None,
    convergence: dict | None = None,
) -> None:
    """Write a Rerun recording (``.rrd``) of one run.

    Args:
        path: Output file; its folder must exist.
        tr: The recorded run (from :func:`trep_pin.run.simulate`).
        exp: The experiment that produced it.
        recipe_text: The recipe (YAML), stored as a text document; without
            it the experiment's parameters are stored instead.
        urdf_path: URDF to draw (default: the robot's source file).
        status: One line on how the run ended (default: from ``tr``, see
            :func:`run_status`).
        deflection_scale: Factor on the base deflection from the static
            equilibrium in the 3D view only (:func:`~trep_pin.recording.motion.shown_base`);
            ``None``: a round factor that draws the largest deflection as about
            2 % of the workspace
            (:func:`~trep_pin.recording.framing.auto_deflection_scale`).
        warnings: The run's warnings as ``summary.json`` holds them (default:
            :func:`trep_pin.validity.assess` with the experiment's thresholds),
            listed in the status document.
        convergence: The run's convergence check as ``summary.json`` holds it
            (``None``: no check made), said in the status document
            (:func:`trep_pin.convergence.convergence_state`).

    Raises:
        ModelError: The URDF to draw does not exist.
        ValueError: ``deflection_scale`` is not a finite number of at least 1.
    """
    check_deflection_scale(deflection_scale)
    tree = _urdf_tree(tr, urdf_path)
    if warnings is None:
        warnings = [w.to_dict() for w in exp.warnings_of(tr)]
    status = status or run_status(tr, warnings)
    box = workspace_box(tr, exp)
    scale = auto_deflection_scale(tr, box) if deflection_scale is None else deflection_scale

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(exp.name))
    chunks = robot_chunks(tree)
    seen = with_points(box, visual_points(chunks, tr.robot, exp.xi0, exp.q0))
    with rrd_file(rec, path, _blueprint(tr, exp, tree, box, seen, scale)):
        rec.send_recording_name(exp.name)
        rec.send_property("run", run_properties(tr, exp, status, scale, warnings))
        log_robot(rec, tree, tr.robot, chunks=chunks)
        log_documents(rec, tr, exp, recipe_text, status, scale, warnings, convergence)
        log_run_series(rec, tr, exp)
        _log_paths(rec, tr, exp, tree, scale, frame_axes_length(box))


def _urdf_tree(tr: Trajectory, urdf_path: pathlib.Path | None) -> rr.urdf.UrdfTree:
    """The URDF to draw: ``urdf_path``, else the robot's source file."""
    urdf = pathlib.Path(urdf_path if urdf_path is not None else tr.robot.source)
    if not urdf.is_file():
        raise ModelError(
            f"{urdf}: URDF file not found; pass urdf_path= for a robot not loaded from a file"
        )
    return rr.urdf.UrdfTree.from_file_path(drawn_urdf(urdf))


def _log_paths(
    rec: rr.RecordingStream,
    tr: Trajectory,
    exp: Experiment,
    tree: rr.urdf.UrdfTree,
    scale: float,
    axes_length: float,
) -> None:
    """The reference path and the motion, in the frame of the URDF's root link (the world)."""
    frame = rr.CoordinateFrame(tree.root_link().name)
    log_reference_path(rec, "paths/reference", exp, frame, _REFERENCE_COLOR, 2.0)
    log_motion(
        rec,
        tr,
        exp,
        tree,
        paths="paths",
        transforms=TRANSFORMS,
        frame=frame,
        color=ACTUAL_COLOR,
        radius=1.2,
        reference_color=_REFERENCE_COLOR,
        deflection_scale=scale,
        axes_length=axes_length,
    )


def _blueprint(
    tr: Trajectory,
    exp: Experiment,
    tree: rr.urdf.UrdfTree,
    box: tuple[np.ndarray, np.ndarray],
    seen: tuple[np.ndarray, np.ndarray],
    scale: float,
) -> rrb.Blueprint:
    """The layout; the camera frames ``seen`` (the workspace ``box`` and the robot's base),
    from the side for an arm that rises out of the plane, from above and in front for a
    planar arm."""
    scene = rrb.Spatial3DView(
        name=f"Robot and end-tip paths (base deflection ×{scale:g})"
        if tr.dynamics
        else "Robot and end-tip paths (rigid base at its equilibrium)",
        origin="/",
        contents=["+ /**", "- /plots/**", "- /docs/**"],
        overrides={
            f"/{tree.name}/collision_geometries": rrb.EntityBehavior(visible=False),
            "/paths/actual": GROWING,
        },
        eye_controls=orbit_eye(*seen, _TOP_VIEW if is_flat(box) else _SIDE_VIEW),
    )
    plots = run_plot_views(tr, exp)
    docs = [
        rrb.TextDocumentView(name="Status", origin="/docs/status"),
        rrb.TextDocumentView(name="Recipe", origin="/docs/recipe"),
    ]
    diagnostics = diagnostics_view(tr, exp)
    if diagnostics is not None:
        docs.append(diagnostics)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(scene, rrb.Tabs(*docs, active_tab=0), row_shares=[2, 1]),
            rrb.Vertical(*plots, row_shares=[1.0] * (len(plots) - 1) + [VELOCITY_SHARE]),
            column_shares=[1, 1],
        ),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        auto_views=False,
        auto_layout=False,
    )
