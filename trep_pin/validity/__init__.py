r"""Whether a run's figures can be cited: its status and its warnings.

A run ends in one of four states (:class:`~trep_pin.trajectory.Status`): ``completed`` (it ran
to its duration), ``diverged`` (it stopped at a divergence threshold),
``interrupted`` (Ctrl-C, SIGTERM) or ``failed`` (an error, in a user's
resolver say).  A completed run can still have done something that makes
its figures unfit to quote; :func:`assess` says what, as a list of
:class:`RunWarning`, each with a ``code`` and its figures:

=====================  ======================================================
``tracking_lost``      the tip's position error stayed above
                       ``tracking_error`` (or the orientation error above
                       ``orientation_error``) for longer than
                       ``tracking_time``, or a completed run ended above it:
                       the run no longer follows its path
``joint_limit``        a joint was at a position limit (within
                       ``limit_band``, or pressed into its end stop): the
                       motion was the limit's, not the resolver's; or a
                       base joint was past its URDF range; seconds per joint
``command_saturated``  the command sent to a joint was at its velocity limit,
                       cut by the joint-limit guard, or on one of the
                       guard's bounds near a position limit whoever put it
                       there (the QP's constraints, a resolver that calls
                       the guard itself), or on the resolver's own bounds
                       (the QP's ``velocity_scale``) in more than
                       ``saturation_fraction`` of the steps (per joint)
``speed_exceeded``     a joint's measured velocity was beyond its velocity
                       limit in more than ``saturation_fraction`` of the
                       steps, at a row or at a sub-step's end between two
                       (``dq_peak``) (the servo overshot a command at or
                       near it: no such motor); share per joint and the
                       peak as a multiple of the limit
``torque_saturated``   a joint's servo torque was at its effort limit in
                       more than ``saturation_fraction`` of the steps, or
                       beyond it in any step (a servo that does not clip:
                       ``saturate_torque: false``); fraction per joint
``base_unresolved``    the base's natural frequency (arm held; the spring's
                       and gravity's stiffness), at the start or at rows
                       spread over the run, is above the Nyquist frequency
                       of the control period: the controller cannot act on
                       the mode, and the rows, one per period, alias it
``not_converged``      the convergence check (:mod:`trep_pin.convergence`)
                       found a summary figure that moves with the
                       integration step beyond its tolerance, or a
                       warning one integration gives and the other not
=====================  ======================================================

Only a ``completed`` run with no warning is a clean result
(:func:`is_clean`); every table, panel and sweep of trep-pin shows the
warnings where it shows the figures.  The thresholds are the recipe's
``validity`` section (:class:`ValidityCriteria`, documented defaults).
"""

from __future__ import annotations

from ..trajectory import Status
from .base import base_unresolved, recorded_base_unresolved
from .criteria import RunWarning, ValidityCriteria, criteria_dict
from .limits import command_saturated, joint_limit, speed_exceeded, torque_saturated
from .tracking import tracking_lost

__all__ = [
    "STATUSES",
    "WARNING_CODES",
    "RunWarning",
    "ValidityCriteria",
    "assess",
    "base_unresolved",
    "criteria_dict",
    "is_clean",
    "status_label",
]

STATUSES = tuple(s.value for s in Status)  #: the words of :class:`~trep_pin.trajectory.Status`
WARNING_CODES = (
    "tracking_lost",
    "joint_limit",
    "command_saturated",
    "speed_exceeded",
    "torque_saturated",
    "base_unresolved",
    "not_converged",
)


def is_clean(status: str, warnings) -> bool:
    """Only a completed run without warnings is a clean result."""
    return status == "completed" and not warnings


def status_label(status: str, warnings) -> str:
    """``completed``, ``completed (joint_limit, tracking_lost)`` (the codes of the
    warnings, each once), ``diverged``, ..."""
    codes = [
        w if isinstance(w, str) else (w["code"] if isinstance(w, dict) else w.code)
        for w in warnings or ()
    ]  # codes, the dicts of summary.json, or RunWarning
    codes = list(dict.fromkeys(codes))
    if not codes:
        return status
    return f"{status} ({', '.join(codes)})"


def assess(
    tr, criteria: ValidityCriteria | None = None, guard=None, resolver=None
) -> list[RunWarning]:
    """The warnings of a recorded run ``tr`` (a :class:`~trep_pin.trajectory.Trajectory`;
    see the module docstring) by ``criteria`` (default :class:`ValidityCriteria`).  A
    command on a bound of ``guard`` (the run's :class:`~trep_pin.limits.LimitGuard`,
    bound to the robot) or of the ``resolver``'s own
    (:meth:`~trep_pin.resolvers.Resolver.command_bounds`, the QP's) at the recorded ``q``
    counts as saturated, whoever put it there."""
    c = criteria or ValidityCriteria()
    if tr.count < 2:
        return []
    dt = float(tr.t[1] - tr.t[0])
    own = resolver.command_bounds(tr.robot) if resolver is not None else None
    return [
        *tracking_lost(tr, c, dt),
        *joint_limit(tr, c, dt),
        *command_saturated(tr, c, [g for g in (guard, own) if g is not None]),
        *speed_exceeded(tr, c),
        *torque_saturated(tr, c),
        *recorded_base_unresolved(tr, dt),
    ]
