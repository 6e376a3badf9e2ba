r"""The simulator's sub-steps from its modes (:mod:`trep_pin.step_rule`), a mixin of
:class:`~trep_pin.simulation.Simulator`: ``substeps="auto"``, the warnings of a step
too coarse for the base or unstable for the servo, and the finer step of a period in
which a servo torque is held at its effort limit.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .equilibrium import equilibrium_stiffness
from .kinematics import mass_matrix
from .step_rule import (
    AUTO_BASE,
    AUTO_MAX_SUBSTEPS,
    AUTO_STIFFNESS,
    HELD_STIFFNESS,
    base_modes,
    substeps_for,
)

__all__ = ["EXPLICIT_LIMIT", "StepSizes"]

#: Stability limits of :meth:`StepSizes.servo_stiffness` for the explicit integrators
#: (real negative eigenvalues: forward Euler 2, classical RK4 about 2.785).
EXPLICIT_LIMIT = {"semi_implicit_euler": 2.0, "rk4": 2.785}


class StepSizes:
    """The sub-step rules of the simulator (a mixin: it uses the simulator's state)."""

    def base_modes(self) -> tuple[float, float]:
        r"""The base's stiffest mode :math:`\omega_b` [rad/s] (spring and gravity) and its damper's
        rate [1/s], the arm free, at the current state (:func:`~trep_pin.step_rule.base_modes`)."""
        M = mass_matrix(self.model, self.data, self.x)
        K = equilibrium_stiffness(self.robot, self.xi, self.q)
        return base_modes(M, self.robot.base_v, K, self.robot.D_b)

    def _auto_substeps(self) -> int:
        """``substeps="auto"``: the servo's and the base's modes resolved
        (:mod:`trep_pin.step_rule`), at most :data:`AUTO_MAX_SUBSTEPS`, which warns."""
        T = self.control_period
        omega, rate = self.base_modes()
        if self.servo is not None:  # the servo's lambda_max [1/s], at one sub-step per period
            self.h = T
            rate = max(rate, self.servo_stiffness() / T)
        need, what = substeps_for(T, rate, omega, AUTO_STIFFNESS[self.integrator], AUTO_BASE)
        if need > AUTO_MAX_SUBSTEPS:
            warnings.warn(
                f"substeps 'auto': {what} {need} sub-steps of the {T:g} s control period, "
                f"more than the {AUTO_MAX_SUBSTEPS} 'auto' takes: the run takes "
                f"{AUTO_MAX_SUBSTEPS} and may not be converged; set simulation.substeps, or "
                "check it (--check-convergence)",
                stacklevel=3,
            )
        return min(need, AUTO_MAX_SUBSTEPS)

    def _warn_coarse_for_base(self) -> None:
        omega = self.base_modes()[0]
        need = substeps_for(self.control_period, 0.0, omega, 1.0, AUTO_BASE)[0]
        warnings.warn(
            f"substeps {self.substeps}: the base spring's mode (up to {omega:.4g} rad/s with "
            f"the arm free) takes h * omega = {self.h * omega:.3g} per sub-step, past "
            f"{AUTO_BASE}: {need} sub-steps resolve it (substeps: auto)",
            stacklevel=3,
        )

    def servo_stiffness(self) -> float:
        r""":math:`h\,\lambda_{max}(M^{-1}K_d)` at the current state: the explicit servo step's
        stability number (semi-implicit Euler needs it below 2, RK4 below 2.8)."""
        M = mass_matrix(self.model, self.data, self.x)
        kd = np.zeros(self.model.nv)
        kd[self._av] = self.servo.gain_factors()[1] * M.diagonal()[self._av]
        # the eigenvalues of M^-1 K_d are those of K_d^1/2 M^-1 K_d^1/2 (symmetric)
        s = np.sqrt(kd)
        return float(self.h * np.linalg.eigvalsh(s[:, None] * np.linalg.inv(M) * s).max())

    def _warn_if_unstable(self) -> None:
        number, limit = self.servo_stiffness(), EXPLICIT_LIMIT[self.integrator]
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

    def _held_count(self) -> int:
        r"""The sub-steps of a period in which a servo torque is held at its effort limit:
        :math:`h\,\lambda_{max}(M^{-1}K_d) \le` :data:`~trep_pin.step_rule.HELD_STIFFNESS`
        at the current state, never fewer than ``substeps``, at most
        :data:`~trep_pin.step_rule.AUTO_MAX_SUBSTEPS`; 0 for a servo that does not clip and
        for the explicit integrators (their servo is explicit anyway, resolved by ``auto``)."""
        if self.servo is None or not self._saturates or self.integrator in EXPLICIT_LIMIT:
            return 0
        rate = self.servo_stiffness() / self.h  # lambda_max [1/s]
        need = substeps_for(self.control_period, rate, 0.0, HELD_STIFFNESS, AUTO_BASE)[0]
        return max(self.substeps, min(need, AUTO_MAX_SUBSTEPS))
