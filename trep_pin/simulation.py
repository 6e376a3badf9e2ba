r"""Forward dynamics of the whole system with Pinocchio's ABA.

The compliant base joints are free under their spring and damper,

.. math:: \tau_b = -K_b(\xi - \xi_{eq}) - D_b\dot\xi,

and the arm joints are in **velocity-control mode**: each joint has a PI
velocity servo (equivalently a PD loop on the integral of the command),

.. math:: \tau_i = M_{ii}\,\big(\omega_s^2 (q_{c,i} - q_i)
          + 2\zeta_s\omega_s(\dot q_{c,i} - \dot q_i)\big),
          \qquad \dot q_{c,i} = \mathrm{sat}(\dot q_{cmd,i}),

where :math:`\dot q_{cmd}` is the resolver's command, saturated at the URDF
velocity limit, :math:`q_c` its integral (started at the measured ``q``),
:math:`M_{ii}` the joint's diagonal inertia (updated every control period)
and :math:`\omega_s` the servo bandwidth.  The torque is saturated at the
URDF effort limit where one is given.  The reaction of these torques on the
base is what excites, and suppresses, vibration.

Integration: the control period is split into ``substeps`` physics steps of
``semi_implicit_euler`` (symplectic Euler: velocity first, then position;
bounded energy error) or classical ``rk4``.  Defaults: 2 sub-steps of
0.5 ms, :math:`\omega_s = 150` rad/s, :math:`\zeta_s = 1`; the tests check
both integrators against an energy balance and against each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .exceptions import SimulationError
from .robot import Robot

INTEGRATORS = ("semi_implicit_euler", "rk4")


@dataclass(frozen=True)
class Servo:
    """Joint velocity servo of the arm.

    Attributes:
        bandwidth: :math:`\\omega_s` [rad/s].
        damping_ratio: :math:`\\zeta_s` [-].
        saturate_torque: Clip torques at the URDF effort limits (when > 0).
    """

    bandwidth: float = 150.0
    damping_ratio: float = 1.0
    saturate_torque: bool = True

    def __post_init__(self):
        if not self.bandwidth > 0.0:
            raise SimulationError(f"servo bandwidth: expected > 0 rad/s, got {self.bandwidth}")
        if not self.damping_ratio > 0.0:
            raise SimulationError(f"servo damping_ratio: expected > 0, got {self.damping_ratio}")


class Simulator:
    """Integrates the robot's dynamics over control periods.

    Args:
        robot: The robot (its base stiffness and damping are used).
        control_period: Control period [s] (1 ms in the paper).
        substeps: Physics steps per control period.
        integrator: ``"semi_implicit_euler"`` or ``"rk4"``.
        servo: Joint velocity servo; ``None`` leaves the arm joints
            unactuated (zero torque), for free-motion checks.
    """

    def __init__(
        self,
        robot: Robot,
        control_period: float = 1e-3,
        substeps: int = 2,
        integrator: str = "semi_implicit_euler",
        servo: Servo | None = Servo(),  # noqa: B008 - frozen dataclass, immutable
    ):
        if not control_period > 0.0:
            raise SimulationError(f"control_period: expected > 0 s, got {control_period}")
        if int(substeps) != substeps or substeps < 1:
            raise SimulationError(f"substeps: expected a positive integer, got {substeps}")
        if integrator not in INTEGRATORS:
            raise SimulationError(f"integrator: expected one of {list(INTEGRATORS)}, got {integrator!r}")
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.control_period = float(control_period)
        self.substeps = int(substeps)
        self.h = self.control_period / self.substeps
        self.integrator = integrator
        self.servo = servo
        r = robot
        self._bq, self._bv, self._aq, self._av = r.base_q, r.base_v, r.arm_q, r.arm_v
        self._vmax = np.where(r.dq_max > 0, r.dq_max, np.inf)
        self._tmax = np.where(r.tau_max > 0, r.tau_max, np.inf)
        self._K, self._D, self._xi_eq = r.K_b, r.D_b, r.xi_eq
        self.x = np.zeros(self.model.nq)
        self.v = np.zeros(self.model.nv)
        self.q_c = np.zeros(r.n)
        self.t = 0.0
        self.tau_arm = np.zeros(r.n)
        self.work_servo = 0.0  # work done by the arm torques [J]
        self.dissipated = 0.0  # energy taken by the base damper [J]

    def __repr__(self):
        return (
            f"Simulator(control_period={self.control_period}, substeps={self.substeps}, "
            f"integrator={self.integrator!r}, servo={self.servo!r})"
        )

    # ------------------------------------------------------------------ state
    def reset(self, xi, q, dxi=None, dq=None) -> None:
        """Set the state; the servo's position reference starts at ``q``."""
        r = self.robot
        q = r.check_arm(q)
        xi = np.asarray(xi, dtype=float).reshape(r.k)
        self.x = r.full_q(xi, q)
        self.v = r.full_v(
            np.zeros(r.k) if dxi is None else np.asarray(dxi, float).reshape(r.k),
            np.zeros(r.n) if dq is None else r.check_arm(dq, "dq"),
        )
        self.q_c = q.copy()
        self.t = 0.0
        self.work_servo = 0.0
        self.dissipated = 0.0

    @property
    def xi(self) -> np.ndarray:
        return self.x[self._bq]

    @property
    def q(self) -> np.ndarray:
        return self.x[self._aq]

    @property
    def dxi(self) -> np.ndarray:
        return self.v[self._bv]

    @property
    def dq(self) -> np.ndarray:
        return self.v[self._av]

    def energy(self) -> float:
        """Kinetic + gravity + base spring energy [J]."""
        m, d = self.model, self.data
        T = pin.computeKineticEnergy(m, d, self.x, self.v)
        U = pin.computePotentialEnergy(m, d, self.x)
        e = self.x[self._bq] - self._xi_eq
        return float(T + U + 0.5 * e @ self._K @ e)

    # --------------------------------------------------------------- dynamics
    def _torque(self, x, v, q_c, dq_c, gains):
        tau = np.zeros(self.model.nv)
        e = x[self._bq] - self._xi_eq
        tau[self._bv] = -self._K @ e - self._D @ v[self._bv]
        if gains is not None:
            kp, kd = gains
            t_arm = kp * (q_c - x[self._aq]) + kd * (dq_c - v[self._av])
            if self.servo.saturate_torque:
                t_arm = np.clip(t_arm, -self._tmax, self._tmax)
            tau[self._av] = t_arm
        return tau

    def _accel(self, x, v, tau):
        return pin.aba(self.model, self.data, x, v, tau)

    def step(self, dq_cmd: np.ndarray) -> None:
        """Advance one control period with the command ``dq_cmd`` held constant."""
        dq_c = np.clip(dq_cmd, -self._vmax, self._vmax)
        gains = None
        if self.servo is not None:
            M = pin.crba(self.model, self.data, self.x)
            Mii = np.diag(M)[self._av]
            w, z = self.servo.bandwidth, self.servo.damping_ratio
            gains = (w * w * Mii, 2.0 * z * w * Mii)
        h = self.h
        av, bv = self._av, self._bv
        for _ in range(self.substeps):
            if self.integrator == "semi_implicit_euler":
                tau = self._torque(self.x, self.v, self.q_c, dq_c, gains)
                self.v = self.v + h * self._accel(self.x, self.v, tau)
                self.x = self.x + h * self.v
                self.q_c = self.q_c + h * dq_c
                v_end = self.v
            else:
                tau, v_end = self._rk4(dq_c, gains, h)
            # energy bookkeeping (rectangle rule with the end-of-step velocity)
            self.work_servo += h * float(tau[av] @ v_end[av])
            vb = v_end[bv]
            self.dissipated += h * float(vb @ self._D @ vb)
        self.tau_arm = tau[av]
        self.t += self.control_period

    def _rk4(self, dq_c, gains, h):
        x0, v0, c0 = self.x, self.v, self.q_c

        def f(x, v, c):
            tau = self._torque(x, v, c, dq_c, gains)
            return v, self._accel(x, v, tau), tau

        k1x, k1v, tau = f(x0, v0, c0)
        k2x, k2v, _ = f(x0 + 0.5 * h * k1x, v0 + 0.5 * h * k1v, c0 + 0.5 * h * dq_c)
        k3x, k3v, _ = f(x0 + 0.5 * h * k2x, v0 + 0.5 * h * k2v, c0 + 0.5 * h * dq_c)
        k4x, k4v, _ = f(x0 + h * k3x, v0 + h * k3v, c0 + h * dq_c)
        self.x = x0 + h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
        self.v = v0 + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        self.q_c = c0 + h * dq_c
        return tau, self.v
