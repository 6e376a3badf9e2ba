r"""How fine the physics step must be: the stiffest modes against the inertia.

Two kinds of mode set the sub-steps of a control period of length :math:`T`
(``substeps="auto"`` of :class:`~trep_pin.simulation.Simulator`, and the
reference of :mod:`trep_pin.convergence`):

* the *rates* of the damped modes: the servo's, :math:`\lambda_{max}(M^{-1}K_d)`
  (its gains scale with :math:`M_{ii}` only, so against the arm's full inertia
  it is far stiffer than its bandwidth), and the base damper's,
  :math:`\lambda_{max}(M^{-1}D)`; :math:`h\lambda \le z` with :math:`z` of
  :data:`AUTO_STIFFNESS` (8 for the A-stable implicit steps, for accuracy only;
  half the stability limit for the explicit ones);
* the *frequency* of the base spring's mode, :math:`\omega_b^2 =
  \lambda_{max}(M^{-1}K)` with the arm free (:math:`K` the spring's
  stiffness and gravity's, :math:`K_b + \partial g_b/\partial\xi`: a hanging
  arm stiffens a tilting base, an upright one softens it) (the bound of the mode's
  frequency, whatever the servo: held, it is lower): :math:`h\omega_b \le`
  :data:`AUTO_BASE` = 0.25, a frequency error of 0.5 % for the midpoint
  step.  A base stiff enough to need more than one sub-step of 1 ms is past
  4.2·10⁴ N/m on TREP-R (its own: 191 N/m); every shipped robot's base takes one.

In the implicit steps a period in which a servo torque is held at its
effort limit takes the servo's rate to :data:`HELD_STIFFNESS` per sub-step:
the held torque is a constant, the implicit step's damping of that joint
gone, and at the coarse step the joints chatter between their limits.  The simulator runs
such a period again at that step (the first pass is how it knows).

A mode above the control rate's Nyquist frequency, :math:`\omega_b T > \pi`
with the arm held, is not one the controller can act on, nor one the
recorded rows (one per period) resolve: :mod:`trep_pin.validity` says so
(``base_unresolved``).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "AUTO_BASE",
    "AUTO_MAX_SUBSTEPS",
    "AUTO_STIFFNESS",
    "HELD_STIFFNESS",
    "base_modes",
    "substeps_for",
]

#: The damped modes' rate per sub-step, h * lambda_max, at most this: 8 for the implicit steps
#: (A-stable: for accuracy only; every shipped recipe's figures then agree with RK4's converged
#: ones within 0.3 %, the xArm7's orientation error within 2 %), half the stability limit for
#: the explicit ones.
AUTO_STIFFNESS = {"verlet": 8.0, "implicit_servo": 8.0, "semi_implicit_euler": 1.0, "rk4": 1.4}
#: The base spring's mode per sub-step, h * omega_b, at most this.
AUTO_BASE = 0.25
#: The servo's rate per sub-step, h * lambda_max, at most this in a control period in which a
#: servo torque is held at its effort limit (the period is run again at that step): the held
#: torque is explicit, and TREP-R's servo at its default 1 ms step (h lambda = 2.7) chattered
#: between the limits, its joint speeds 2.5 rad/s off the converged ones (0.39 at 4 sub-steps,
#: 0.006 at 8; 0.25 is 11); the Panda's at 1 ms (7.7) 1.2 rad/s off, 0.004 at 0.25 (31).
HELD_STIFFNESS = 0.25
#: ``substeps="auto"`` never chooses more than this.
AUTO_MAX_SUBSTEPS = 64


def base_modes(M: np.ndarray, bv, K_b: np.ndarray, D_b: np.ndarray) -> tuple[float, float]:
    r"""The base's stiffest mode with the arm free: :math:`\omega_b` [rad/s] of its spring
    and the rate :math:`\lambda_{max}(M^{-1}D)` [1/s] of its damper.

    With the stiffness and damping on the base coordinates ``bv`` only, the
    eigenvalues of :math:`M^{-1}K` are those of :math:`(M^{-1})_{bb}K_b` (the
    inverse of the base's inertia with the arm free, its Schur complement).
    """
    W = np.linalg.inv(M)[np.ix_(bv, bv)]
    omega2 = float(np.linalg.eigvals(W @ K_b).real.max())
    rate = float(np.linalg.eigvals(W @ D_b).real.max())
    return math.sqrt(max(omega2, 0.0)), max(rate, 0.0)


def substeps_for(T: float, rate: float, omega: float, z: float, base: float) -> tuple[int, str]:
    """The sub-steps of a period ``T`` that bring ``h * rate`` to ``z`` and ``h * omega`` to
    ``base`` at most (uncapped), and which of the two asks them, with its verb ("" if one
    sub-step does)."""
    by_rate = math.ceil(T * rate / z - 1e-9)
    by_base = math.ceil(T * omega / base - 1e-9)
    need = max(1, by_rate, by_base)
    if need == 1:
        return 1, ""
    return need, (
        "the base spring's mode asks" if by_base >= by_rate else "the servo's stiffness asks"
    )
