r"""Forward dynamics of the whole system with Pinocchio's ABA.

The compliant base joints are free under their spring and damper, about
the *unloaded* rest :math:`\xi = 0`,

.. math:: \tau_b = -K_b\xi - D_b\dot\xi,

and gravity (``model.gravity``) acts on the whole system through ABA, so a
loaded base settles at its static equilibrium :math:`\xi_{eq}(q)`
(:mod:`trep_pin.equilibrium`); the controller measures its deflection from
there, the simulated spring does not use it.  The arm joints are in
velocity-control mode, each with a PI velocity servo, software position
limits, anti-windup and gravity feed-forward (:class:`~trep_pin.servo.Servo`,
see :mod:`trep_pin.servo`), and with mechanical end stops at their URDF
position limits (:class:`~trep_pin.servo.EndStops`).  Gravity feed-forward,
as servo drives apply it, is the arm rows of ``pin.computeGeneralizedGravity``
at the measured state, updated every control period like :math:`M_{ii}`; it
is skipped where gravity does no work on the arm joints
(:func:`~trep_pin.equilibrium.gravity_load`: on TREP-R the joints turn about
the vertical).  The reaction of the arm's torques on the base is what
excites, and suppresses, vibration.

Integration: the control period is split into ``substeps`` sub-steps of
length :math:`h`, each integrated by ``integrator`` (``verlet``, the default,
``implicit_servo``, ``semi_implicit_euler`` or ``rk4``; the schemes, their
order and stability are in :mod:`trep_pin.integrators`); a period near an end
stop, or in which a servo torque is held at its effort limit, takes finer
sub-steps (:mod:`trep_pin.step_sizes`).  The tests check the integrators
against energy balances, each other and MuJoCo.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .contacts import StopContacts
from .equilibrium import gravity_load
from .exceptions import SimulationError
from .integrators import ExplicitSteps, ImplicitSteps
from .kinematics import mass_matrix
from .linalg import fast_index
from .robot import Robot
from .servo import EndStops, Servo
from .step_rule import AUTO_BASE, AUTO_STIFFNESS
from .step_sizes import EXPLICIT_LIMIT, StepSizes

__all__ = ["AUTO_STIFFNESS", "INTEGRATORS", "EndStops", "Servo", "Simulator"]

INTEGRATORS = ("verlet", "implicit_servo", "semi_implicit_euler", "rk4")
#: Where the implicit steps take the PD terms: the fraction of the sub-step (midpoint, end).
_ALPHA = {"verlet": 0.5, "implicit_servo": 1.0}


def _check_arguments(control_period, substeps, integrator) -> None:
    if not (control_period > 0.0 and math.isfinite(control_period)):
        raise SimulationError(f"control_period: expected a finite time > 0 s, got {control_period}")
    if substeps != "auto" and (
        isinstance(substeps, (bool, str)) or int(substeps) != substeps or substeps < 1
    ):
        raise SimulationError(f"substeps: expected a positive integer or 'auto', got {substeps!r}")
    if integrator not in INTEGRATORS:
        raise SimulationError(
            f"integrator: expected one of {list(INTEGRATORS)}, got {integrator!r}"
        )


class Simulator(ImplicitSteps, ExplicitSteps, StopContacts, StepSizes):
    """Integrates the robot's dynamics over control periods.

    Args:
        robot: The robot (its base stiffness and damping are used).
        control_period: Control period [s] (1 ms in the paper).
        substeps: Physics steps per control period, or ``"auto"`` (default):
            chosen at :meth:`reset` from the servo's and the base's stiffest
            modes against the arm's inertia at the start (:mod:`trep_pin.step_rule`:
            1 on TREP-R, the UR5, the Panda and the 4R, 2 on the xArm7).
        integrator: ``"verlet"`` (default), ``"implicit_servo"``,
            ``"semi_implicit_euler"`` or ``"rk4"`` (see the module docstring).
        servo: Joint velocity servo; ``None`` leaves the arm joints
            unactuated (zero torque), for free-motion checks.
        track_energy: Accumulate the servo and end-stop work and the damper
            dissipation (:attr:`work_servo`, :attr:`work_stops`,
            :attr:`dissipated`) for energy balances.
        end_stops: The arm joints' mechanical end stops; ``None``: none.

    After each :meth:`step`, :attr:`tau_arm` is the servo torque of the last
    sub-step, :attr:`tau_stop` the end stops' torque, and
    :attr:`saturated` / :attr:`in_contact` say per arm joint whether its
    servo torque was at the effort limit / it touched an end stop in any
    sub-step of the control period; for a servo that does not clip
    (``saturate_torque=False``), :attr:`tau_peak` is each arm joint's largest
    servo torque magnitude over the period's sub-steps (None otherwise), and in a
    period of more than one sub-step :attr:`dq_peak` each arm joint's largest speed
    at their ends (None in a period of one: its end is the next row's own).
    """

    def __init__(
        self,
        robot: Robot,
        control_period: float = 1e-3,
        substeps: int | str = "auto",
        integrator: str = "verlet",
        servo: Servo | None = Servo(),  # noqa: B008 - frozen dataclass, immutable
        track_energy: bool = False,
        end_stops: EndStops | None = EndStops(),  # noqa: B008 - frozen dataclass, immutable
    ):
        _check_arguments(control_period, substeps, integrator)
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.control_period = float(control_period)
        self.auto_substeps = substeps == "auto"
        self.substeps = 1 if self.auto_substeps else int(substeps)  # auto: set at reset
        self.h = self.control_period / self.substeps
        self.integrator = integrator
        self.servo = servo
        self.end_stops = end_stops
        self.track_energy = track_energy
        # every joint is 1-DoF: q and v indices agree
        self._bv, self._av = fast_index(robot.base_v), fast_index(robot.arm_v)
        self._init_base()
        self._init_servo()
        self._init_stops()
        self._init_state()

    def _init_base(self) -> None:
        """The base: its spring and damper about the unloaded rest, diagonal and the rest."""
        r, nv = self.robot, self.model.nv
        self._K_off = r.K_b - np.diag(np.diag(r.K_b))
        self._D_off = r.D_b - np.diag(np.diag(r.D_b))
        self._coupled = bool(np.any(self._K_off) or np.any(self._D_off))
        self._kb = np.zeros(nv)
        self._kb[self._bv] = np.diag(r.K_b)
        self._db = np.zeros(nv)
        self._db[self._bv] = np.diag(r.D_b)
        self._base_armature = (None, None)  # (h, the base's implicit armature at h)

    def _init_servo(self) -> None:
        """The servo: velocity limits, gains (arm joints, set per control period from
        :math:`M_{ii}`, zero on the base), effort limits, gravity feed-forward."""
        r, nv, servo = self.robot, self.model.nv, self.servo
        self._vmax = np.where(r.dq_max > 0, r.dq_max, np.inf)
        self._ks = np.zeros(nv)
        self._ds = np.zeros(nv)
        self._tmax = np.full(nv, np.inf)
        if servo is not None and servo.saturate_torque:
            self._tmax[self._av] = np.where(r.tau_max > 0, r.tau_max, np.inf)
        self._saturates = bool(np.isfinite(self._tmax).any())
        # a servo that does not clip, on joints that have an effort limit: the largest
        # torque of each period's sub-steps is kept (a torque past the limit between two
        # rows would go unseen: the rows hold a period's last sub-step)
        self._peaks = (
            servo is not None and not servo.saturate_torque and bool((r.tau_max > 0).any())
        )
        self._kp = self._kb.copy()  # every coordinate's gains: the arm's set per period
        self._kd = self._db.copy()
        self._M_ii = np.zeros(r.n)
        self._servo_armature = np.zeros(nv)
        self._pd_armature = self.model.armature.copy()
        self._held_armature = self.model.armature.copy()  # without the servo's
        # the model of the implicit steps: the same, its armature set per (sub-)step
        self._implicit_model = pin.Model(self.model)
        self._implicit_data = self._implicit_model.createData()
        self._armature = self.model.armature.copy()
        self.gravity = gravity_load(r)
        self._feed_forward = servo is not None and self.gravity.arm
        self.tau_ff = np.zeros(nv)

    def _init_state(self) -> None:
        """Zero state (:meth:`reset` sets it)."""
        r, nv = self.robot, self.model.nv
        self.x = np.zeros(self.model.nq)
        self.v = np.zeros(nv)
        self.x_ref = np.zeros(nv)
        self.v_ref = np.zeros(nv)
        self.t = 0.0
        self.steps = 0  # control periods done
        self._held_substeps = 0  # a period with a torque held at its limit: set at reset
        self.tau_arm = np.zeros(r.n)
        self.tau_stop = np.zeros(r.n)
        self.saturated = np.zeros(r.n, dtype=bool)
        self.in_contact = np.zeros(r.n, dtype=bool)
        self.tau_peak = None  # a servo that does not clip: the period's largest |torque|
        self.dq_peak = None  # a period of sub-steps: its largest |dq| at their ends
        self.work_servo = 0.0  # work done by the servo torques on the arm [J]
        self.work_stops = 0.0  # work done by the end stops [J] (<= 0: they dissipate)
        self.dissipated = 0.0  # energy taken by the base damper [J]

    def __repr__(self):
        return (
            f"Simulator(control_period={self.control_period}, substeps="
            f"{self.substeps if not self.auto_substeps else repr('auto')}, "
            f"integrator={self.integrator!r}, servo={self.servo!r}, end_stops={self.end_stops!r})"
        )

    # ------------------------------------------------------------------ state
    def reset(self, xi, q, xi_rate=None, dq=None) -> None:
        """Set the state (base coordinates and velocity, arm positions and velocities; the
        velocities zero by default); the servo's position reference starts at ``q``."""
        r = self.robot
        q = r.check_arm(q)
        xi = np.asarray(xi, dtype=float).reshape(r.k)
        self.x = r.full_q(xi, q)
        self.v = r.full_v(
            np.zeros(r.k) if xi_rate is None else np.asarray(xi_rate, float).reshape(r.k),
            np.zeros(r.n) if dq is None else r.check_arm(dq, "dq"),
        )
        self.x_ref = self.x.copy()
        self.x_ref[self._bv] = 0.0  # the base spring's unloaded rest
        self.tau_ff[:] = 0.0
        self.v_ref = np.zeros(self.model.nv)
        self.t = 0.0
        self.steps = 0
        self.work_servo = self.work_stops = self.dissipated = 0.0
        self.tau_arm = np.zeros(r.n)
        self.tau_stop = np.zeros(r.n)
        self.saturated = np.zeros(r.n, dtype=bool)
        self.in_contact = np.zeros(r.n, dtype=bool)
        # the implicit step's model copy follows the model's gravity and armature
        self._implicit_model.gravity = self.model.gravity
        self._armature = self.model.armature.copy()
        self._set_gains(mass_matrix(self.model, self.data, self.x).diagonal()[self._av])
        if self.auto_substeps:
            self.substeps = self._auto_substeps()
            self.h = self.control_period / self.substeps
        elif self.control_period * self.base_modes()[0] > AUTO_BASE * self.substeps:
            self._warn_coarse_for_base()
        if self.servo is not None and self.integrator in EXPLICIT_LIMIT:
            self._warn_if_unstable()
        self._held_substeps = self._held_count()

    @property
    def xi(self) -> np.ndarray:
        """Base coordinates [m or rad]."""
        return self.x[self._bv]

    @property
    def q(self) -> np.ndarray:
        """Arm joint positions [rad or m]."""
        return self.x[self._av]

    @property
    def xi_rate(self) -> np.ndarray:
        """Base velocities :math:`\\dot\\xi` [m/s or rad/s]."""
        return self.v[self._bv]

    @property
    def dq(self) -> np.ndarray:
        """Arm joint velocities."""
        return self.v[self._av]

    @property
    def q_c(self) -> np.ndarray:
        """Servo position reference: the integral of the saturated command."""
        return self.x_ref[self._av]

    def energy(self) -> float:
        """Kinetic + gravity + base spring energy [J] (the end stops' spring is not included:
        their work, :attr:`work_stops`, is accounted as that of an external force)."""
        m, d = self.model, self.data
        T = pin.computeKineticEnergy(m, d, self.x, self.v)
        U = pin.computePotentialEnergy(m, d, self.x)
        e = self.xi
        return float(T + U + 0.5 * e @ self.robot.K_b @ e)

    # --------------------------------------------------------------- stepping
    def step(self, dq_cmd: np.ndarray, M_ii: np.ndarray | None = None) -> None:
        """Advance one control period with the command ``dq_cmd`` held constant.

        Args:
            dq_cmd: Joint velocity command [rad/s or m/s], shape (n,).
            M_ii: The arm joints' diagonal inertia :math:`M_{ii}` at the
                current state, when the caller has it (the diagonal of
                ``Kinematics.H_m`` at ``(xi, q)``); computed here otherwise.
        """
        av = self._av
        if M_ii is None:
            M_ii = mass_matrix(self.model, self.data, self.x).diagonal()[av]
        self._set_gains(M_ii)
        if self.servo is not None:
            sat = np.minimum(np.maximum(dq_cmd, -self._vmax), self._vmax)
            q_c, T = self.x_ref[av], self.control_period
            if np.count_nonzero(np.abs(q_c + T * sat - self._mid_arm) > self._half_arm):
                sat = Servo.reference_rate(sat, q_c, self._lower_arm, self._upper_arm, T)
            self.v_ref[av] = sat  # q_c stays within the limits at the end of the period
            if self._feed_forward:
                g = pin.computeGeneralizedGravity(self.model, self.data, self.x)
                self.tau_ff[av] = g[av]
        count = self._contact_substeps() if self._near_stop() else self.substeps
        start = (self.x, self.v, self.x_ref, self.work_servo, self.work_stops, self.dissipated)
        self._period(count)
        if count < self._held_substeps and self.saturated.any():
            # a torque held at its effort limit: the period again at the finer step (step_rule)
            self.x, self.v, self.x_ref, self.work_servo, self.work_stops, self.dissipated = start
            self._period(self._held_substeps)
        self.steps += 1
        self.t = self.steps * self.control_period

    def _period(self, count: int) -> None:
        """The control period's ``count`` sub-steps, from the state at its start (the state is
        rebound, never written in place: :meth:`step` may run a period again)."""
        av = self._av
        self.saturated = np.zeros(self.robot.n, dtype=bool)
        self.in_contact = np.zeros(self.robot.n, dtype=bool)
        peak = np.zeros(self.robot.n) if self._peaks else None
        speed = np.zeros(self.robot.n) if count > 1 else None  # rows hold only the last
        h = self.control_period / count
        done = 0
        if self.integrator in _ALPHA:
            self._prepare_pd(h, _ALPHA[self.integrator])
            if self.integrator == "verlet" and not self.track_energy and peak is None:
                done, servo, sat = self._verlet_free(count, h, speed)
                stop = self._no_stop
                sat = self._no_joint if sat is None else sat
        for _ in range(done, count):
            if self.integrator in _ALPHA:
                servo, stop, sat, contact = self._implicit_substep(h, _ALPHA[self.integrator])
            elif self.integrator == "rk4":
                servo, stop, sat, contact = self._rk4(h)
            else:
                servo, stop, sat, contact = self._euler(h)
            self.saturated |= sat[av]
            self.in_contact |= contact[av]
            if peak is not None:
                np.maximum(peak, np.abs(servo[av]), out=peak)
            if speed is not None:
                np.maximum(speed, np.abs(self.v[av]), out=speed)
        self.tau_peak = peak
        self.dq_peak = speed
        if self.servo is not None:
            # the servo's reference stays within the limits (the rate above) and, where the
            # torque saturated in the last sub-step, within reach of the joint (anti-windup)
            self.x_ref[av] = Servo.unwind(
                self.x_ref[av], self.x[av], sat[av], self._ks[av], self._tmax[av]
            )
        self.tau_arm = servo[av]
        self.tau_stop = stop[av]

    def _set_gains(self, M_ii: np.ndarray) -> None:
        """Servo gains from the arm joints' diagonal inertia :math:`M_{ii}` (the end stops'
        when a joint is at a stop: :meth:`_stop_gains`).  ``_ks``, ``_ds``: the servo's,
        zero on the base; ``_kp``, ``_kd``: every coordinate's, the base spring's and
        damper's (diagonal) on the base."""
        av = self._av
        self._M_ii = M_ii
        if self.servo is not None:
            c_p, c_d = self.servo.gain_factors()
            ks, ds = c_p * M_ii, c_d * M_ii
            self._ks[av] = ks
            self._ds[av] = ds
            self._kp[av] = ks
            self._kd[av] = ds

    def _base_torque(self, x, v) -> np.ndarray:
        """The base spring and damper about the unloaded rest, zero on the arm."""
        tau = -self._kb * x - self._db * v
        if self._coupled:
            bv = self._bv
            tau[bv] -= self._K_off @ x[bv] + self._D_off @ v[bv]
        return tau

    def _account(self, h, stages):
        """Energy bookkeeping over one sub-step from weighted (servo, stop, velocity) samples.

        Euler and the implicit steps use the midpoint velocity, RK4 its four
        stages with weights 1/6, 1/3, 1/3, 1/6.
        """
        av, bv, D = self._av, self._bv, self.robot.D_b
        for servo, stop, v, w in stages:
            self.work_servo += w * h * float(servo[av] @ v[av])
            self.work_stops += w * h * float(stop[av] @ v[av])
            self.dissipated += w * h * float(v[bv] @ D @ v[bv])
