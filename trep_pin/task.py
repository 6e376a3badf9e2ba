r"""The task: which end-tip coordinates the controller follows, and their error.

A :class:`Task` names a frame of the robot and the world axes along which its
position (``x``, ``y``, ``z``) and orientation (``rx``, ``ry``, ``rz``) are
controlled; ``m`` task coordinates in all.  See ``docs/method.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .exceptions import DimensionError, ModelError
from .linalg import fast_index

__all__ = ["AXES", "ORIENTATION_AXES", "POSITION_AXES", "TASK_AXES", "Task"]

POSITION_AXES = ("x", "y", "z")
ORIENTATION_AXES = ("rx", "ry", "rz")
#: Every task axis, in the row order of a 6-D frame Jacobian ``[linear; angular]``.
TASK_AXES = POSITION_AXES + ORIENTATION_AXES
AXES = POSITION_AXES  # the position axes (world x, y, z)


@dataclass(frozen=True)
class Task:
    r"""The controlled end-tip coordinates: position and orientation axes.

    **Frame convention.**  Every axis is a *world* axis at the task frame's
    origin (Pinocchio ``LOCAL_WORLD_ALIGNED``): ``x``, ``y``, ``z`` the tip
    position :math:`p` [m], ``rx``, ``ry``, ``rz`` the orientation, whose
    velocity is the tip's angular velocity :math:`\omega` in world axes
    [rad/s] (rows 3..5 of the frame Jacobian).  The task Jacobian ``J`` has
    one row per axis, in the order of ``axes``.

    **Task coordinates** (``Kinematics.p``, the recorded ``p_<axis>``): the
    position components, and for an orientation axis the component of the
    rotation vector :math:`\log_3 R` of the tip's world rotation
    :math:`R = R_{world,tip}` [rad].

    **Task error** (:meth:`error`), fed back in eq. (23)
    :math:`v_{ref} = v_d + K e`: :math:`p_d - p` on the position axes and,
    on the orientation axes, the components of the world-frame rotation
    vector

    .. math:: e_R = \log_3(R_d R^T),

    so that :math:`\dot e_R \approx \omega_d - \omega` and, with
    :math:`v_d = [\dot p_d; \omega_d]` in world axes, the error decays as
    :math:`e^{-K t}` in the linear regime.  With all three orientation axes
    this is the exact log-map error.  With a subset (e.g. ``rz`` only, a
    planar arm) the controlled components of :math:`e_R` are used: exact
    when the relative rotation :math:`R_d R^T` is about one controlled
    axis (always so for a planar arm's tip), an approximation otherwise.

    Attributes:
        frame: Name of the end-tip frame in the URDF (a link or a joint).
        axes: Controlled axes, distinct, among ``("x", "y", "z", "rx", "ry",
            "rz")``, in the order of the task coordinates, e.g. ``("x", "y")``
            or ``("x", "y", "z", "rx", "ry", "rz")`` for the full pose.
    """

    frame: str
    axes: tuple[str, ...] = ("x", "y")

    def __post_init__(self):
        axes = tuple(self.axes)
        if not axes:
            raise ModelError(
                f"task.axes: expected at least one of {list(TASK_AXES)}", field="task.axes"
            )
        for a in axes:
            if a not in TASK_AXES:
                raise ModelError(
                    f"task.axes: unknown axis {a!r}; expected one of {list(TASK_AXES)}",
                    field="task.axes",
                )
        if len(set(axes)) != len(axes):
            raise ModelError(f"task.axes: repeated axis in {list(axes)}", field="task.axes")
        object.__setattr__(self, "axes", axes)
        # the error's orientation rows and the log3 components they take, worked out once
        oi = [i for i, a in enumerate(axes) if a in ORIENTATION_AXES]
        comps = [TASK_AXES.index(axes[i]) - 3 for i in oi]
        object.__setattr__(self, "_error_rows", fast_index(oi) if oi else None)
        object.__setattr__(self, "_error_comps", fast_index(comps) if oi else None)

    @property
    def rows(self) -> list[int]:
        """Rows of a world-aligned 6-D frame Jacobian that the task keeps."""
        return [TASK_AXES.index(a) for a in self.axes]

    @property
    def position_index(self) -> list[int]:
        """Indices of the position axes among the task coordinates."""
        return [i for i, a in enumerate(self.axes) if a in POSITION_AXES]

    @property
    def orientation_index(self) -> list[int]:
        """Indices of the orientation axes among the task coordinates."""
        return [i for i, a in enumerate(self.axes) if a in ORIENTATION_AXES]

    @property
    def position_axes(self) -> tuple[str, ...]:
        """The position axes of the task, in task order."""
        return tuple(a for a in self.axes if a in POSITION_AXES)

    @property
    def orientation_axes(self) -> tuple[str, ...]:
        """The orientation axes of the task, in task order."""
        return tuple(a for a in self.axes if a in ORIENTATION_AXES)

    def coordinates(self, position: np.ndarray, R: np.ndarray) -> np.ndarray:
        r"""Task coordinates of a pose: position [m] and :math:`\log_3 R` [rad] components."""
        x6 = np.concatenate((np.asarray(position, dtype=float), pin.log3(R)))
        return x6[self.rows]

    def error(self, pd: np.ndarray, p: np.ndarray, R_d=None, R=None) -> np.ndarray:
        r"""Task error :math:`e`: :math:`p_d - p`, orientation rows :math:`\log_3(R_d R^T)`.

        Args:
            pd: Desired task coordinates, shape (m,).
            p: Actual task coordinates, shape (m,).
            R_d: Desired world rotation of the task frame (needed with
                orientation axes).
            R: Actual world rotation of the task frame (same).
        """
        e = pd - p
        rows = self._error_rows
        if rows is not None:
            if R_d is None or R is None:
                raise DimensionError(
                    f"task error: the task has orientation axes {list(self.orientation_axes)}; "
                    "expected the desired and actual rotations"
                )
            e[rows] = pin.log3(R_d @ R.T)[self._error_comps]
        return e
