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

Integration (``integrator``; the control period is split into ``substeps``
steps of length :math:`h`):

* ``verlet`` (default): **position Verlet** (drift, kick, drift) with every
  linear PD term — the servo, the end stops, the base's spring and damper —
  taken at the midpoint, implicitly.  With :math:`x_{1/2} = x + \tfrac h2 v`,
  the kick solves

  .. math:: M(x_{1/2})\,a + b(x_{1/2}, v_{1/2}) = K\big(x_r^{1/2} - x_{1/2}
            - \tfrac{h^2}{4}a\big) + D\big(\dot x_r - v - \tfrac h2 a\big) + \tau_{ff},

  (:math:`K`, :math:`D`: the servo's and the stops' gains on the arm, the
  base's spring and damper on the base, whose reference is its unloaded
  rest), then :math:`v^+ = v + ha`, :math:`x^+ = x + \tfrac h2 (v + v^+)`.
  The implicit part is forward dynamics with an *armature*
  :math:`\tfrac h2 D + \tfrac{h^2}{4}K`, so each sub-step is ``pin.aba``
  on a copy of the model whose armature is set per control period, twice:
  first with :math:`v`, then with the midpoint velocity
  :math:`v_{1/2} = v + \tfrac h2 a_1` this gives, for the velocity terms
  :math:`b` (Coriolis).  The scheme is second order, self-starting and,
  up to that midpoint estimate, time-symmetric: on the free, undamped
  TREP-R its energy error stays below 5e-5 of the moving energy over 10 s
  at one sub-step of 1 ms (semi-implicit Euler, first order: 3e-3,
  growing), and it is A-stable however stiff the servo is against the
  arm's inertia (the servo gains scale with :math:`M_{ii}` only; on the
  xArm7 :math:`h\,\lambda_{max}(M^{-1}K_d) = 2.4` at 0.25 ms, past any
  explicit step's limit).
* ``implicit_servo``: semi-implicit Euler with the servo's and stops' PD
  terms by backward Euler (armature :math:`hD + h^2K`, servo at
  :math:`x + hv`), the base explicit.  First order; the default before
  ``verlet``.
* ``semi_implicit_euler``: symplectic Euler, everything explicit, stable
  only while the servo is soft against the arm's inertia.
* ``rk4``: classical Runge-Kutta, explicit; the reference of convergence
  checks (:mod:`trep_pin.convergence`).

