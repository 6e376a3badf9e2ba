"""The end stops' contact state of :class:`~trep_pin.simulation.Simulator`: where the
stops are, whether a joint is at one or near one, and the stops' gains.

A mixin: it reads the simulator's state (``x``, ``v``, the control period, the
arm's coordinates ``_av``, the diagonal inertia ``_M_ii``) and sets the arrays
the integrators (:mod:`trep_pin.integrators`) use.  The stops themselves, their
bandwidth and damping, are :class:`~trep_pin.servo.EndStops`.
"""

from __future__ import annotations

import math

import numpy as np


class StopContacts:
    """End-stop bookkeeping of the simulator (see the module)."""

    def _init_stops(self) -> None:
        """The end stops at the arm joints' finite position limits, and the one cheap test
        of contact: ``|x - mid| > half``."""
        r, nv, av = self.robot, self.model.nv, self._av
        self._lower = np.full(nv, -np.inf)
        self._upper = np.full(nv, np.inf)
        if self.end_stops is not None:
            self._lower[av] = r.q_min
            self._upper[av] = r.q_max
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
        self._mid_arm, self._half_arm = self._mid[av], self._half[av]
        self._lower_arm, self._upper_arm = self._lower[av], self._upper[av]
        self._no_stop = np.zeros(nv)
        self._no_stop.flags.writeable = False
        self._no_joint = np.zeros(nv, dtype=bool)
        self._no_joint.flags.writeable = False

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

    def _stop_gains(self) -> None:
        r"""The end stops' gains :math:`K_c = M_{ii}\omega_c^2`, :math:`D_c` for this period."""
        if self.end_stops is not None and self._has_stops:
            c_p, c_d = self.end_stops.gain_factors()
            self._kc[self._av] = c_p * self._M_ii
            self._dc[self._av] = c_d * self._M_ii

    def _contact(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Which coordinates are past a stop, and the limit each is past."""
        if not self._has_stops:
            return np.zeros(x.shape[0], dtype=bool), np.zeros(x.shape[0])
        over, under = x > self._upper, x < self._lower
        contact = over | under
        return contact, np.where(over, self._upper, np.where(under, self._lower, 0.0))
