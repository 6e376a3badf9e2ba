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

* ``implicit_servo`` (default, 2 sub-steps of 0.5 ms): semi-implicit Euler
  with the servo's PD terms taken implicitly (backward Euler), which is ABA
  on the model with an armature added on the arm joints
  (:meth:`Simulator._implicit_servo`).  The servo gains scale with the
  diagonal :math:`M_{ii}` only, so against the full inertia the servo can be
  far stiffer than :math:`\omega_s` on a real arm (light distal links
  coupled to heavy proximal ones): on the xArm7,
  :math:`h\,\lambda_{max}(M^{-1}K_d) = 2.4` at 0.25 ms, past the explicit
  limit of 2, and an explicit step chatters at the effort limits.  The
  implicit step is stable at any stiffness; the base spring and damper stay
  explicit (symplectic), so the base's vibration gets no numerical damping.
* ``semi_implicit_euler`` (symplectic Euler, everything explicit: velocity
  first, then position), stable only while the servo is soft against the
  arm's inertia (TREP-R, the 4R: 4 sub-steps give the base deflection
  within 3 micrometres of RK4).
* ``rk4``, classical Runge-Kutta, explicit.

With an explicit integrator :meth:`Simulator.reset` warns when the servo
step is past its stability limit at the start
(:meth:`Simulator.servo_stiffness`).

On TREP-R's circle the default stays within 3 micrometres of RK4 with 24
sub-steps in base deflection, on the Panda and the xArm7 within 5.  The
tests check the integrators against an energy balance and against each
other.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .equilibrium import gravity_load
from .exceptions import SimulationError
from .robot import Robot

INTEGRATORS = ("implicit_servo", "semi_implicit_euler", "rk4")
#: Stability limits of :meth:`Simulator.servo_stiffness` for the explicit integrators
#: (real negative eigenvalues: forward Euler 2, classical RK4 about 2.785).
_EXPLICIT_LIMIT = {"semi_implicit_euler": 2.0, "rk4": 2.785}

try:  # the ufunc behind numpy.clip: np.minimum(np.maximum(a, lo), hi) in one call
    from numpy._core.umath import clip as _clip
