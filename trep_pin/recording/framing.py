r"""How the 3D view frames a run: the workspace box, the camera, the deflection factor.

The compliant base of the 3D animation can be drawn with its deflection from
the static equilibrium scaled up by a factor :math:`s`
(:func:`auto_deflection_scale`, :func:`~trep_pin.recording.motion.shown_base`)
so that a deflection of a millimetre is visible; the plots and the CSV
always hold the true values.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
import rerun.blueprint as rrb

from ..experiment import Experiment
from ..trajectory import Trajectory
from .stream import animation_rows

__all__ = [
    "AXES_SHARE",
    "DEFLECTION_SHARE",
    "auto_deflection_scale",
    "check_deflection_scale",
    "deflection_note",
    "frame_axes_length",
    "is_flat",
    "orbit_eye",
    "with_points",
    "workspace_box",
]

#: Size of the largest base deflection in the 3D view, as a share of the workspace size.
DEFLECTION_SHARE = 0.02
#: Length of the end-tip frame's axes, as a share of the workspace size.
AXES_SHARE = 0.1


def check_deflection_scale(deflection_scale: float | None) -> None:
    """Raise ValueError unless ``deflection_scale`` is None or a finite factor of at least 1."""
    if deflection_scale is not None and not (
        math.isfinite(deflection_scale) and deflection_scale >= 1.0
    ):
        raise ValueError(
            f"deflection_scale: expected a finite factor >= 1 or None, got {deflection_scale!r}"
        )


def auto_deflection_scale(tr: Trajectory, box: tuple[np.ndarray, np.ndarray]) -> float:
    r"""A round factor (1, 2, 5, 10, 20, 50, ...) for the base deflection in the 3D view.

    Chosen, of the round values, nearest (on a log scale) to the one that
    draws the largest recorded :math:`|\Delta\xi|` as :data:`DEFLECTION_SHARE`
    (2 %) of the workspace size :math:`L` (the largest side of ``box``,
    :func:`workspace_box`); never below 1.  A rotational base coordinate
    counts as the arc it sweeps at :math:`L`, :math:`|\Delta\theta|\,L`.
    """
    robot = tr.robot
    lo, hi = box
    size = float(np.max(np.asarray(hi) - np.asarray(lo)))
    dxi = np.abs(tr.dxi[animation_rows(tr)])
    if dxi.size == 0 or not size > 0.0:
        return 1.0
    rotational = [not robot.is_prismatic(b) for b in robot.base_joints]
    lever = np.where(rotational, size, 1.0)
    finite = dxi[np.isfinite(dxi).all(axis=1)]
    largest = float(np.max(finite * lever)) if finite.size else 0.0
    if not largest > 0.0:
        return 1.0
    wanted = DEFLECTION_SHARE * size / largest
    if wanted <= 1.0:
        return 1.0
    decade = 10.0 ** math.floor(math.log10(wanted))
    candidates = [m * decade for m in (1.0, 2.0, 5.0, 10.0)]
    best = min(candidates, key=lambda c: abs(math.log(c / wanted)))
    return float(f"{max(best, 1.0):.12g}")


def deflection_note(scale: float) -> str:
    """How the 3D view draws the base deflection, one Markdown line."""
    if scale == 1.0:
        return "- 3D view: base deflection drawn to scale (×1)"
    return (
        f"- 3D view: base deflection from equilibrium drawn **×{scale:g}** (3D view only; "
        "the arm rides on the scaled base, while the end-tip paths, points and frames "
        "stay at their true positions)"
    )


def frame_axes_length(box: tuple[np.ndarray, np.ndarray]) -> float:
    """Length of the end-tip frame's arrows [m]: :data:`AXES_SHARE` of the workspace size."""
    lo, hi = box
    return max(AXES_SHARE * float(np.max(np.asarray(hi) - np.asarray(lo))), 0.005)


def workspace_box(tr: Trajectory, exp: Experiment) -> tuple[np.ndarray, np.ndarray]:
    """Box (lo, hi) around the world origin, the joints and the end tip over the run [m].

    Taken at the initial state and at about 50 of the animation rows.
    """
    robot = exp.robot
    data = robot.model.createData()
    rows = animation_rows(tr)
    rows = rows[:: max(1, rows.size // 50)]
    pts = [np.zeros(3)]
    for xi, q in [(exp.xi0, exp.q0)] + [(tr.xi[i], tr.q[i]) for i in rows]:
        if not (np.isfinite(xi).all() and np.isfinite(q).all()):
            continue
        pin.forwardKinematics(robot.model, data, robot.full_q(xi, q))
        pin.updateFramePlacements(robot.model, data)
        pts += [m.translation.copy() for m in data.oMi[1:]]
        pts.append(data.oMf[robot.frame_id].translation.copy())
    pts = np.array(pts)
    return pts.min(axis=0), pts.max(axis=0)


def with_points(
    box: tuple[np.ndarray, np.ndarray], points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The box (lo, hi) widened to hold ``points`` [m], shape (n, 3)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if points.size == 0:
        return box
    return np.minimum(box[0], points.min(axis=0)), np.maximum(box[1], points.max(axis=0))


def is_flat(box: tuple[np.ndarray, np.ndarray]) -> bool:
    """The box is about horizontal: its height is under a tenth of its largest horizontal side.

    A planar arm moving in the horizontal plane (TREP-R) is best seen from
    above, an arm that rises out of it from the side.
    """
    lo, hi = box
    size = np.asarray(hi, dtype=float) - np.asarray(lo, dtype=float)
    return bool(size[2] <= 0.1 * float(np.max(size[:2])))


#: The camera this much farther from the box's centre than its half-diagonal (x its
#: direction): room around the box at the view's edges.
FRAME_MARGIN = 1.15


def orbit_eye(lo: np.ndarray, hi: np.ndarray, direction: Sequence[float]) -> rrb.EyeControls3D:
    """Camera looking at the centre of the box (lo, hi), z up.

    It stands at ``direction`` times the box's half-diagonal (at least 5 cm),
    and a :data:`FRAME_MARGIN` more, from the centre; for a flat box (height 0)
    the horizontal half-diagonal.  Without the margin the view cut the tip off
    at its top edge where the arm reached the box's corner.
    """
    centre = 0.5 * (lo + hi)
    radius = FRAME_MARGIN * max(0.5 * float(np.linalg.norm(hi - lo)), 0.05)
    return rrb.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital,
        position=centre + radius * np.asarray(direction, dtype=float),
        look_target=centre,
        eye_up=(0.0, 0.0, 1.0),
    )
