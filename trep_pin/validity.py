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
                       motion was the limit's, not the resolver's; seconds
                       per joint
``command_saturated``  the command sent to a joint was at its velocity limit,
                       cut by the joint-limit guard, or on one of the
                       guard's bounds near a position limit whoever put it
                       there (the QP's constraints, a resolver that calls
                       the guard itself), or on the resolver's own bounds
                       (the QP's ``velocity_scale``) in more than
                       ``saturation_fraction`` of the steps (per joint)
``torque_saturated``   a joint's servo torque was at its effort limit in
                       more than ``saturation_fraction`` of the steps, or
                       beyond it in any step (a servo that does not clip:
                       ``saturate_torque: false``); fraction per joint
``base_unresolved``    the base's natural frequency (arm held, at the
                       start; the spring's and gravity's stiffness) is above the Nyquist frequency of the
                       control period: the controller cannot act on the
                       mode, and the rows, one per period, alias it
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

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from .equilibrium import equilibrium_stiffness
from .exceptions import TrepPinError
from .trajectory import Status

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
    "torque_saturated",
    "base_unresolved",
    "not_converged",
)


@dataclass(frozen=True)
class ValidityCriteria:
    """Thresholds of the warnings (recipe section ``validity``).

    Attributes:
        tracking_error: Position error beyond which the tip has left its
            path [m].
        orientation_error: Orientation error beyond which it has [rad].
        tracking_time: How long the error must stay beyond them [s].
        limit_band: A joint this close to a position limit is at it
            [rad or m].
        saturation_fraction: Share of the steps a joint's command or torque
            may spend at its limit without a warning [-] (0: any step warns;
            the default 1 % lets the one-step torque peak of a start from
            rest pass, not a run that rides its limits).
    """

    tracking_error: float = 0.01
    orientation_error: float = 0.05
    tracking_time: float = 0.1
    limit_band: float = 1e-3
    saturation_fraction: float = 0.01

    def __post_init__(self):
        for key in ("tracking_error", "orientation_error", "tracking_time", "limit_band"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and value > 0 and math.isfinite(value)):
                raise TrepPinError(f"validity {key}: expected a finite number > 0, got {value!r}")
        f = self.saturation_fraction
        if not (isinstance(f, (int, float)) and 0.0 <= f < 1.0):
            raise TrepPinError(f"validity saturation_fraction: expected 0 <= f < 1, got {f!r}")


@dataclass(frozen=True)
class RunWarning:
    """One reason not to take a run's figures at face value.

    Attributes:
        code: One of :data:`WARNING_CODES`.
        message: One line for people.
        figures: The numbers behind it (JSON-ready: floats, strings, and
            mappings of joint name to float).
    """

    code: str
    message: str
    figures: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """``{"code": ..., "message": ..., **figures}``, as ``summary.json`` holds it."""
        return {"code": self.code, "message": self.message, **self.figures}

    @classmethod
    def from_dict(cls, d: dict) -> RunWarning:
        rest = {k: v for k, v in d.items() if k not in ("code", "message")}
        return cls(d["code"], d.get("message", d["code"]), rest)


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


def _longest_run(mask: np.ndarray) -> tuple[int, int]:
    """Length and start index of the longest run of True in ``mask`` (0, -1 if none)."""
    if not mask.any():
        return 0, -1
    m = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(m))
    starts, ends = edges[::2], edges[1::2]
    k = int(np.argmax(ends - starts))
    return int(ends[k] - starts[k]), int(starts[k])


def _per_joint(names, values, keep) -> dict:
    return {j: float(v) for j, v, k in zip(names, values, keep) if k}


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
        *_tracking(tr, c, dt),
        *_joint_limit(tr, c, dt),
        *_command_saturated(tr, c, [g for g in (guard, own) if g is not None]),
        *_torque_saturated(tr, c),
        *_base_unresolved(tr, dt),
    ]


