r"""One control period of :meth:`Simulator.step <trep_pin.simulation.Simulator.step>` for B
members at once.

Each member keeps its own :class:`~trep_pin.simulation.Simulator` (its
gains, stops, sub-steps and the model copy of the implicit step, with the
armature of this member); the batch holds the state ``x, v, x_ref`` of all
of them in arrays and advances them with the servo of
:mod:`trep_pin.servo` and the ``verlet`` sub-steps free of contact and
saturation (as ``ImplicitSteps._verlet_free`` makes them) in operations over the batch,
the same operations the simulator makes for one, ``pin.aba`` once per
member and evaluation.  A member whose period touches an end stop or
saturates a torque is stepped by its own simulator, from the state at the
start of the period: its numbers are those of its run alone either way.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..robot import Robot
from ..servo import Servo
from ..simulation import Simulator
from ..task import Task

__all__ = ["BatchPhysics", "why_alone"]


def own_methods(obj) -> list[str]:
    """The methods of ``obj``'s class that ``obj`` replaces with attributes of its own (a
    ``solve`` set on the instance, say): the batch, which computes what the class's methods
    compute, would not call them."""
    try:
        names = vars(obj)
    except TypeError:  # no __dict__ (slots, named tuples): nothing of its own
        return []
    return [k for k in names if callable(getattr(type(obj), k, None))]


def why_alone(sim: Simulator) -> str:
    """``""`` if the batch steps ``sim`` as it steps itself, else why not.

    The batch computes in its own code what the simulator, its servo, its
    robot and task compute, so a subclass of any of them, or one whose object
    replaces a method (:func:`own_methods`), which may compute otherwise, runs alone.
    """
    parts = ((sim, Simulator), (sim.servo, Servo), (sim.robot, Robot), (sim.robot.task, Task))
    for part, cls in parts:
        if part is not None and type(part) is not cls:
            return f"a {cls.__name__} of its own ({type(part).__name__})"
        if part is not None and (own := own_methods(part)):
            return f"a {cls.__name__} with a method of its own ({', '.join(own)})"
    if sim.integrator != "verlet":
        return f"integrator {sim.integrator!r} (the batch steps 'verlet')"
    if sim.track_energy:
        return "track_energy (the batch keeps no energy account)"
    if sim.servo is None:
        return "no servo"
    if sim._peaks:
        return "a servo that does not clip its torque (its simulator keeps each period's peak)"
    if sim._coupled:
        return "a base with off-diagonal stiffness or damping"
    return ""


def _stack(sims: list[Simulator], name: str) -> np.ndarray:
    return np.stack([getattr(s, name) for s in sims])


class BatchPhysics:
    """The simulators of a batch, their state in arrays (rows: members).

    Args:
        sims: Each member's simulator, :meth:`~trep_pin.simulation.Simulator.reset`
            already; none with a :func:`why_alone` and one control period.
    """

    def __init__(self, sims: list[Simulator]):
        self.sims = sims
        s0 = sims[0]
        self.T = s0.control_period
        self.av = s0._av
        self.x = _stack(sims, "x")
        self.v = _stack(sims, "v")
        self.x_ref = _stack(sims, "x_ref")
        self.v_ref = _stack(sims, "v_ref")
        self.tau_ff = _stack(sims, "tau_ff")
        # the member constants the simulator computed at construction and reset
        for name in ("_kb", "_db", "_vmax", "_tmax", "_mid", "_half", "_mid_arm", "_half_arm"):
            setattr(self, name[1:], _stack(sims, name))
        self.lower_arm = _stack(sims, "_lower_arm")
        self.upper_arm = _stack(sims, "_upper_arm")
        self.armature = _stack(sims, "_armature")
        self.has_stops = np.array([s._has_stops for s in sims])
        self.saturates = np.array([s._saturates for s in sims])
        self.feed_forward = np.array([s._feed_forward for s in sims])
        self.substeps = np.array([s.substeps for s in sims])
        self.one_count = bool((self.substeps == self.substeps[0]).all())
        self.steps = np.array([s.steps for s in sims])
        factors = np.array([s.servo.gain_factors() for s in sims])
        self.c_p, self.c_d = factors[:, :1], factors[:, 1:]
        n = s0.robot.n
        self.tau_arm = np.zeros((len(sims), n))
        self.saturated = np.zeros((len(sims), n), dtype=bool)
        self.in_contact = np.zeros((len(sims), n), dtype=bool)
        # Simulator.dq_peak of the last period, of the members that had sub-steps in it
        self.dq_peak = np.zeros((len(sims), n))
        self.peaked = np.zeros(len(sims), dtype=bool)

    def step(self, members: np.ndarray, dq_cmd: np.ndarray, M_ii: np.ndarray) -> None:
        """Advance ``members`` (indices) one control period with their commands (B, n) and
        diagonal arm inertias (B, n); none: nothing to do (every member's command at this
        step was no command)."""
        if not members.size:
            return
        av, T = self.av, self.T
        self.peaked[members] = False
        ks, ds = self.c_p[members] * M_ii, self.c_d[members] * M_ii
        kp, kd = self.kb[members], self.db[members]
        kp[:, av], kd[:, av] = ks, ds
        vmax = self.vmax[members]
        sat = np.minimum(np.maximum(dq_cmd, -vmax), vmax)
        q_c = self.x_ref[members][:, av]
        near = np.abs(q_c + T * sat - self.mid_arm[members]) > self.half_arm[members]
        cut = near.any(axis=1).nonzero()[0]
        for j in cut.tolist():  # Servo.reference_rate, per member as its simulator does
            b = members[j]
            sat[j] = Servo.reference_rate(sat[j], q_c[j], self.lower_arm[b], self.upper_arm[b], T)
        v_ref = self.v_ref[members]
        v_ref[:, av] = sat
        self.v_ref[members] = v_ref
        self._feed_forward(members)
        # near a stop, or saturated in the last period (likely again): the member's simulator
        slow = self._near_stop(members) | self.saturated[members].any(axis=1)
        counts = self.substeps[members]
        for count in [int(counts[0])] if self.one_count else np.unique(counts).tolist():
            fast = ~slow if self.one_count else (counts == count) & ~slow
            if fast.all():  # every member: the arrays as they are
                slow = ~self._verlet(members, kp, kd, ks, ds, count)
            elif fast.any():
                group = fast.nonzero()[0]
                done = self._verlet(
                    members[group], kp[group], kd[group], ks[group], ds[group], count
                )
                slow[group] = ~done
        for j in slow.nonzero()[0].tolist():
            self._alone(members[j], dq_cmd[j], M_ii[j])
        self.steps[members] += 1

    def _feed_forward(self, members: np.ndarray) -> None:
        """The gravity feed-forward of the members that have one (their arm rows)."""
        av = self.av
        for b in members[self.feed_forward[members]].tolist():
            s = self.sims[b]
            g = pin.computeGeneralizedGravity(s.model, s.data, self.x[b])
            self.tau_ff[b, av] = g[av]

    def _near_stop(self, members: np.ndarray) -> np.ndarray:
        """``Simulator._near_stop`` of each member: a stop within two periods' reach."""
        x, v = self.x[members], self.v[members]
        reach = (2.0 * self.T) * np.abs(v)
        near = np.abs(x - self.mid[members]) + reach > self.half[members]
        return self.has_stops[members] & near.any(axis=1)

    def _verlet(self, members, kp, kd, ks, ds, count) -> np.ndarray:
        """``count`` free ``verlet`` sub-steps of ``members`` (``Simulator._prepare_pd`` and
        ``_verlet_free``); which of them made them all (the others are left as they were,
        for their simulators)."""
        h = self.T / count
        c = 0.5 * h
        av = self.av
        KS, DS = np.zeros(kp.shape), np.zeros(kd.shape)
        KS[:, av], DS[:, av] = ks, ds
        servo_arm = c * DS + (c * c) * KS
        pd_arm = (self.armature[members] + servo_arm) + (
            c * self.db[members] + (c * c) * self.kb[members]
        )
        sims = [self.sims[b] for b in members.tolist()]
        for s, arm in zip(sims, pd_arm):
            s._implicit_model.armature = arm
        v_ref, tau_ff = self.v_ref[members], self.tau_ff[members]
        x, v = self.x[members], self.v[members]
        c0 = kd * v_ref + tau_ff
        r, dr = self.x_ref[members] + c * v_ref, h * v_ref
        mid, half = self.mid[members], self.half[members]
        stops, tmax = self.has_stops[members], self.tmax[members]
        saturates = self.saturates[members]
        ok = np.ones(members.shape[0], dtype=bool)
        torques = np.zeros(x.shape)
        a1, a = np.zeros(x.shape), np.zeros(x.shape)
        speed = np.zeros((x.shape[0], self.tau_arm.shape[1])) if count > 1 else None
        for _ in range(count):
            p = x + c * v
            ok &= ~(stops & (np.abs(p - mid) > half).any(axis=1))
            tau = kp * (r - p) + c0 - kd * v
            _aba(sims, ok, p, v, tau, a1)
            ok &= ~(saturates & (np.abs(tau - servo_arm * a1) > tmax).any(axis=1))
            _aba(sims, ok, p, v + c * a1, tau, a)
            torques = tau - servo_arm * a
            ok &= ~(saturates & (np.abs(torques) > tmax).any(axis=1))
            v_new = v + h * a
            x = x + c * (v + v_new)
            v = v_new
            r = r + dr
            if speed is not None:
                np.maximum(speed, np.abs(v[:, av]), out=speed)
        done = members[ok]
        if speed is not None:
            self.dq_peak[done], self.peaked[done] = speed[ok], True
        self.x[done], self.v[done] = x[ok], v[ok]
        self.x_ref[done] = self.x_ref[done] + (count * h) * v_ref[ok]
        self.tau_arm[done] = torques[ok][:, av]
        self.saturated[done] = False
        self.in_contact[done] = False
        return ok

    def _alone(self, b: int, dq_cmd: np.ndarray, M_ii: np.ndarray) -> None:
        """Member ``b``'s period by its own simulator, from the state at its start."""
        s = self.sims[b]
        s.x, s.v, s.x_ref = self.x[b].copy(), self.v[b].copy(), self.x_ref[b].copy()
        s.steps = int(self.steps[b])
        s.step(dq_cmd, M_ii)
        self.x[b], self.v[b], self.x_ref[b] = s.x, s.v, s.x_ref
        self.v_ref[b], self.tau_ff[b] = s.v_ref, s.tau_ff
        self.tau_arm[b] = s.tau_arm
        self.saturated[b] = s.saturated
        self.in_contact[b] = s.in_contact
        if s.dq_peak is not None:
            self.dq_peak[b], self.peaked[b] = s.dq_peak, True


def _aba(sims, ok, x, v, tau, out) -> None:
    """``pin.aba`` of each member still on the fast path, on its simulator's model copy
    (the armature of this period set)."""
    for j in ok.nonzero()[0].tolist():
        s = sims[j]
        out[j] = pin.aba(s._implicit_model, s._implicit_data, x[j], v[j], tau[j])
