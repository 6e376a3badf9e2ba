r"""The integrators of :class:`~trep_pin.simulation.Simulator`, one sub-step each.

:class:`ImplicitSteps` (``verlet``, ``implicit_servo``) and
:class:`ExplicitSteps` (``semi_implicit_euler``, ``rk4``) are mixins of the
simulator: they read and advance its state (``x``, ``v``, ``x_ref``) with its
gains, stops and limits (``docs/method.md``, section 5).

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

import numpy as np
import pinocchio as pin

__all__ = ["ExplicitSteps", "ImplicitSteps"]


class ImplicitSteps:
    """The implicit sub-steps (``verlet``, ``implicit_servo``), a mixin of the simulator."""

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
            self._held_armature = self._armature + self._base_armature[1]
        self._pd_armature = arm
        self._implicit_model.armature = arm

    def _verlet_free(self, count: int, h: float, speed: np.ndarray | None = None):
        """``verlet`` sub-steps while no joint is past a stop: :meth:`_implicit_substep` in
        the fewest NumPy calls (the hot path), a servo torque past its effort limit held
        there as :meth:`_solve_pd` holds it (:meth:`_hold`).

        The same equations (the tests check that both give the same numbers);
        it stops before a sub-step that needs contact, accumulates
        :attr:`saturated` (and into ``speed``, if given, the arm joints' largest
        speed at the sub-steps' ends) and returns how many sub-steps it did, the
        last one's torques and the joints it held (``None``: none).
        """
        c, v_ref = 0.5 * h, self.v_ref
        x, v = self.x, self.v
        kp, kd, mid, half = self._kp, self._kd, self._mid, self._half
        c0 = kd * v_ref + self.tau_ff  # kd (v_ref - v) + tau_ff = c0 - kd v
        r, dr = self.x_ref + c * v_ref, h * v_ref
        arm, tmax = self._servo_armature, self._tmax if self._saturates else None
        stops, coupled, bv = self._has_stops, self._coupled, self._bv
        model, data, aba = self._implicit_model, self._implicit_data, pin.aba
        done, servo, held = 0, None, None
        for _ in range(count):
            p = x + c * v
            if stops and np.count_nonzero(np.abs(p - mid) > half):
                break
            tau = kp * (r - p) + c0 - kd * v
            first = tau
            if coupled:  # the base's off-diagonal spring and damper, explicit
                first = tau.copy()
                first[bv] -= self._K_off @ p[bv] + self._D_off @ v[bv]
            a = aba(model, data, p, v, first)
            if tmax is not None and np.count_nonzero(np.abs(first - arm * a) > tmax):
                a = self._hold(p, v, first, a)[0]
            vm = v + c * a  # the midpoint velocity, for the velocity terms
            if coupled:
                tau[bv] -= self._K_off @ p[bv] + self._D_off @ vm[bv]
            a = aba(model, data, p, vm, tau)
            torques, held = tau - arm * a, None
            if tmax is not None and np.count_nonzero(np.abs(torques) > tmax):
                a, torques, held = self._hold(p, vm, tau, a)
                self.saturated |= held[self._av]
            v_new = v + h * a
            x = x + c * (v + v_new)
            v = v_new
            r = r + dr
            done, servo = done + 1, torques
            if speed is not None:
                np.maximum(speed, np.abs(v[self._av]), out=speed)
        if done:
            self.x, self.v = x, v
            self.x_ref = self.x_ref + (done * h) * v_ref
        return done, servo, held

    def _hold(self, p, va, tau, a):
        """:meth:`_solve_pd` of a ``verlet`` sub-step out of contact, from its free solution
        ``a`` (the torques ``tau`` with the period's armature): a servo torque past its
        effort limit is held at the limit, that joint's servo taken out of the armature,
        and the step solved again, at most once per arm joint.  Returns the acceleration,
        the torques and the joints held."""
        model, data = self._implicit_model, self._implicit_data
        arm, tmax, held_armature = self._servo_armature, self._tmax, self._held_armature
        torques = tau - arm * a
        over = np.abs(torques) > tmax
        held, fixed = np.zeros(tau.shape[0], dtype=bool), tau
        for _ in range(self.robot.n):
            if not np.count_nonzero(over):
                break
            held = held | over
            # the limit, signed: clip(torques, -tmax, tmax) where over
            fixed = np.where(over, np.copysign(tmax, torques), fixed)
            s_arm = np.where(held, 0.0, arm)
            model.armature = held_armature + s_arm
            a = pin.aba(model, data, p, va, fixed).copy()
            torques = fixed - s_arm * a
            over = ~held & (np.abs(torques) > tmax)
        model.armature = self._pd_armature
        return a, torques, held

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


class ExplicitSteps:
    """The explicit sub-steps (``semi_implicit_euler``, ``rk4``), a mixin of the simulator."""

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
