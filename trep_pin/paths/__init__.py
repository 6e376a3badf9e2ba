r"""Reference paths :math:`p_d(t)`, :math:`v_d(t) = \dot p_d(t)` in task coordinates.

Every path has a ``duration`` [s]; after it, the path holds its end point
(:math:`v_d = 0`).  The time law along a path is ``linear`` (constant rate,
the paper's :math:`\dot q_*`) or ``smooth`` (quintic, zero velocity and
acceleration at both ends).

:class:`Arc`, :class:`Line` and :class:`Hold` move a point in the
coordinates they are given (2-D or 3-D positions).  A task with orientation
axes (see :class:`~trep_pin.task.Task`) takes a :class:`TaskPath`: such a
position path for its position axes and an orientation reference,
:class:`OrientationHold` or :class:`Slerp`, giving :math:`R_d(t)` and the
angular velocity :math:`\omega_d(t)` in world axes.
"""

from .base import (
    TIMINGS,
    Reference,
    ReferencePath,
    check_timing,
    sample_many,
    sampled,
    time_law,
    time_law_many,
)
from .orientation import (
    Orientation,
    OrientationHold,
    Slerp,
    TaskPath,
    as_rotation,
    rotation_from_rpy,
)
from .position import Arc, Hold, Line

__all__ = [
    "TIMINGS",
    "Arc",
    "Hold",
    "Line",
    "Orientation",
    "OrientationHold",
    "Reference",
    "ReferencePath",
    "Slerp",
    "TaskPath",
    "as_rotation",
    "check_timing",
    "rotation_from_rpy",
    "sample_many",
    "sampled",
    "time_law",
    "time_law_many",
]