With an explicit integrator :meth:`Simulator.reset` warns when the servo
step is past its stability limit at the start (:meth:`Simulator.servo_stiffness`).
In every integrator a servo torque beyond the effort limit is held at the
limit for the sub-step (the implicit steps are solved again with that
joint's servo taken out of the armature), and an end-stop torque that would
pull a joint into its stop is cut to zero.  The tests check the integrators
against energy balances, each other and MuJoCo.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin

from .equilibrium import gravity_load
from .exceptions import SimulationError
from .robot import Robot
from .servo import EndStops, Servo

__all__ = ["AUTO_STIFFNESS", "INTEGRATORS", "EndStops", "Servo", "Simulator"]

INTEGRATORS = ("verlet", "implicit_servo", "semi_implicit_euler", "rk4")
#: Stability limits of :meth:`Simulator.servo_stiffness` for the explicit integrators
#: (real negative eigenvalues: forward Euler 2, classical RK4 about 2.785).
_EXPLICIT_LIMIT = {"semi_implicit_euler": 2.0, "rk4": 2.785}
#: ``substeps="auto"``: the servo's stiffest mode per sub-step, h * max eig(M^-1 K_d), at most
#: this: 8 for the implicit steps (A-stable: for accuracy only; every shipped recipe's figures
#: then agree with RK4's converged ones within 0.3 %, the xArm7's orientation error within 2 %),
#: half the stability limit for the explicit ones.
AUTO_STIFFNESS = {"verlet": 8.0, "implicit_servo": 8.0, "semi_implicit_euler": 1.0, "rk4": 1.4}
#: ``substeps="auto"`` never chooses more than this.
AUTO_MAX_SUBSTEPS = 64
#: Where the implicit steps take the PD terms: the fraction of the sub-step (midpoint, end).
_ALPHA = {"verlet": 0.5, "implicit_servo": 1.0}


class Simulator:
    """Integrates the robot's dynamics over control periods.

    Args:
        robot: The robot (its base stiffness and damping are used).
        control_period: Control period [s] (1 ms in the paper).
        substeps: Physics steps per control period, or ``"auto"`` (default):
            chosen at :meth:`reset` from the servo's stiffness against the
            arm's inertia at the start, :math:`\\lceil T\\lambda_{max}(M^{-1}K_d)/z\rceil`
            with :math:`z` = 8 for the implicit steps (1 on TREP-R, the UR5, the
            Panda and the 4R, 2 on the xArm7) and half the stability limit for the
            explicit ones (:data:`AUTO_STIFFNESS`).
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
    sub-step of the control period.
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
        if not (control_period > 0.0 and math.isfinite(control_period)):
            raise SimulationError(
                f"control_period: expected a finite time > 0 s, got {control_period}"
            )
        if substeps != "auto" and (
            isinstance(substeps, (bool, str)) or int(substeps) != substeps or substeps < 1
        ):
            raise SimulationError(
                f"substeps: expected a positive integer or 'auto', got {substeps!r}"
            )
        if integrator not in INTEGRATORS:
            raise SimulationError(
                f"integrator: expected one of {list(INTEGRATORS)}, got {integrator!r}"
            )
        self.robot = r = robot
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
        self._bv, self._av = r._bv, r._av  # every joint is 1-DoF: q and v indices agree
        nv = self.model.nv
        self._vmax = np.where(r.dq_max > 0, r.dq_max, np.inf)
        # the base: its spring about the unloaded rest (diagonal here, the rest below)
        self._K_off = r.K_b - np.diag(np.diag(r.K_b))
        self._D_off = r.D_b - np.diag(np.diag(r.D_b))
        self._coupled = bool(np.any(self._K_off) or np.any(self._D_off))
        self._kb = np.zeros(nv)
        self._kb[self._bv] = np.diag(r.K_b)
        self._db = np.zeros(nv)
        self._db[self._bv] = np.diag(r.D_b)
        # the servo's gains (arm joints, set per control period from M_ii), zero on the base
        self._ks = np.zeros(nv)
        self._ds = np.zeros(nv)
        self._tmax = np.full(nv, np.inf)
        if servo is not None and servo.saturate_torque:
            self._tmax[self._av] = np.where(r.tau_max > 0, r.tau_max, np.inf)
        self._saturates = bool(np.isfinite(self._tmax).any())
        # the end stops: at the arm joints' finite position limits
        self._lower = np.full(nv, -np.inf)
        self._upper = np.full(nv, np.inf)
        if end_stops is not None:
            self._lower[self._av] = r.q_min
            self._upper[self._av] = r.q_max
        self._has_stops = bool(np.isfinite(self._lower).any() or np.isfinite(self._upper).any())
        self._kc = np.zeros(nv)
        self._dc = np.zeros(nv)
        finite = np.isfinite(self._lower) & np.isfinite(self._upper)
        lo, hi = np.where(finite, self._lower, 0.0), np.where(finite, self._upper, 0.0)
        self._mid = 0.5 * (lo + hi)
        self._half = np.where(finite, 0.5 * (hi - lo), np.inf)
        one_sided = np.isfinite(self._lower) != np.isfinite(self._upper)
        if one_sided.any():  # a joint limited on one side only: test it exactly, always
            self._half[one_sided] = 0.0
        av = self._av
        self._mid_arm, self._half_arm = self._mid[av], self._half[av]
        self._lower_arm, self._upper_arm = self._lower[av], self._upper[av]
        self._kp = self._kb.copy()  # every coordinate's gains: the arm's set per period
        self._kd = self._db.copy()
        self._M_ii = np.zeros(r.n)
        self._base_armature = (None, None)  # (h, the base's implicit armature at h)
        self._no_stop = np.zeros(nv)
        self._no_stop.flags.writeable = False
        self._no_joint = np.zeros(nv, dtype=bool)
        self._no_joint.flags.writeable = False
        self._servo_armature = np.zeros(nv)
        self._pd_armature = self.model.armature.copy()
        # the model of the implicit steps: the same, its armature set per (sub-)step
        self._implicit_model = pin.Model(self.model)
        self._implicit_data = self._implicit_model.createData()
        self._armature = self.model.armature.copy()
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
        self.tau_stop = np.zeros(r.n)
        self.saturated = np.zeros(r.n, dtype=bool)
        self.in_contact = np.zeros(r.n, dtype=bool)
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
        self._set_gains(pin.crba(self.model, self.data, self.x).diagonal()[self._av])
        if self.auto_substeps:
            self.substeps, self.h = 1, self.control_period
            if self.servo is not None:
                number = self.servo_stiffness() / self.h  # the servo's lambda_max [1/s]
                z = AUTO_STIFFNESS[self.integrator]
                need = math.ceil(self.control_period * number / z - 1e-9)
                self.substeps = min(max(1, need), AUTO_MAX_SUBSTEPS)
            self.h = self.control_period / self.substeps
        if self.servo is not None and self.integrator in _EXPLICIT_LIMIT:
            self._warn_if_unstable()

    def servo_stiffness(self) -> float:
        r""":math:`h\,\lambda_{max}(M^{-1}K_d)` at the current state: the explicit servo step's
        stability number (semi-implicit Euler needs it below 2, RK4 below 2.8)."""
        M = pin.crba(self.model, self.data, self.x)
        kd = np.zeros(self.model.nv)
        kd[self._av] = self.servo.gain_factors()[1] * M.diagonal()[self._av]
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
            f"stiffness against this arm's inertia needs integrator 'verlet' "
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
            M_ii = pin.crba(self.model, self.data, self.x).diagonal()[av]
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
        self.saturated = np.zeros(self.robot.n, dtype=bool)
        self.in_contact = np.zeros(self.robot.n, dtype=bool)
        count = self._contact_substeps() if self._near_stop() else self.substeps
        h = self.control_period / count
        done = 0
        if self.integrator in _ALPHA:
            self._prepare_pd(h, _ALPHA[self.integrator])
            if self.integrator == "verlet" and not self.track_energy:
                done, servo = self._verlet_free(count, h)
                stop, sat = self._no_stop, self._no_joint
        for _ in range(done, count):
            if self.integrator in _ALPHA:
                servo, stop, sat, contact = self._implicit_substep(h, _ALPHA[self.integrator])
            elif self.integrator == "rk4":
                servo, stop, sat, contact = self._rk4(h)
            else:
                servo, stop, sat, contact = self._euler(h)
            self.saturated |= sat[av]
            self.in_contact |= contact[av]
        if self.servo is not None:
            # the servo's reference stays within the limits (the rate above) and, where the
            # torque saturated in the last sub-step, within reach of the joint (anti-windup)
            self.x_ref[av] = Servo.unwind(
                self.x_ref[av], self.x[av], sat[av], self._ks[av], self._tmax[av]
            )
        self.tau_arm = servo[av]
        self.tau_stop = stop[av]
        self.steps += 1
        self.t = self.steps * self.control_period

    def _near_stop(self) -> bool:
        """Whether a joint is at a stop or may reach one within the next two periods."""
        if not self._has_stops:
            return False
        reach = (2.0 * self.control_period) * np.abs(self.v)
        return np.count_nonzero(np.abs(self.x - self._mid) + reach > self._half) > 0

    def _contact_substeps(self) -> int:
        r"""Sub-steps of a control period near a stop: :math:`h\,\omega_c \le 0.1`, so the
        contact is resolved (its dissipation converged to 0.1 %), never fewer than
        ``substeps``."""
        need = math.ceil(self.control_period * self.end_stops.bandwidth / 0.1 - 1e-9)
        return max(self.substeps, need)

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

    def _stop_gains(self) -> None:
        r"""The end stops' gains :math:`K_c = M_{ii}\omega_c^2`, :math:`D_c` for this period."""
        if self.end_stops is not None and self._has_stops:
            c_p, c_d = self.end_stops.gain_factors()
            self._kc[self._av] = c_p * self._M_ii
            self._dc[self._av] = c_d * self._M_ii

    def _base_torque(self, x, v) -> np.ndarray:
        """The base spring and damper about the unloaded rest, zero on the arm."""
        tau = -self._kb * x - self._db * v
        if self._coupled:
            bv = self._bv
            tau[bv] -= self._K_off @ x[bv] + self._D_off @ v[bv]
        return tau

    def _any_contact(self, x) -> bool:
        """Whether any coordinate is past a stop (one cheap test: ``|x - mid| > half``)."""
        return self._has_stops and np.count_nonzero(np.abs(x - self._mid) > self._half) > 0

    def _contact(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Which coordinates are past a stop, and the limit each is past."""
        if not self._has_stops:
            return np.zeros(x.shape[0], dtype=bool), np.zeros(x.shape[0])
        over, under = x > self._upper, x < self._lower
        contact = over | under
        return contact, np.where(over, self._upper, np.where(under, self._lower, 0.0))

    # --------------------------------------------------------- implicit steps
    def _implicit_substep(self, h: float, alpha: float):
        r"""One sub-step of ``verlet`` (:math:`\alpha = 1/2`) or ``implicit_servo`` (1).

        The PD terms (servo, end stops; for ``verlet`` the base's spring and
        damper too) are taken at :math:`x + \alpha h v + (\alpha h)^2 a` and
        :math:`v + \alpha h a`: an armature :math:`\alpha h D + (\alpha h)^2 K`
        in one ABA (:meth:`_solve_pd`).  ``verlet`` runs ABA at the midpoint
        :math:`x + \tfrac h2 v`, twice: first with :math:`v`, then with the
        midpoint velocity :math:`v + \tfrac h2 a_1` this gives, for the
        velocity terms (Coriolis), and closes with
        :math:`x^+ = x + \tfrac h2 (v + v^+)`; ``implicit_servo`` runs it at
        :math:`(x, v)` and closes with :math:`x^+ = x + hv^+`.
        """
        x, v = self.x, self.v
        c = alpha * h
        p = x + c * v  # where the PD terms are predicted
        verlet = alpha == 0.5
        r = self.x_ref + c * self.v_ref if verlet else self.x_ref + h * self.v_ref
        xa = p if verlet else x
        contact, limit = self._contact(p)
        a, servo, stop, held = self._solve_pd(xa, v, p, v, r, c, contact, limit, verlet)
        if verlet:  # the midpoint velocity for the velocity terms
            a, servo, stop, held = self._solve_pd(xa, v + c * a, p, v, r, c, contact, limit, verlet)
        self._implicit_model.armature = self._pd_armature
        v_new = v + h * a
        if self.track_energy:
            self._account(h, ((servo, stop, 0.5 * (v + v_new), 1.0),))
        self.x = x + 0.5 * h * (v + v_new) if verlet else x + h * v_new
        self.v = v_new
        self.x_ref = self.x_ref + h * self.v_ref
        return servo, stop, held, contact

    def _prepare_pd(self, h: float, alpha: float) -> None:
        """The implicit sub-steps' armature for this control period (no contact, no
        saturation), set on the model copy."""
        c = alpha * h
        self._servo_armature = c * self._ds + (c * c) * self._ks
        arm = self._armature + self._servo_armature
        if alpha == 0.5:  # verlet: the base spring and damper are implicit too
            if self._base_armature[0] != h:
                self._base_armature = (h, c * self._db + (c * c) * self._kb)
            arm = arm + self._base_armature[1]
        self._pd_armature = arm
        self._implicit_model.armature = arm

    def _verlet_free(self, count: int, h: float) -> tuple[int, np.ndarray | None]:
        """``verlet`` sub-steps while no joint is past a stop and no servo torque past its
        limit: :meth:`_implicit_substep` in the fewest NumPy calls (the hot path).

        The same equations (the tests check that both give the same numbers);
        it stops before a sub-step that needs contact or saturation and
        returns how many sub-steps it did and the last one's torques.
        """
        c, v_ref = 0.5 * h, self.v_ref
        x, v = self.x, self.v
        kp, kd, mid, half = self._kp, self._kd, self._mid, self._half
        c0 = kd * v_ref + self.tau_ff  # kd (v_ref - v) + tau_ff = c0 - kd v
        r, dr = self.x_ref + c * v_ref, h * v_ref
        arm, tmax = self._servo_armature, self._tmax if self._saturates else None
        stops, coupled = self._has_stops, self._coupled
        model, data, aba = self._implicit_model, self._implicit_data, pin.aba
        done, servo = 0, None
        for _ in range(count):
            p = x + c * v
            if stops and np.count_nonzero(np.abs(p - mid) > half):
                break
            tau = kp * (r - p) + c0 - kd * v
            if coupled:  # the base's off-diagonal spring and damper, explicit
                bv = self._bv
                first = tau.copy()
                first[bv] -= self._K_off @ p[bv] + self._D_off @ v[bv]
                vm = v + c * aba(model, data, p, v, first)
                tau[bv] -= self._K_off @ p[bv] + self._D_off @ vm[bv]
                a = aba(model, data, p, vm, tau)
            else:  # ABA twice: with v, then with the midpoint velocity it gives
                a = aba(model, data, p, v + c * aba(model, data, p, v, tau), tau)
            torques = tau - arm * a
            if tmax is not None and np.count_nonzero(np.abs(torques) > tmax):
                break
            v_new = v + h * a
            x = x + c * (v + v_new)
            v = v_new
            r = r + dr
            done, servo = done + 1, torques
        if done:
            self.x, self.v = x, v
            self.x_ref = self.x_ref + (done * h) * v_ref
        return done, servo

    def _solve_pd(self, xa, va, p, v, r, c, contact, limit, implicit_base):
        r"""The implicit PD sub-step by ABA, with saturation and unilateral contact.

        Servo :math:`\tau_s = K_s(r - p - c^2a) + D_s(\dot x_r - v - ca) + \tau_{ff}`,
        stops :math:`\tau_c = K_c(\ell - p - c^2a) - D_c(v + ca)` on the
        joints in ``contact``; the base's diagonal spring and damper likewise,
        :math:`-K_b(p + c^2a) - D_b(v + ca)`, when ``implicit_base`` (else,
        and its off-diagonal terms always, explicit at ``(xa, va)``).  A servo
        torque past its effort limit is held at the limit, a stop torque
        that pulls is dropped, and the step is solved again (at most once
        per arm joint).  Returns the acceleration, the servo and stop torques
        and the joints held at their effort limit.
        """
        model, data = self._implicit_model, self._implicit_data
        self._stop_gains()
        ks, ds, kc, dc = self._ks, self._ds, self._kc, self._dc
        servo0 = ks * (r - p) + ds * (self.v_ref - v) + self.tau_ff
        servo_arm = c * ds + (c * c) * ks
        stop_arm = c * dc + (c * c) * kc
        stop0 = kc * (limit - p) - dc * v
        if implicit_base:
            base = -self._kb * p - self._db * v
            base_arm = c * self._db + (c * c) * self._kb
            if self._coupled:
                bv = self._bv
                base[bv] -= self._K_off @ xa[bv] + self._D_off @ va[bv]
        else:
            base = self._base_torque(xa, va)
            base_arm = 0.0
        held = np.zeros(v.shape[0], dtype=bool)
        servo_fixed = np.zeros(v.shape[0])
        for _ in range(self.robot.n + 1):
            free = ~held
            s_arm = np.where(free, servo_arm, 0.0)
            c_arm = np.where(contact, stop_arm, 0.0)
            tau = base + np.where(free, servo0, servo_fixed) + np.where(contact, stop0, 0.0)
            model.armature = self._armature + base_arm + s_arm + c_arm
            a = pin.aba(model, data, xa, va, tau)
            servo = np.where(free, servo0 - s_arm * a, servo_fixed)
            stop = np.where(contact, stop0 - c_arm * a, 0.0)
            over = free & (np.abs(servo) > self._tmax) if self._saturates else None
            pulls = contact & (stop * (limit - p) < 0.0)  # pushes the joint into its stop
            if not (pulls.any() or (over is not None and over.any())):
                break
            if over is not None and over.any():
                held |= over
                servo_fixed = np.where(over, np.clip(servo, -self._tmax, self._tmax), servo_fixed)
            contact = contact & ~pulls
        return a.copy(), servo, stop, held

    # --------------------------------------------------------- explicit steps
    def _torques(self, x, v, x_ref):
        """The torque law at a state, explicitly: servo (saturated), end stops, base."""
        servo = self._ks * (x_ref - x) + self._ds * (self.v_ref - v) + self.tau_ff
        held = np.abs(servo) > self._tmax
        if self._saturates:
            servo = np.minimum(np.maximum(servo, -self._tmax), self._tmax)
        contact, limit = self._contact(x)
        if np.count_nonzero(contact):
            self._stop_gains()
        stop = np.where(contact, self._kc * (limit - x) - self._dc * v, 0.0)
        stop = np.where(stop * (limit - x) < 0.0, 0.0, stop)  # never pulls into the stop
        return servo, stop, self._base_torque(x, v), held, contact

    def _euler(self, h):
        """One semi-implicit Euler sub-step (velocity first, then position)."""
        x, v = self.x, self.v
        servo, stop, base, held, contact = self._torques(x, v, self.x_ref)
        v_new = v + h * pin.aba(self.model, self.data, x, v, servo + stop + base)
        if self.track_energy:
            self._account(h, ((servo, stop, 0.5 * (v + v_new), 1.0),))
        self.v = v_new
        self.x = x + h * v_new
        self.x_ref = self.x_ref + h * self.v_ref
        return servo, stop, held, contact

    def _rk4(self, h):
        x0, v0, r0 = self.x, self.v, self.x_ref

        def f(x, v, r):
            servo, stop, base, held, contact = self._torques(x, v, r)
            a = pin.aba(self.model, self.data, x, v, servo + stop + base).copy()
            return v, a, servo, stop, held, contact

        k1x, k1v, s1, c1, held, contact = f(x0, v0, r0)
        k2x, k2v, s2, c2, _, _ = f(
            x0 + 0.5 * h * k1x, v0 + 0.5 * h * k1v, r0 + 0.5 * h * self.v_ref
        )
        k3x, k3v, s3, c3, _, _ = f(
            x0 + 0.5 * h * k2x, v0 + 0.5 * h * k2v, r0 + 0.5 * h * self.v_ref
        )
        k4x, k4v, s4, c4, _, _ = f(x0 + h * k3x, v0 + h * k3v, r0 + h * self.v_ref)
        if self.track_energy:  # the stage velocities are k1x..k4x
            w = (1 / 6, 1 / 3, 1 / 3, 1 / 6)
            self._account(h, zip((s1, s2, s3, s4), (c1, c2, c3, c4), (k1x, k2x, k3x, k4x), w))
        self.x = x0 + h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
        self.v = v0 + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        self.x_ref = r0 + h * self.v_ref
        return s1, c1, held, contact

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
