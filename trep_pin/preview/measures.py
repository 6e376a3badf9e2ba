r"""What a recipe's path asks of the arm, before any simulation: :func:`preview`.

The recipe's resolver is rolled out kinematically along its path
(:func:`trep_pin.rollout.rollout`: rigid base at its static equilibrium,
:math:`\Delta\xi = 0`, an ideal servo that saturates at the velocity limits,
no joint-limit guard), and along the joint path it measures

* the joint positions against their limits (the margin, negative beyond),
* the resolver's joint speeds against the velocity limits,
* the torques the motion needs, estimated as :math:`\tau \approx g_m(q) + H_m(q)\,\ddot q`
  (gravity plus the arm's own inertia, base at rest, velocity terms left out;
  :math:`\ddot q` by differences of the command), against the effort limits,
* the kinematic singularities: :math:`\det JJ^T` and the scale-free inverse
  condition number :math:`\sigma_{min}(J)/\sigma_{max}(J)` of the task
  Jacobian,
* the algorithmic singularities: the sign changes of :math:`\det J_{vs}` and the
  smallest algorithmic-singularity measure (:mod:`trep_pin.redundancy`),
* the task error of the rollout (a path the arm cannot follow even on a rigid
  base),
* where the resolver's command stops being finite: the rollout stops there, as a
  run would diverge, and so do the figures.

:func:`preview_warnings` turns these into plain warnings (a :class:`PreviewWarning`
per problem).  The vibration is not previewed: the deflection is held at zero,
so what the suppression terms add to the joint motion is not in it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..experiment import Experiment
from ..rollout import RolloutResult, rollout
from ..validity import base_unresolved

#: Inverse condition number of J below which the path counts as near a kinematic singularity.
NEAR_KINEMATIC = 0.1
#: Samples of the torque and conditioning pass per second of path (every ~10 ms).
PASS_RATE = 100.0


@dataclass(frozen=True)
class PreviewWarning:
    """One problem the preview found: a code and a plain sentence."""

    code: str
    message: str

    def to_dict(self) -> dict:
        return {"code": self.code, "message": self.message}


@dataclass(frozen=True)
class Preview:
    r"""A recipe's path, rolled out kinematically, and what it asks of the arm.

    Per-step arrays have one row per control period (``t``); the torque and
    conditioning pass has one row per ``t_pass`` (about every 10 ms).

    Attributes:
        experiment: The experiment previewed.
        path: The rollout (joint path, task coordinates, singularity measures,
            the resolver's command ``dq_cmd`` and the task error ``e``).
        margin: Distance to the nearer joint position limit [rad or m] (N, n);
            negative beyond the limit.
        speed_ratio: :math:`|\dot q_{cmd}| / \dot q_{max}` (N, n; ``nan`` where a
            joint has no velocity limit).
        t_pass: Times of the torque and conditioning pass [s].
        tau: Estimated joint torques [N m or N] at ``t_pass`` (n columns).
        tau_gravity: Their gravity part.
        torque_ratio: :math:`|\tau| / \tau_{max}` (``nan`` where a joint has no
            effort limit).
        inverse_condition: :math:`\sigma_{min}(J)/\sigma_{max}(J)` at ``t_pass``.
        warnings: The problems found (:func:`preview_warnings`).
    """

    experiment: Experiment
    path: RolloutResult
    margin: np.ndarray
    speed_ratio: np.ndarray
    t_pass: np.ndarray
    tau: np.ndarray
    tau_gravity: np.ndarray
    torque_ratio: np.ndarray
    inverse_condition: np.ndarray
    warnings: tuple[PreviewWarning, ...] = field(default=())

    @property
    def position_error(self) -> np.ndarray:
        """Norm of the position part of the rollout's task error [m], per step."""
        rows = list(self.experiment.robot.task.position_index)
        return np.linalg.norm(self.path.e[:, rows], axis=1) if rows else np.zeros(len(self.path.t))

    @property
    def orientation_error(self) -> np.ndarray | None:
        """Norm of its orientation part [rad], per step (``None`` without orientation axes)."""
        rows = list(self.experiment.robot.task.orientation_index)
        return np.linalg.norm(self.path.e[:, rows], axis=1) if rows else None

    def figures(self) -> dict:
        """The preview's figures by name, for ``preview.json`` and the table."""
        robot, r = self.experiment.robot, self.path
        names = list(robot.arm_joints)
        crossings = r.crossings()
        det_jvs = np.abs(r.det_Jvs[np.isfinite(r.det_Jvs)])
        e_rot = self.orientation_error
        return {
            "duration": float(r.t[-1]),
            "non_finite_at": r.non_finite_at,
            "steps": int(len(r.t)),
            "max_position_error": float(self.position_error.max()),
            "max_orientation_error": None if e_rot is None else float(e_rot.max()),
            "min_margin": dict(zip(names, _floats(self.margin.min(axis=0)))),
            "max_speed_ratio": dict(zip(names, _floats(_nanmax(self.speed_ratio)))),
            "saturated_fraction": float(np.mean(_nan_to(self.speed_ratio, 0.0).max(axis=1) > 1.0)),
            "max_torque_ratio": dict(zip(names, _floats(_nanmax(self.torque_ratio)))),
            "max_abs_tau": dict(zip(names, _floats(np.abs(self.tau).max(axis=0)))),
            "min_det_JJt": float(np.min(r.det_JJt)),
            "min_inverse_condition": float(np.min(self.inverse_condition)),
            "t_min_inverse_condition": float(self.t_pass[np.argmin(self.inverse_condition)]),
            "det_Jvs_sign_changes": int(len(crossings)),
            "first_det_Jvs_sign_change": float(crossings[0]) if len(crossings) else None,
            "median_abs_det_Jvs": float(np.median(det_jvs)) if det_jvs.size else None,
            "min_as_measure": _finite_min(r.as_measure),
            "resolved_params": self.experiment.resolver.resolved(),
        }


def _floats(a) -> list:
    return [float(x) if math.isfinite(x) else None for x in np.asarray(a, dtype=float)]


def _nan_to(a: np.ndarray, value: float) -> np.ndarray:
    return np.where(np.isfinite(a), a, value)


def _nanmax(a: np.ndarray) -> np.ndarray:
    """Column maxima, ``nan`` for a column without a finite value."""
    finite = np.isfinite(a)
    out = np.where(finite, a, -np.inf).max(axis=0) if len(a) else np.full(a.shape[1], -np.inf)
    return np.where(finite.any(axis=0), out, np.nan)


def _finite_min(a: np.ndarray) -> float | None:
    a = a[np.isfinite(a)]
    return float(a.min()) if a.size else None


def preview(experiment: Experiment) -> Preview:
    """Roll the experiment's resolver out along its path and measure it (see the module).

    About the cost of one kinematics and one resolver call per control period
    (0.3 s on TREP-R's 8 s at 1 ms), plus a torque pass every 10 ms.
    """
    exp = experiment
    robot = exp.robot
    r = rollout(exp)
    margin = np.minimum(r.q - robot.q_min, robot.q_max - r.q)
    vmax = np.where(robot.dq_max > 0, robot.dq_max, np.nan)
    speed_ratio = np.abs(r.dq_cmd) / vmax
    t_pass, tau, tau_g, inv_cond = _torque_pass(exp, r)
    tmax = np.where(robot.tau_max > 0, robot.tau_max, np.nan)
    out = Preview(exp, r, margin, speed_ratio, t_pass, tau, tau_g, np.abs(tau) / tmax, inv_cond)
    return Preview(**{**out.__dict__, "warnings": tuple(preview_warnings(out))})


def _torque_pass(
    exp: Experiment, r: RolloutResult
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Torque estimates and the conditioning of J every ~10 ms of the rollout."""
    robot = exp.robot
    dt = exp.simulator.control_period
    stride = max(1, round(1.0 / (PASS_RATE * dt)))
    rows = np.arange(0, len(r.t), stride)
    data = robot.model.createData()  # the robot's own data is left alone
    dq = held_commands(r.dq_cmd)
    vmax = np.where(robot.dq_max > 0, robot.dq_max, np.inf)
    dq = np.clip(dq, -vmax, vmax)  # what the servo follows
    ddq = np.gradient(dq, dt, axis=0) if len(dq) > 1 else np.zeros_like(dq)
    tau = np.empty((len(rows), robot.n))
    tau_g = np.empty((len(rows), robot.n))
    inv_cond = np.empty(len(rows))
    xi_eq = exp.xi_eq
    for j, i in enumerate(rows):
        g = pin.computeGeneralizedGravity(robot.model, data, robot.full_q(xi_eq, r.q[i]))
        kin = robot.kinematics(xi_eq, r.q[i], xi_eq)
        tau_g[j] = g[robot.arm_v]
        tau[j] = tau_g[j] + kin.H_m @ ddq[i]
        s = np.linalg.svd(kin.J, compute_uv=False)
        inv_cond[j] = s[-1] / s[0] if s[0] > 0 else 0.0
    return r.t[rows], tau, tau_g, inv_cond


def held_commands(dq_cmd: np.ndarray) -> np.ndarray:
    """The commands, a row without one (the final state's, nan) holding the one before: the
    servo keeps following it.  Taken as zero it would read as the joints stopped within a
    control period, a torque spike of ``H_m dq / dt`` at the end of a path still moving."""
    dq = np.array(dq_cmd, dtype=float)
    have = np.isfinite(dq).all(axis=1)
    if have.all():
        return dq
    last = np.maximum.accumulate(np.where(have, np.arange(len(dq)), -1))
    held = np.where(last[:, None] >= 0, dq[np.maximum(last, 0)], 0.0)
    return held


def preview_warnings(p: Preview) -> list[PreviewWarning]:
    """Plain warnings on what the path asks that the arm cannot give, or gives near a
    singularity."""
    return [
        *_stop_warnings(p),
        *_limit_warnings(p),
        *_speed_warnings(p),
        *_torque_warnings(p),
        *_singularity_warnings(p),
        *_tracking_warnings(p),
        *_base_warnings(p),
    ]


def _base_warnings(p: Preview) -> list[PreviewWarning]:
    """The base's mode beyond what the control rate resolves (``base_unresolved`` of
    :mod:`trep_pin.validity`, which the run will have too)."""
    exp = p.experiment
    w = base_unresolved(exp.robot, exp.xi0, exp.q0, exp.simulator.control_period)
    return [] if w is None else [PreviewWarning(w.code, w.message)]


def _stop_warnings(p: Preview) -> list[PreviewWarning]:
    t = p.path.non_finite_at
    if t is None:
        return []
    return [
        PreviewWarning(
            "non_finite_command",
            f"the resolver's command became non-finite at t = {t:.3f} s: the rollout stops "
            f"there (the figures cover {t:.3f} s of {p.experiment.duration:g} s) and a run "
            "diverges there",
        )
    ]


def _joint_value(robot, j: int, value: float) -> str:
    """A joint value in degrees (revolute) or millimetres (prismatic)."""
    return robot.show_value(robot.arm_joints[j], value)


def _limit_warnings(p: Preview) -> list[PreviewWarning]:
    robot, r, out = p.experiment.robot, p.path, []
    band = p.experiment.validity.limit_band
    for j, name in enumerate(robot.arm_joints):
        beyond = np.flatnonzero(p.margin[:, j] < 0.0)
        near = np.flatnonzero(p.margin[:, j] <= band)
        if near.size and not beyond.size:  # within the band a run counts as at the limit
            i = near[0]
            upper = robot.q_max[j] - r.q[i, j] <= r.q[i, j] - robot.q_min[j]
            limit = robot.q_max[j] if upper else robot.q_min[j]
            out.append(
                PreviewWarning(
                    "joint_limit",
                    f"{name} comes within {robot.show_value(name, band, 3)} of its "
                    f"{'upper' if upper else 'lower'} limit {_joint_value(robot, j, limit)} at "
                    f"t = {r.t[i]:.2f} s (validity.limit_band), for "
                    f"{near.size * p.experiment.simulator.control_period:.3g} s: a run there "
                    "warns joint_limit",
                )
            )
        if not beyond.size:
            continue
        i = beyond[0]
        upper = r.q[i, j] > robot.q_max[j]
        limit = robot.q_max[j] if upper else robot.q_min[j]
        worst = r.q[:, j].max() if upper else r.q[:, j].min()
        out.append(
            PreviewWarning(
                "joint_limit",
                f"{name} passes its {'upper' if upper else 'lower'} limit "
                f"{_joint_value(robot, j, limit)} at t = {r.t[i]:.2f} s and reaches "
                f"{_joint_value(robot, j, worst)}: in a run the joint-limit guard holds it "
                "within it, through the arm's redundancy where it can (else the tip leaves "
                "the path: see the run's joint_limit and tracking_lost warnings)",
            )
        )
    return out


def _speed_warnings(p: Preview) -> list[PreviewWarning]:
    robot, r, out = p.experiment.robot, p.path, []
    ratio = _nan_to(p.speed_ratio, 0.0)
    for j, name in enumerate(robot.arm_joints):
        over = np.flatnonzero(ratio[:, j] > 1.0)
        if not over.size:
            continue
        out.append(
            PreviewWarning(
                "joint_speed",
                f"{name} is asked up to {ratio[:, j].max():.2g}x its speed limit "
                f"({robot.dq_max[j]:.3g}) from t = {r.t[over[0]]:.2f} s, in "
                f"{100 * over.size / len(r.t):.1f} % of the steps: the command saturates",
            )
        )
    return out


def _torque_warnings(p: Preview) -> list[PreviewWarning]:
    robot, out = p.experiment.robot, []
    ratio = _nan_to(p.torque_ratio, 0.0)
    for j, name in enumerate(robot.arm_joints):
        if ratio[:, j].max() <= 1.0:
            continue
        i = int(np.argmax(ratio[:, j]))
        gravity = abs(p.tau_gravity[i, j]) >= 0.5 * abs(p.tau[i, j])
        out.append(
            PreviewWarning(
                "effort",
                f"{name} needs an estimated {abs(p.tau[i, j]):.3g} at t = {p.t_pass[i]:.2f} s, "
                f"{ratio[i, j]:.2g}x its effort limit {robot.tau_max[j]:.3g} "
                f"({'mostly gravity' if gravity else 'mostly its acceleration'}): "
                "the servo saturates",
            )
        )
    return out


def _singularity_warnings(p: Preview) -> list[PreviewWarning]:
    r, out = p.path, []
    i = int(np.argmin(p.inverse_condition))
    if p.inverse_condition[i] < NEAR_KINEMATIC:
        out.append(
            PreviewWarning(
                "kinematic_singularity",
                f"the path comes near a kinematic singularity at t = {p.t_pass[i]:.2f} s "
                f"(sigma_min/sigma_max of J = {p.inverse_condition[i]:.3g}, below "
                f"{NEAR_KINEMATIC}): joint speeds grow and the pseudoinverse amplifies the "
                "deflection",
            )
        )
    crossings = r.crossings()
    if len(crossings):
        out.append(
            PreviewWarning(
                "algorithmic_singularity",
                f"det J_vs changes sign {len(crossings)} time(s), first at t = "
                f"{crossings[0]:.2f} s: the exact vibration suppression (eq. 8) is singular "
                "there; the sign-consistent forms (pinv_sc) pass it",
            )
        )
    return out


def _tracking_warnings(p: Preview) -> list[PreviewWarning]:
    crit, out = p.experiment.validity, []
    e = p.position_error
    if e.max() > crit.tracking_error:
        i = int(np.flatnonzero(e > crit.tracking_error)[0])
        out.append(
            PreviewWarning(
                "tracking",
                f"even on a rigid base the tip is {1e3 * e.max():.1f} mm off the path "
                f"(more than {1e3 * crit.tracking_error:g} mm from t = {p.path.t[i]:.2f} s): "
                + (
                    "the resolver asks for more than the joints' speed limits (joint_speed)"
                    if np.any(_nan_to(p.speed_ratio[: i + 1], 0.0) > 1.0)
                    else "the path is out of the arm's reach"
                ),
            )
        )
    e_rot = p.orientation_error
    if e_rot is not None and e_rot.max() > crit.orientation_error:
        out.append(
            PreviewWarning(
                "tracking",
                f"even on a rigid base the orientation is {e_rot.max():.3g} rad off the path "
                f"(more than {crit.orientation_error:g} rad)",
            )
        )
    return out