def _joint_limit(tr, c: ValidityCriteria, dt: float) -> list[RunWarning]:
    """``joint_limit``: within the band of a finite limit, or pressed into the stop."""
    robot = tr.robot
    q = tr.q
    lo, hi = robot.q_min, robot.q_max
    with np.errstate(invalid="ignore"):
        at = (q >= hi - c.limit_band) | (q <= lo + c.limit_band)
    contact = getattr(tr, "in_contact", None)
    if contact is not None and contact.shape == at.shape:
        at |= contact
    seconds = at.sum(axis=0) * dt
    if not seconds.any():
        return []
    worst = float(np.nanmax(np.maximum(q - hi, lo - q)))
    return [
        RunWarning(
            "joint_limit",
            "at a joint position limit: "
            + ", ".join(f"{j} {s:.3g} s" for j, s in zip(robot.arm_joints, seconds) if s)
            + (f" (pressed {worst:.2g} past it, into the end stop)" if worst > 1e-6 else ""),
            {
                "seconds": _per_joint(robot.arm_joints, seconds, seconds > 0),
                "max_past_limit": max(worst, 0.0),
            },
        )
    ]


def _command_saturated(tr, c: ValidityCriteria, guards=()) -> list[RunWarning]:
    """``command_saturated``: commands at the velocity limit, cut by the limit guard, or on
    one of the bounds of ``guards`` (the run's guard, the resolver's own: the same bounds at
    the recorded ``q`` as they computed)."""
    robot = tr.robot
    vmax = np.where(robot.dq_max > 0, robot.dq_max, np.inf)
    cmd = tr.dq_cmd[: tr.count]
    finite = np.isfinite(cmd).all(axis=1)
    with np.errstate(invalid="ignore"):
        at_speed = np.abs(cmd) >= vmax * (1.0 - 1e-9)
    limited = getattr(tr, "limited", None)
    if limited is not None and limited.shape == at_speed.shape:
        at_speed |= limited
    for guard in guards:
        if getattr(guard, "limits", None) is not None:
            at_speed |= _on_bounds(guard, tr.q[: tr.count], cmd)
    at_speed &= finite[:, None]
    n_cmd = max(int(finite.sum()), 1)
    frac = at_speed.sum(axis=0) / n_cmd
    if not np.any(frac > c.saturation_fraction):
        return []
    keep = frac > 0
    return [
        RunWarning(
            "command_saturated",
            "command at its limit (the velocity limit, or the joint-limit guard's bound): "
            + ", ".join(
                f"{j} {100 * f:.3g} % of steps"
                for j, f, k in zip(robot.arm_joints, frac, keep)
                if k
            ),
            {"fraction": _per_joint(robot.arm_joints, frac, keep)},
        )
    ]


def _on_bounds(guard, q: np.ndarray, cmd: np.ndarray) -> np.ndarray:
    """Per step and joint: the command on a bound of ``guard`` at ``q`` (to 1e-7 of the
    bound, at least 1e-7 rad/s: a QP's solution sits there to its solver's tolerance)."""
    lb, ub = guard.bounds(q)
    with np.errstate(invalid="ignore"):
        on_upper = ub - cmd <= 1e-7 * np.maximum(np.abs(ub), 1.0)
        on_lower = cmd - lb <= 1e-7 * np.maximum(np.abs(lb), 1.0)
    return (on_upper & np.isfinite(ub)) | (on_lower & np.isfinite(lb))


def _torque_saturated(tr, c: ValidityCriteria) -> list[RunWarning]:
    """``torque_saturated``: the servo torque at its effort limit (clipped) in more than the
    criterion's share of steps, or beyond it (unclipped: no such motor) in any step."""
    robot, steps = tr.robot, tr.count
    sat = getattr(tr, "torque_saturated", None)
    clipped = np.zeros((steps, robot.n), dtype=bool)
    if sat is not None and sat.ndim == 2 and sat.shape[0] >= steps and sat.shape[1] == robot.n:
        clipped = sat[:steps].astype(bool)
    tmax = np.where(robot.tau_max > 0, robot.tau_max, np.inf)
    with np.errstate(invalid="ignore"):
        beyond = np.abs(tr.tau[:steps]) > tmax * (1.0 + 1e-9)
    frac = (clipped | beyond).sum(axis=0) / steps  # assess: steps >= 2
    if not (np.any(frac > c.saturation_fraction) or beyond.any()):
        return []
    keep = frac > 0
    over = beyond.any(axis=0)  # such joints are among those kept
    message = "servo torque at the effort limit: "
    if over.any():
        message = "servo torque at or beyond the effort limit (beyond it: not clipped): "
    return [
        RunWarning(
            "torque_saturated",
            message
            + ", ".join(
                f"{j} {100 * f:.3g} % of steps"
                for j, f, k in zip(robot.arm_joints, frac, keep)
                if k
            ),
            {
                "fraction": _per_joint(robot.arm_joints, frac, keep),
                **_beyond(robot, tr.tau[:steps], tmax, over),
            },
        )
    ]


