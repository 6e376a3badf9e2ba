r"""A recorded run: one row per control step, and how the run ended (its :class:`Status`).

:func:`trep_pin.run.simulate` fills a :class:`Trajectory`; the metrics, the
outputs, the figures, the recording and the sweeps read it.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from enum import Enum

import numpy as np

from .linalg import read_only_view
from .robot import Robot

__all__ = ["Status", "Trajectory"]


class Status(str, Enum):
    """How a run ended; a ``str`` (``Status.COMPLETED == "completed"``).

    * ``completed``: it ran to its duration;
    * ``diverged``: it stopped at a divergence threshold (or the resolver
      returned a non-finite command);
    * ``interrupted``: Ctrl-C or SIGTERM stopped it, or it has not ended;
    * ``failed``: an error stopped it (in a user's resolver, say).
    """

    COMPLETED = "completed"
    DIVERGED = "diverged"
    INTERRUPTED = "interrupted"
    FAILED = "failed"

    def __str__(self) -> str:
        return self.value


#: The arrays of a trajectory with one row per recorded step.
ROW_ARRAYS = (
    "t",
    "xi",
    "xi_rate",
    "q",
    "dq",
    "dq_cmd",
    "dq_res",
    "tau",
    "p",
    "pd",
    "det_JJt",
    "det_Jvs",
    "as_measure",
    "e",
    "xi_eq",
    "torque_saturated",
    "in_contact",
    "limited",
    "tau_peak",
    "dq_peak",
)


@dataclass
class Trajectory:
    r"""Recorded run: one row per control step (state at the start of the step).

    Array attributes have ``count`` rows once the run ended.

    Attributes:
        robot: The robot that ran.
        t: Time [s].
        xi: Base coordinates :math:`\xi` [m or rad], from the unloaded rest.
        xi_rate: Base velocity :math:`\dot\xi` [m/s or rad/s].
        q, dq: Arm joint positions [rad or m] and velocities.
        dq_cmd: The command sent to the servos, after the joint-limit guard.
        dq_res: The resolver's own command, before the guard (the same where
            the guard is off or did not act).
        tau: Servo torque applied over the step before [N m or N].
        p, pd: Actual (base deflected) and desired task coordinates:
            positions [m]; on orientation axes the components of
            :math:`\log_3 R` and :math:`\log_3 R_d` [rad].
        e: The true task error of :meth:`~trep_pin.task.Task.error` (no
            sensor noise).
        det_JJt, det_Jvs, as_measure: Those of
            :class:`~trep_pin.kinematics.Kinematics`.
        diagnostics: Named series of the resolver (and the guard's
            ``limit_scale``, its task scaling factor).
        xi_eq: The static equilibrium :math:`\Delta\xi` was measured from, per row.
        torque_saturated, in_contact: Per step and arm joint: the servo
            torque was at its effort limit / the joint touched its end stop
            during the step's control period.
        limited: Per step and arm joint: the guard changed the command.
        tau_peak: Per step and arm joint, for a servo that does not clip: the largest
            servo torque magnitude over the sub-steps of the step's control period (the
            next row's ``tau`` is the last one's); None for a servo that clips.
        dq_peak: Per step and arm joint, once a control period had more than one
            sub-step: the largest joint speed at its sub-steps' ends (0 for a period
            of one, whose end is the next row's ``dq``); None if none had.
        count: Rows recorded.
        status: How the run ended (:class:`Status`; ``interrupted`` until
            it ends), and ``reason`` in words; ``completed``, ``diverged``,
            ``interrupted`` and ``failed`` say whether it is that one.
        wall_time_s: Wall time of the simulation [s].
        stop_signal: The signal that interrupted the run (SIGINT for a Ctrl-C, or a
            ``KeyboardInterrupt`` raised without one), None if none did.
        dynamics: False for a kinematic rollout (``trep-pin preview``): the base
            held at its equilibrium, no deflection simulated, no wall time.
    """

    robot: Robot
    t: np.ndarray
    xi: np.ndarray
    xi_rate: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    dq_cmd: np.ndarray
    tau: np.ndarray
    p: np.ndarray
    pd: np.ndarray
    det_JJt: np.ndarray
    det_Jvs: np.ndarray
    as_measure: np.ndarray
    diagnostics: dict[str, np.ndarray]
    e: np.ndarray | None = None
    count: int = 0
    status: Status = Status.INTERRUPTED
    reason: str = ""
    wall_time_s: float = 0.0
    xi_eq: np.ndarray | None = None
    torque_saturated: np.ndarray | None = None
    in_contact: np.ndarray | None = None
    limited: np.ndarray | None = None
    dq_res: np.ndarray | None = None
    tau_peak: np.ndarray | None = None
    dq_peak: np.ndarray | None = None
    stop_signal: int | None = None
    dynamics: bool = True

    @classmethod
    def allocate(cls, robot: Robot, steps: int) -> Trajectory:
        """A trajectory of ``steps`` rows of nan (flags False), to be filled."""
        n, m, k = robot.n, robot.m, robot.k

        def z(*shape):
            return np.full((steps, *shape), np.nan)

        def flags():
            return np.zeros((steps, n), dtype=bool)

        return cls(
            robot,
            t=np.full(steps, np.nan),
            xi=z(k),
            xi_rate=z(k),
            q=z(n),
            dq=z(n),
            dq_cmd=z(n),
            tau=z(n),
            p=z(m),
            pd=z(m),
            det_JJt=np.full(steps, np.nan),
            det_Jvs=np.full(steps, np.nan),
            as_measure=np.full(steps, np.nan),
            diagnostics={},
            e=z(m),
            xi_eq=z(k),
            dq_res=z(n),
            torque_saturated=flags(),
            in_contact=flags(),
            limited=flags(),
        )

    def trim(self) -> Trajectory:
        """Drop the rows that were never reached."""
        c = self.count
        if self.dq_res is None:  # a trajectory built without it: the command sent
            self.dq_res = self.dq_cmd
        for name in ROW_ARRAYS:
            value = getattr(self, name)
            if value is not None:  # the optional series of a hand-built trajectory
                setattr(self, name, value[:c])
        self.diagnostics = {k: v[:c] for k, v in self.diagnostics.items()}
        return self

    def read_only(self) -> Trajectory:
        """A copy that shares the rows, as read-only views: what a metric of one's own is
        given (one that wrote into the rows falsified the run's files and figures)."""
        out = copy.copy(self)
        for name in ROW_ARRAYS:
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                setattr(out, name, read_only_view(value))
        out.diagnostics = {k: read_only_view(v) for k, v in self.diagnostics.items()}
        return out

    def end(self, status: Status, reason: str = "") -> None:
        """Say how the run ended."""
        self.status, self.reason = Status(status), reason

    @property
    def completed(self) -> bool:
        """Whether the run ran to its duration."""
        return self.status is Status.COMPLETED

    @property
    def diverged(self) -> bool:
        """Whether the run stopped at a divergence threshold."""
        return self.status is Status.DIVERGED

    @property
    def interrupted(self) -> bool:
        """Whether Ctrl-C or SIGTERM stopped the run (or it has not ended)."""
        return self.status is Status.INTERRUPTED

    @property
    def failed(self) -> bool:
        """Whether an error stopped the run."""
        return self.status is Status.FAILED

    @property
    def dxi(self) -> np.ndarray:
        r"""Base deflection :math:`\Delta\xi = \xi - \xi_{eq}` of each row [m or rad]."""
        return self.xi if self.xi_eq is None else self.xi - self.xi_eq

    @property
    def e_track(self) -> np.ndarray:
        """Position tracking error norm :math:`\\|p_d - p\\|` over the position axes [m]."""
        task = self.robot.task
        if not task.orientation_axes:
            return np.linalg.norm(self.pd - self.p, axis=1)
        return np.linalg.norm(self.e[:, task.position_index], axis=1)

    @property
    def e_rot(self) -> np.ndarray:
        """Orientation error norm over the orientation axes [rad] (0 without them)."""
        return np.linalg.norm(self.e[:, self.robot.task.orientation_index], axis=1)