except ImportError:  # pragma: no cover - NumPy 1.x
    from numpy.core.umath import clip as _clip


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
        integrator: ``"implicit_servo"`` (default), ``"semi_implicit_euler"``
            or ``"rk4"`` (see the module docstring).
        servo: Joint velocity servo; ``None`` leaves the arm joints
            unactuated (zero torque), for free-motion checks.
        track_energy: Accumulate the servo work and the damper dissipation
            (:attr:`work_servo`, :attr:`dissipated`) for energy balances.
    """

    def __init__(
        self,
        robot: Robot,
        control_period: float = 1e-3,
        substeps: int = 2,
        integrator: str = "implicit_servo",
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
        self._neg_vmax = -self._vmax
        # per-coordinate gains of one torque law for all joints:
        #   tau = kp * (x_ref - x) + kd * (v_ref - v) + tau_ff - K_off xi - D_off dxi
        # base: kp, kd = diag(K_b), diag(D_b), x_ref = 0 (unloaded rest), v_ref = 0, tau_ff = 0
        # arm:  kp, kd = servo gains, x_ref = q_c, v_ref = saturated command,
        #       tau_ff = gravity feed-forward (zero where gravity does no work on the arm)
        self._K_off = r.K_b - np.diag(np.diag(r.K_b))
        self._D_off = r.D_b - np.diag(np.diag(r.D_b))
        self._coupled = bool(np.any(self._K_off) or np.any(self._D_off))
        self._tmax = np.full(nv, np.inf)
        if servo is not None and servo.saturate_torque:
            self._tmax[self._av] = np.where(r.tau_max > 0, r.tau_max, np.inf)
        # buffers of the inlined Euler sub-steps (step()): stacked so that one NumPy call
        # does the work of two, [x, v] against [x_ref, v_ref] with the gains [kp, kd]
        self._Z = np.zeros(2 * nv)  # [x, v]
        self._R = np.zeros(2 * nv)  # [x_ref, v_ref]
        self._G = np.zeros(2 * nv)  # [kp, kd]
        self._kp = self._G[:nv]  # views: set in place (below and in step())
        self._kd = self._G[nv:]
        self._kp[self._bv] = np.diag(r.K_b)
        self._kd[self._bv] = np.diag(r.D_b)
        self._hv = np.full(nv, self.h)  # h as a vector: no scalar conversion per product
        self._neg_tmax = -self._tmax
        self._arm_mask = np.ones(nv)
        self._arm_mask[self._bv] = 0.0
        self._base_damping = np.zeros(nv)  # diag(D_b) on the base, zero on the arm
        self._base_damping[self._bv] = np.diag(r.D_b)
        # the model of the implicit servo step: the same, its armature set per control period
        self._implicit_model = pin.Model(self.model)
        self._implicit_data = self._implicit_model.createData()
        self._armature = self.model.armature.copy()
        self._factors_of = None  # the servo whose gain factors _servo_factors() holds
        self._saturates = bool(np.isfinite(self._tmax).any())  # clip(tau, -inf, inf) is tau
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
        # the implicit step's model copy follows the model's gravity and armature
        self._implicit_model.gravity = self.model.gravity
        self._armature = self.model.armature.copy()
        if self.servo is not None and self.integrator in _EXPLICIT_LIMIT:
            self._warn_if_unstable()

    def servo_stiffness(self) -> float:
        r""":math:`h\,\lambda_{max}(M^{-1}K_d)` at the current state: the explicit servo step's
        stability number (semi-implicit Euler needs it below 2, RK4 below 2.8)."""
        M = pin.crba(self.model, self.data, self.x)
        kd = np.zeros(self.model.nv)
        kd[self._av] = self._servo_factors()[1] * M.diagonal()[self._av]
        # the eigenvalues of M^-1 K_d are those of K_d^1/2 M^-1 K_d^1/2 (symmetric)
        s = np.sqrt(kd)
        return float(self.h * np.linalg.eigvalsh(s[:, None] * np.linalg.inv(M) * s).max())

    def _warn_if_unstable(self) -> None:
        number, limit = self.servo_stiffness(), _EXPLICIT_LIMIT[self.integrator]
        if number < limit:
            return
        need = math.ceil(self.substeps * number / (0.8 * limit))
        warnings.warn(
            f"{self.integrator} with {self.substeps} sub-steps: the servo step is unstable "
            f"at the start (h * max eig(M^-1 K_d) = {number:.3g} >= {limit}): the servo "
            f"stiffness against this arm's inertia needs integrator 'implicit_servo' "
            f"(the default) or substeps >= {need}",
            stacklevel=3,
        )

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

    def step(self, dq_cmd: np.ndarray, M_ii: np.ndarray | None = None) -> None:
        """Advance one control period with the command ``dq_cmd`` held constant.

        Args:
            dq_cmd: Joint velocity command [rad/s or m/s], shape (n,).
            M_ii: The arm joints' diagonal inertia :math:`M_{ii}` at the
                current state, when the caller has it (the diagonal of
                ``Kinematics.H_m`` at ``(xi, q)``); computed here otherwise.
        """
        av = self._av
        if self.servo is not None:
            self.v_ref[av] = _clip(dq_cmd, self._neg_vmax, self._vmax)
            Mii = M_ii
            if Mii is None:
                Mii = pin.crba(self.model, self.data, self.x).diagonal()[av]
            c_p, c_d = self._servo_factors()
            if isinstance(av, slice):  # straight into the gain buffers
                np.multiply(c_p, Mii, self._kp[av])
                np.multiply(c_d, Mii, self._kd[av])
            else:
                self._kp[av] = c_p * Mii
                self._kd[av] = c_d * Mii
            if self._feed_forward:
                g = pin.computeGeneralizedGravity(self.model, self.data, self.x)
                self.tau_ff[av] = g[av]
        if self.integrator == "implicit_servo":
            tau = self._implicit_servo(self.h)
        elif self.integrator == "rk4":
            for _ in range(self.substeps):
                tau = self._rk4(self.h)
        elif self._coupled or self.track_energy:
            tau = self._euler(self.h)
        else:
            tau = self._euler_fast()
        self.tau_arm = tau[av]
        self.steps += 1
        self.t = self.steps * self.control_period

    def _servo_factors(self) -> tuple[np.ndarray, np.ndarray]:
        r""":math:`\omega_s^2` and :math:`2\zeta_s\omega_s` as vectors (kp, kd = them times M_ii)."""
        servo = self.servo
        if self._factors_of is not servo:
            w, z = servo.bandwidth, servo.damping_ratio
            n = self.robot.n
            self._factors = (np.full(n, w * w), np.full(n, 2.0 * z * w))
            self._factors_of = servo
        return self._factors

    def _euler(self, h):
        """Semi-implicit Euler sub-steps over one control period (any torque law)."""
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
        return tau

    def _euler_fast(self):
        """:meth:`_euler` for diagonal base gains, without energy bookkeeping: the hot path.

        The same floating-point operations on the same numbers, so the result
        is bit for bit that of :meth:`_euler`, with fewer NumPy calls: the
        state is held in stacked buffers (``[x, v]``, ``[x_ref, v_ref]``, gains
        ``[kp, kd]``) updated in place, so that one call computes both
        servo terms, and ``h`` is a vector (no scalar conversion per product).
        """
        nv = self.model.nv
        Z, R, G, hv = self._Z, self._R, self._G, self._hv
        Z[:nv] = self.x
        Z[nv:] = self.v
        R[:nv] = self.x_ref
        R[nv:] = self.v_ref
        x, v, x_ref = Z[:nv], Z[nv:], R[:nv]  # views
        dx_ref = hv * self.v_ref
        tau_ff = self.tau_ff if self._feed_forward else None
        tmax, neg_tmax = (self._tmax, self._neg_tmax) if self._saturates else (None, None)
        model, data, aba = self.model, self.data, pin.aba
        for _ in range(self.substeps):
            e = G * (R - Z)  # [kp (x_ref - x), kd (v_ref - v)]
            tau = e[:nv] + e[nv:]
            if tau_ff is not None:
                tau += tau_ff
            if tmax is not None:
                tau = _clip(tau, neg_tmax, tmax)
            v += hv * aba(model, data, x, v, tau)
            x += hv * v
            x_ref += dx_ref
        self.x, self.v, self.x_ref = x.copy(), v.copy(), x_ref.copy()
        return tau

    def _implicit_servo(self, h):
        r"""Sub-steps of semi-implicit Euler with the servo terms implicit, by ABA.

        With the servo gains :math:`K = \mathrm{diag}(k_p)`,
        :math:`D = \mathrm{diag}(k_d)` on the arm joints, the backward-Euler
        step of the servo,

        .. math:: M a = K(x_r^+ - x - hv^+) + D(\dot x_r - v^+) + \tau_{ff}
                  + \tau_b(x, v) - b(x, v),\qquad v^+ = v + ha,

        is :math:`(M + hD + h^2K)\,a = K(x_r^+ - x - hv) + D(\dot x_r - v)
        + \tau_{ff} + \tau_b - b`: forward dynamics of the same model with
        the *armature* :math:`hD + h^2K` added on the arm joints, which
        Pinocchio's ABA solves in one pass.  So each sub-step is one
        ``pin.aba`` on a copy of the model whose armature is set once per
        control period, with the servo torque taken at the predicted
        position :math:`x + hv`.  The base spring and damper
        :math:`\tau_b = -K_b\xi - D_b\dot\xi` stay explicit (symplectic
        Euler: no numerical damping of the base's vibration).  The torque
        applied is :math:`\tau - \text{armature}\cdot a`.  A joint whose
        servo torque would pass its effort limit is held at the limit for
        the sub-step (no armature, the limit torque) and the sub-step is
        solved again.
        """
        model, data = self._implicit_model, self._implicit_data
        x, v, x_ref = self.x, self.v, self.x_ref
        v_ref, tmax, arm = self.v_ref, self._tmax, self._arm_mask
        G_p = self._kp  # servo gains on the arm, diag(K_b) on the base (its rest is x_ref = 0)
        kp, kd = G_p * arm, self._kd * arm
        armature = h * kd + (h * h) * kp
        model.armature = self._armature + armature
        c0 = kd * v_ref + self.tau_ff
        g = h * kp + kd + self._base_damping  # tau = G_p (x_r+ - x) + c0 - g v
        dx_ref = h * v_ref
        coupled = self._coupled
        for _ in range(self.substeps):
            x_ref = x_ref + dx_ref
            tau = G_p * (x_ref - x) + c0 - g * v
            if coupled:
                bv = self._bv
                tau[bv] -= self._K_off @ x[bv] + self._D_off @ v[bv]
            a = pin.aba(model, data, x, v, tau)
            applied = tau - armature * a
            if self._saturates and (np.abs(applied) > tmax).any():
                a, applied = self._hold_at_limits(x, v, tau, applied, armature)
            v_new = v + h * a
            if self.track_energy:
                self._account(h, ((applied, 0.5 * (v + v_new), 1.0),))
            v = v_new
            x = x + h * v
        self.x, self.v, self.x_ref = x, v, x_ref
        return applied

    def _hold_at_limits(self, x, v, tau, applied, armature):
        """Solve a sub-step again with the joints past their effort limit held at it.

        A held joint gets no armature and its limit torque instead of the
        servo's; the others keep their implicit servo.  Returns the
        acceleration and the torques applied.
        """
        model, data, tmax = self._implicit_model, self._implicit_data, self._tmax
        held = np.zeros(tau.shape[0], dtype=bool)
        tau = tau.copy()
        for _ in range(self.robot.n):
            over = ~held & (np.abs(applied) > tmax)
            if not over.any():
                break
            held |= over
            tau[over] = np.clip(applied[over], -tmax[over], tmax[over])
            arm_held = np.where(held, 0.0, armature)
            model.armature = self._armature + arm_held
            a = pin.aba(model, data, x, v, tau)
            applied = tau - arm_held * a
        model.armature = self._armature + armature
        return a, applied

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