def _beyond(robot, tau: np.ndarray, tmax: np.ndarray, over: np.ndarray) -> dict:
    """The largest torque of each joint that went past its effort limit unclipped, as a
    multiple of the limit (``{}`` when none did)."""
    if not over.any():
        return {}
    ratio = np.zeros(over.shape)
    ratio[over] = np.nanmax(np.abs(tau[:, over]), axis=0) / tmax[over]  # a value past it each
    return {"max_over_limit": _per_joint(robot.arm_joints, ratio, over)}


def _base_unresolved(tr, dt: float) -> list[RunWarning]:
    """``base_unresolved`` of a recorded run, at its first row (:func:`base_unresolved`)."""
    w = base_unresolved(tr.robot, tr.xi[0], tr.q[0], dt)
    return [] if w is None else [w]


def base_unresolved(robot, xi, q, dt: float) -> RunWarning | None:
    """``base_unresolved``: the base's natural frequency at ``(xi, q)``, the arm held (spring
    and gravity), above the Nyquist frequency of the control period ``dt``; or None."""
    if not np.isfinite(xi).all():
        return None
    H_b, K = robot.kinematics(xi, q).H_b, equilibrium_stiffness(robot, xi, q)
    omega = math.sqrt(max(float(np.linalg.eigvals(np.linalg.solve(H_b, K)).real.max()), 0))
    if omega * dt <= math.pi:
        return None
    f, nyquist = omega / (2.0 * math.pi), 0.5 / dt
    return RunWarning(
        "base_unresolved",
        f"the base's natural frequency, {f:.4g} Hz with the arm held, is above the "
        f"control rate's Nyquist frequency ({nyquist:.4g} Hz): the controller cannot act "
        "on that mode, and the deflection recorded once a period aliases it",
        {"frequency_hz": f, "nyquist_hz": nyquist},
    )


def _bridged(mask: np.ndarray, gap: int) -> np.ndarray:
    """``mask`` with its runs of False shorter than ``gap`` between two True filled in."""
    if not mask.any():
        return mask
    out = mask.copy()
    m = np.concatenate(([True], mask, [True])).astype(np.int8)
    edges = np.flatnonzero(np.diff(m))  # starts and ends of the False runs
    first, last = np.flatnonzero(mask)[[0, -1]]
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a < gap and a > first and b <= last:
            out[a:b] = True
    return out


def _tracking(tr, c: ValidityCriteria, dt: float) -> list[RunWarning]:
    """``tracking_lost`` for the position and the orientation error.

    The error is beyond its threshold over a stretch longer than
    ``tracking_time`` in which it never stays below it for
    ``tracking_time`` or more: an error that oscillates through the
    threshold (a vibrating tip) counts as lost, a single short spike does not.
    A completed run that ends beyond it has lost its path however short the
    last stretch (a stretch the end cuts off could never grow long enough).
    """
    out = []
    need = int(math.floor(c.tracking_time / dt + 1e-9)) + 1  # rows spanning > tracking_time
    checks = [("position", tr.e_track, c.tracking_error, "m", 1e3, "mm")]
    if tr.robot.task.orientation_axes:
        checks.append(("orientation", tr.e_rot, c.orientation_error, "rad", 1.0, "rad"))
    for what, err, threshold, unit, scale, shown in checks:
        with np.errstate(invalid="ignore"):
            over = ~(err <= threshold)  # nan counts as lost
        length, start = _longest_run(_bridged(over, need))
        end = ""
        if length < need:
            if not (tr.completed and over.size and over[-1]):
                continue
            start = int(np.flatnonzero(~over)[-1]) + 1 if not over.all() else 0
            length, end = over.size - start, " to the end of the run"
        t0 = float(tr.t[start])
        out.append(
            RunWarning(
                "tracking_lost",
                f"{what} error above {threshold * scale:g} {shown} for {length * dt:.3g} s "
                f"from t = {t0:.3f} s{end} (up to {float(np.nanmax(err)) * scale:.3g} {shown})",
                {
                    "error": what,
                    "threshold": threshold,
                    "unit": unit,
                    "longest_s": length * dt,
                    "from_t": t0,
                    "max_error": float(np.nanmax(err)),
                },
            )
        )
    return out


def criteria_dict(c: ValidityCriteria) -> dict:
    """The thresholds as ``summary.json`` records them."""
    return asdict(c)
