r"""The arm joints' velocity servo and the mechanical end stops behind it.

**Servo.**  Each arm joint is in velocity-control mode: a PI velocity servo,
equivalently a PD loop on the integral :math:`q_c` of the command,

.. math:: \tau_i = M_{ii}\,\big(\omega_s^2 (q_{c,i} - q_i)
          + 2\zeta_s\omega_s(\dot q_{c,i} - \dot q_i)\big) + g_i,
          \qquad \dot q_{c,i} = \mathrm{sat}(\dot q_{cmd,i}),

with :math:`M_{ii}` the joint's diagonal inertia and :math:`g_i` the gravity
feed-forward (both updated every control period), the command saturated at
the URDF velocity limit and the torque at the URDF effort limit.  Two guards
keep the integral :math:`q_c` honest, as servo drives do:

* **software position limits**: :math:`q_c` never leaves the joint's URDF
  position range; within a control period :math:`T` the command is cut to
  :math:`(q_{min} - q_c)/T \le \dot q_c \le (q_{max} - q_c)/T`
  (:meth:`Servo.reference_rate`), so the servo never pushes a joint into its
  end stop;
* **anti-windup** (back-calculation): while a joint's torque is saturated,
  :math:`q_c` is held within :math:`q \pm \tau_{max}/k_p`, the error at which
  the proportional term alone reaches the limit (:meth:`Servo.unwind`).
  Without it :math:`q_c - q` grows for as long as the joint cannot follow,
  and the joint overshoots when the saturation ends.

**End stops.**  Behind the software limits each arm joint with a finite URDF
position limit has a mechanical stop (:class:`EndStops`): a stiff, damped,
unilateral contact,

.. math:: \tau_{c,i} = -k_{c,i}\,(q_i - q_{max,i}) - d_{c,i}\,\dot q_i
          \quad (q_i > q_{max,i}),\qquad
          k_{c,i} = M_{ii}\,\omega_c^2,\quad d_{c,i} = 2\zeta_c\omega_c M_{ii},

(likewise below :math:`q_{min}`), which only pushes the joint back (a
torque that would pull it into the stop is cut to zero).  With the defaults
(:math:`\omega_c = 1000` rad/s, :math:`\zeta_c = 1`) a joint pressed into
its stop by its full effort :math:`\tau_{max}` passes the limit by
:math:`\tau_{max}/k_c` (:meth:`EndStops.penetration`; 4e-5 rad on TREP-R's
joint 1), and an impact loses its energy in a critically damped contact of
a few milliseconds.  The stop is a physical force: the simulator integrates
it implicitly with the servo and accounts its work (:mod:`trep_pin.simulation`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .exceptions import SimulationError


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
        for key, value in (("bandwidth", self.bandwidth), ("damping_ratio", self.damping_ratio)):
            if not (value > 0.0 and math.isfinite(value)):
                raise SimulationError(f"servo {key}: expected a finite number > 0, got {value}")

    def gain_factors(self) -> tuple[float, float]:
        r""":math:`(\omega_s^2,\; 2\zeta_s\omega_s)`: the gains are these times :math:`M_{ii}`."""
        w = self.bandwidth
        return w * w, 2.0 * self.damping_ratio * w

    @staticmethod
    def reference_rate(
        dq_cmd: np.ndarray, q_c: np.ndarray, lower: np.ndarray, upper: np.ndarray, period: float
    ) -> np.ndarray:
        r"""The rate the integral :math:`q_c` moves at over one control period.

        The command, already saturated at the velocity limit, is cut so that
        :math:`q_c` stays in :math:`[q_{min}, q_{max}]` at the end of the
        period: :math:`(q_{min} - q_c)/T \le \dot q_c \le (q_{max} - q_c)/T`.
        Joints without limits (``inf``) are not cut.
        """
        with np.errstate(invalid="ignore"):  # inf - inf cannot happen: q_c is finite
            lo = (lower - q_c) / period
            hi = (upper - q_c) / period
        return np.minimum(np.maximum(dq_cmd, np.minimum(lo, 0.0)), np.maximum(hi, 0.0))

    @staticmethod
    def unwind(
        q_c: np.ndarray, q: np.ndarray, saturated: np.ndarray, kp: np.ndarray, tau_max: np.ndarray
    ) -> np.ndarray:
        r"""Anti-windup: :math:`q_c` within :math:`q \pm \tau_{max}/k_p` where ``saturated``."""
        if not np.count_nonzero(saturated):
            return q_c
        gain = kp > 0.0
        band = tau_max / np.where(gain, kp, 1.0)
        clipped = np.minimum(np.maximum(q_c, q - band), q + band)
        return np.where(saturated & gain, clipped, q_c)


@dataclass(frozen=True)
class EndStops:
    """Mechanical end stops at the arm joints' URDF position limits (see the module docstring).

    Attributes:
        bandwidth: :math:`\\omega_c` [rad/s]; the contact stiffness is
            :math:`M_{ii}\\omega_c^2`.
        damping_ratio: :math:`\\zeta_c` [-].
    """

    bandwidth: float = 1000.0
    damping_ratio: float = 1.0

    def __post_init__(self):
        if not (self.bandwidth > 0.0 and math.isfinite(self.bandwidth)):
            raise SimulationError(
                f"end stops bandwidth: expected a finite number > 0 rad/s, got {self.bandwidth}"
            )
        if not (self.damping_ratio >= 0.0 and math.isfinite(self.damping_ratio)):
            raise SimulationError(
                f"end stops damping_ratio: expected a finite number >= 0, got {self.damping_ratio}"
            )

    def gain_factors(self) -> tuple[float, float]:
        r""":math:`(\omega_c^2,\; 2\zeta_c\omega_c)`: the gains are these times :math:`M_{ii}`."""
        w = self.bandwidth
        return w * w, 2.0 * self.damping_ratio * w

    def penetration(self, M_ii: np.ndarray, tau_max: np.ndarray) -> np.ndarray:
        r"""How far a joint pressed by ``tau_max`` passes its limit: :math:`\tau_{max}/k_c` [rad or m]."""
        return np.asarray(tau_max, float) / (np.asarray(M_ii, float) * self.bandwidth**2)
