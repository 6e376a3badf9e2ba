r"""Forward dynamics of the whole system with Pinocchio's ABA.

The compliant base joints are free under their spring and damper, about
the *unloaded* rest :math:`\xi = 0`,

.. math:: \tau_b = -K_b\xi - D_b\dot\xi,

and gravity (``model.gravity``) acts on the whole system through ABA, so a
loaded base settles at its static equilibrium :math:`\xi_{eq}(q)`
(:mod:`trep_pin.equilibrium`); the controller measures its deflection from
there (``Robot.xi_eq``), the simulated spring does not use it.

and the arm joints are in **velocity-control mode**: each joint has a PI
velocity servo (equivalently a PD loop on the integral of the command),

.. math:: \tau_i = M_{ii}\,\big(\omega_s^2 (q_{c,i} - q_i)
          + 2\zeta_s\omega_s(\dot q_{c,i} - \dot q_i)\big) + g_i(x),
          \qquad \dot q_{c,i} = \mathrm{sat}(\dot q_{cmd,i}),

where :math:`\dot q_{cmd}` is the resolver's command, saturated at the URDF
velocity limit, :math:`q_c` its integral (started at the measured ``q``),
:math:`M_{ii}` the joint's diagonal inertia (updated every control period)
and :math:`\omega_s` the servo bandwidth.  :math:`g_i(x)` is **gravity
feed-forward**, as servo drives apply it: the arm rows of
``pin.computeGeneralizedGravity`` at the measured state (base deflection
included), updated every control period like :math:`M_{ii}`.  Without it a
PD servo would sag by :math:`g_i/(\omega_s^2 M_{ii})` under gravity; with it
the arm holds its position.  It is skipped where gravity does no work on the
arm joints (:func:`~trep_pin.equilibrium.gravity_load`, checked once: on
TREP-R the joints turn about the vertical).  The torque is saturated at the
URDF effort limit where one is given.  The reaction of these torques on the
base is what excites, and suppresses, vibration.

Integration: the control period is split into ``substeps`` physics steps of
``semi_implicit_euler`` (symplectic Euler: velocity first, then position;
bounded energy error) or classical ``rk4``.  Defaults: 4 sub-steps of
0.25 ms, :math:`\omega_s = 150` rad/s, :math:`\zeta_s = 1`.  The stiff servo
sets the step: with 1 or 2 sub-steps the servo loop chatters near the
kinematic singularity of TREP-R's circle; with 4 the base deflection stays
within a few micrometres of RK4 with 20 sub-steps.  The tests check both
integrators against an energy balance and against each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .equilibrium import gravity_load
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
        track_energy: Accumulate the servo work and the damper dissipation
            (:attr:`work_servo`, :attr:`dissipated`) for energy balances.
    """

    def __init__(
        self,
        robot: Robot,
        control_period: float = 1e-3,
        substeps: int = 4,
        integrator: str = "semi_implicit_euler",
        servo: Servo | None = Servo(),  # noqa: B008 - frozen dataclass, immutable
        track_energy: bool = False,
    ):
        if not control_period > 0.0:
            raise SimulationError(f"control_period: expected > 0 s, got {control_period}")
        if int(substeps) != substeps or substeps < 1:
            raise SimulationError(f"substeps: expected a positive integer, got {substeps}")
        if integrator not in INTEGRATORS:
            raise SimulationError(
                f"integrator: expected one of {list(INTEGRATORS)}, got {integrator!r}"
            )
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.control_period = float(control_period)
        self.substeps = int(substeps)
        self.h = self.control_period / self.substeps
        self.integrator = integrator
        self.servo = servo
        r = robot
        self.track_energy = track_energy
        self._bv, self._av = r._bv, r._av  # every joint is 1-DoF: q and v indices agree
        nv = self.model.nv
        self._vmax = np.where(r.dq_max > 0, r.dq_max, np.inf)
        # per-coordinate gains of one torque law for all joints:
        #   tau = kp * (x_ref - x) + kd * (v_ref - v) + tau_ff - K_off xi - D_off dxi
        # base: kp, kd = diag(K_b), diag(D_b), x_ref = 0 (unloaded rest), v_ref = 0, tau_ff = 0
        # arm:  kp, kd = servo gains, x_ref = q_c, v_ref = saturated command,
        #       tau_ff = gravity feed-forward (zero where gravity does no work on the arm)
        self._kp = np.zeros(nv)
        self._kd = np.zeros(nv)
        self._kp[self._bv] = np.diag(r.K_b)
        self._kd[self._bv] = np.diag(r.D_b)
        self._K_off = r.K_b - np.diag(np.diag(r.K_b))
        self._D_off = r.D_b - np.diag(np.diag(r.D_b))
        self._coupled = bool(np.any(self._K_off) or np.any(self._D_off))
        self._tmax = np.full(nv, np.inf)
        if servo is not None and servo.saturate_torque:
            self._tmax[self._av] = np.where(r.tau_max > 0, r.tau_max, np.inf)
        self.gravity = gravity_load(robot)
        self._feed_forward = servo is not None and self.gravity.arm
        self.tau_ff = np.zeros(nv)
        self.x = np.zeros(self.model.nq)
        self.v = np.zeros(nv)
        self.x_ref = np.zeros(nv)
        self.v_ref = np.zeros(nv)
        self.t = 0.0
        self.steps = 0  # control periods done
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
        self.x_ref = self.x.copy()
        self.x_ref[self._bv] = 0.0  # the base spring's unloaded rest
        self.tau_ff[:] = 0.0
        self.v_ref = np.zeros(self.model.nv)
        self.t = 0.0
        self.steps = 0
        self.work_servo = 0.0
        self.dissipated = 0.0

    @property
    def xi(self) -> np.ndarray:
        """Base coordinates [m or rad]."""
        return self.x[self._bv]

    @property
    def q(self) -> np.ndarray:
        """Arm joint positions [rad or m]."""
        return self.x[self._av]

    @property
    def dxi(self) -> np.ndarray:
        """Base velocities."""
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
        """Kinetic + gravity + base spring energy [J]."""
        m, d = self.model, self.data
        T = pin.computeKineticEnergy(m, d, self.x, self.v)
        U = pin.computePotentialEnergy(m, d, self.x)
        e = self.xi
        return float(T + U + 0.5 * e @ self.robot.K_b @ e)

    # --------------------------------------------------------------- dynamics
    def _torque(self, x, v, x_ref):
        tau = self._kp * (x_ref - x) + self._kd * (self.v_ref - v) + self.tau_ff
        if self._coupled:
            bv = self._bv
            tau[bv] -= self._K_off @ x[bv] + self._D_off @ v[bv]
        return np.minimum(np.maximum(tau, -self._tmax), self._tmax)

    def step(self, dq_cmd: np.ndarray) -> None:
        """Advance one control period with the command ``dq_cmd`` held constant."""
        av = self._av
        if self.servo is not None:
            self.v_ref[av] = np.minimum(np.maximum(dq_cmd, -self._vmax), self._vmax)
            Mii = pin.crba(self.model, self.data, self.x).diagonal()[av]
            w, z = self.servo.bandwidth, self.servo.damping_ratio
            self._kp[av] = w * w * Mii
            self._kd[av] = 2.0 * z * w * Mii
            if self._feed_forward:
                g = pin.computeGeneralizedGravity(self.model, self.data, self.x)
                self.tau_ff[av] = g[av]
        h = self.h
        if self.integrator == "rk4":
            for _ in range(self.substeps):
                tau = self._rk4(h)
        else:  # semi-implicit Euler, inlined: this loop is the hot path of a run
            model, data, aba = self.model, self.data, pin.aba
            kp, kd, v_ref, tmax = self._kp, self._kd, self.v_ref, self._tmax
            dx_ref = h * v_ref
            x, v, x_ref = self.x, self.v, self.x_ref
            for _ in range(self.substeps):
                if self._coupled or self._feed_forward:
                    tau = self._torque(x, v, x_ref)
                else:
                    tau = np.minimum(np.maximum(kp * (x_ref - x) + kd * (v_ref - v), -tmax), tmax)
                v_old = v
                v = v + h * aba(model, data, x, v, tau)
                x = x + h * v
                x_ref = x_ref + dx_ref
                if self.track_energy:
                    self._account(h, ((tau, 0.5 * (v_old + v), 1.0),))
            self.x, self.v, self.x_ref = x, v, x_ref
        self.tau_arm = tau[av]
        self.steps += 1
        self.t = self.steps * self.control_period

    def _account(self, h, stages):
        """Energy bookkeeping over one sub-step from weighted (torque, velocity) samples.

        Euler uses the midpoint velocity, RK4 its four stages with weights
        1/6, 1/3, 1/3, 1/6.
        """
        av, bv, D = self._av, self._bv, self.robot.D_b
        for tau, v, w in stages:
            self.work_servo += w * h * float(tau[av] @ v[av])
            self.dissipated += w * h * float(v[bv] @ D @ v[bv])

    def _rk4(self, h):
        x0, v0, r0 = self.x, self.v, self.x_ref

        def f(x, v, r):
            tau = self._torque(x, v, r)
            return v, pin.aba(self.model, self.data, x, v, tau).copy(), tau

        k1x, k1v, tau = f(x0, v0, r0)
        k2x, k2v, t2 = f(x0 + 0.5 * h * k1x, v0 + 0.5 * h * k1v, r0 + 0.5 * h * self.v_ref)
        k3x, k3v, t3 = f(x0 + 0.5 * h * k2x, v0 + 0.5 * h * k2v, r0 + 0.5 * h * self.v_ref)
        k4x, k4v, t4 = f(x0 + h * k3x, v0 + h * k3v, r0 + h * self.v_ref)
        if self.track_energy:  # the stage velocities are k1x..k4x
            w = (1 / 6, 1 / 3, 1 / 3, 1 / 6)
            self._account(h, zip((tau, t2, t3, t4), (k1x, k2x, k3x, k4x), w))
        self.x = x0 + h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
        self.v = v0 + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        self.x_ref = r0 + h * self.v_ref
        return tau
