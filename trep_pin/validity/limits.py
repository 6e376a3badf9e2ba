"""The warnings of a run's limits: ``joint_limit``, ``command_saturated``,
``speed_exceeded`` and ``torque_saturated``."""

from __future__ import annotations

import numpy as np

from .criteria import RunWarning, ValidityCriteria
from .criteria import per_joint as _per_joint


def joint_limit(tr, c: ValidityCriteria, dt: float) -> list[RunWarning]:
    """``joint_limit``: an arm joint within the band of a finite limit, or pressed into the
    stop; a base joint past its range (the beam cannot deflect so far: a run whose
    ``max_deflection`` is beyond the range lets it)."""
    robot = tr.robot
    q = tr.q
    lo, hi = robot.q_min, robot.q_max
    with np.errstate(invalid="ignore"):
        at = (q >= hi - c.limit_band) | (q <= lo + c.limit_band)
    contact = getattr(tr, "in_contact", None)
    if contact is not None and contact.shape == at.shape:
        at |= contact
    seconds = at.sum(axis=0) * dt
    base_seconds, base_worst = _base_past_range(tr, dt)
    if not (seconds.any() or base_seconds.any()):
        return []
    worst = float(np.nanmax(np.maximum(q - hi, lo - q)))
    parts = [f"{j} {s:.3g} s" for j, s in zip(robot.arm_joints, seconds) if s]
    message = "at a joint position limit: " + ", ".join(parts) if parts else ""
    if worst > 1e-6 and parts:
        message += f" (pressed {worst:.2g} past it, into the end stop)"
    figures = {
        "seconds": _per_joint(robot.arm_joints, seconds, seconds > 0),
        "max_past_limit": max(worst, 0.0),
    }
    if base_seconds.any():
        past = ", ".join(
            f"{j} {s:.3g} s (up to {robot.show_value(j, w, 1)} past it)"
            for j, s, w in zip(robot.base_joints, base_seconds, base_worst)
            if s
        )
        message += ("; " if parts else "") + f"base past its joint range: {past}"
        figures["base_seconds"] = _per_joint(robot.base_joints, base_seconds, base_seconds > 0)
        figures["base_max_past_range"] = _per_joint(robot.base_joints, base_worst, base_seconds > 0)
    return [RunWarning("joint_limit", message, figures)]


def _base_past_range(tr, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Seconds each base joint spent past its URDF range, and how far past at most; the
    last row of a diverged run (its divergence, said by its status) left out."""
    robot = tr.robot
    rows = tr.count - 1 if tr.diverged else tr.count
    xi = tr.xi[: max(rows, 0)]
    lo, hi = robot.xi_min, robot.xi_max
    tol = 1e-9 * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))
    with np.errstate(invalid="ignore"):
        over = np.where(np.isfinite(xi), np.maximum(xi - hi, lo - xi), 0.0)
    past = over > tol
    worst = np.where(past, over, 0.0).max(axis=0) if xi.shape[0] else np.zeros(robot.k)
    return past.sum(axis=0) * dt, worst


def command_saturated(tr, c: ValidityCriteria, guards=()) -> list[RunWarning]:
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


def _with_peaks(rows: np.ndarray, peak: np.ndarray | None) -> np.ndarray:
    """The rows' magnitudes with, where the run kept one (``tau_peak``, ``dq_peak``) of the
    shape they need, the largest of each period's sub-steps."""
    steps = rows.shape[0]
    if peak is not None and peak.shape[0] >= steps and peak.shape[1:] == rows.shape[1:]:
        return np.fmax(rows, peak[:steps])
    return rows


def speed_exceeded(tr, c: ValidityCriteria) -> list[RunWarning]:
    """``speed_exceeded``: the measured joint velocity beyond the velocity limit in more than
    the criterion's share of the recorded steps, at a row or at the end of a sub-step
    between two (``dq_peak``, kept for control periods of more than one)."""
    robot = tr.robot
    vmax = np.where(robot.dq_max > 0, robot.dq_max, np.inf)
    dq = _with_peaks(np.abs(tr.dq[: tr.count]), getattr(tr, "dq_peak", None))
    with np.errstate(invalid="ignore"):
        beyond = dq > vmax * (1.0 + 1e-9)
    frac = beyond.sum(axis=0) / max(tr.count, 1)
    if not np.any(frac > c.saturation_fraction):
        return []
    keep = frac > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        peak = np.nanmax(np.where(beyond, dq, 0.0), axis=0) / vmax
    return [
        RunWarning(
            "speed_exceeded",
            "measured joint velocity beyond its velocity limit: "
            + ", ".join(
                f"{j} {100 * f:.3g} % of steps (up to {_times(p)} the limit)"
                for j, f, p, k in zip(robot.arm_joints, frac, peak, keep)
                if k
            ),
            {
                "fraction": _per_joint(robot.arm_joints, frac, keep),
                "max_over_limit": _per_joint(robot.arm_joints, peak, keep),
            },
        )
    ]


def torque_saturated(tr, c: ValidityCriteria) -> list[RunWarning]:
    """``torque_saturated``: the servo torque at its effort limit (clipped) in more than the
    criterion's share of steps, or beyond it (unclipped: no such motor) in any step, at a
    row or, for a servo that does not clip, at any sub-step between (``tau_peak``)."""
    robot, steps = tr.robot, tr.count
    sat = getattr(tr, "torque_saturated", None)
    clipped = np.zeros((steps, robot.n), dtype=bool)
    if sat is not None and sat.ndim == 2 and sat.shape[0] >= steps and sat.shape[1] == robot.n:
        clipped = sat[:steps].astype(bool)
    tmax = np.where(robot.tau_max > 0, robot.tau_max, np.inf)
    tau = _with_peaks(np.abs(tr.tau[:steps]), getattr(tr, "tau_peak", None))
    with np.errstate(invalid="ignore"):
        beyond = tau > tmax * (1.0 + 1e-9)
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
                **_beyond(robot, tau, tmax, over),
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


def _times(ratio: float) -> str:
    """``1.41x``, or ``0.04 % above`` for a ratio that ``x`` would show as 1."""
    return f"{ratio:.3g}x" if ratio >= 1.005 else f"{100 * (ratio - 1):.2g} % above"
