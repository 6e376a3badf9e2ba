r"""Is a run converged?  Its figures against a reference integration.

A run's summary figures are worth citing only if they do not move with the
integration step.  :func:`reference_simulator` builds the reference for a
run's simulator: classical RK4 (an independent scheme: agreement is not two
copies of one error) with at least 4x the run's sub-steps, and enough of them
that the servo's and the base's stiffest modes are resolved,
:math:`h\,\lambda_{max}(M^{-1}K_d) \le 0.25` and :math:`h\,\omega_b \le 0.25`
at the start (the servo gains
scale with :math:`M_{ii}` only, so against a real arm's full inertia the
servo is far stiffer than its bandwidth; RK4 at 8 sub-steps of 1 ms is 12 %
off on the Panda's circle where 32 agree with the default step to 0.01 %).
:func:`compare_summaries` sets the run's figures beside the reference's and
says which differ beyond their tolerance (:class:`ConvergenceTolerances`):

=====================  ========  ==========================================
figure                 default   why
=====================  ========  ==========================================
``max_abs_xi``         2 %       the largest base deflection
``max_e_track``        2 %       the largest position tracking error
``max_e_rot``          2 %       the largest orientation error (pose tasks)
``rms_e_track``        5 %       the RMS position error over the run (and
``rms_e_rot``                    orientation error): a run whose error moves
                                 with the step between its peaks
``rms_xi_last_2s``     10 %      the late RMS deflection: small, the end of
                                 a decay, so more sensitive
``max_abs_dq_cmd``     2 %       the largest joint speed commanded: a spike
                                 near a singularity that one step makes and
                                 another not
``det_Jvs_sign_changes``  10 %   the crossings of the algorithmic
                                 singularity: a count, so any difference
                                 below 10 crossings (3 against 4) is one
``t_end``              2 %       when a run that stopped, stopped
=====================  ========  ==========================================

Differences below ``floor`` (1 nm or 1 nrad in absolute terms) count as
equal: a late RMS of a few nanometres is rounding, not physics.  A run
whose status differs from the reference's (one diverged, the other not) is
not converged whatever its figures.  ``trep-pin run --check-convergence``
(or ``validity.convergence.check: true`` in a recipe) runs the reference and
adds the ``not_converged`` warning (:mod:`trep_pin.validity`) to the
summary when a figure is past its tolerance.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from .exceptions import TrepPinError
from .simulation import Simulator
from .step_rule import substeps_for
from .validity import RunWarning

__all__ = [
    "CHECKED_STATUSES",
    "COMPARED_WARNINGS",
    "ConvergenceReport",
    "ConvergenceTolerances",
    "compare_summaries",
    "convergence_state",
    "reference_simulator",
]

#: The statuses of the runs a convergence check compares: a run (and its reference) that ran
#: to its end or to a divergence; a failed or interrupted one has nothing to compare.
CHECKED_STATUSES = ("completed", "diverged")
#: The servo's stiffest mode per reference RK4 step, h * max eig(M^-1 K_d), and the base
#: spring's, h * omega_b (:mod:`trep_pin.step_rule`).
REFERENCE_STIFFNESS = 0.25
#: Sub-steps of the reference, at least this many times the run's.
REFERENCE_FACTOR = 4
#: The warnings a convergence check compares: a run's label must not move with the step.
COMPARED_WARNINGS = (
    "tracking_lost",
    "joint_limit",
    "command_saturated",
    "speed_exceeded",
    "torque_saturated",
)


@dataclass(frozen=True)
class ConvergenceTolerances:
    """Relative tolerances of the figures compared (recipe ``validity.convergence``)."""

    max_abs_xi: float = 0.02
    max_e_track: float = 0.02
    max_e_rot: float = 0.02
    rms_e_track: float = 0.05
    rms_e_rot: float = 0.05
    rms_xi_last_2s: float = 0.10
    max_abs_dq_cmd: float = 0.02
    det_Jvs_sign_changes: float = 0.10
    t_end: float = 0.02
    floor: float = 1e-9

    def __post_init__(self):
        for key, value in asdict(self).items():
            if not (isinstance(value, (int, float)) and value > 0 and math.isfinite(value)):
                raise TrepPinError(
                    f"convergence tolerance {key}: expected a finite number > 0, got {value!r}"
                )

    def figures(self) -> dict[str, float]:
        """Figure name -> relative tolerance (``floor`` left out)."""
        return {k: v for k, v in asdict(self).items() if k != "floor"}


@dataclass(frozen=True)
class ConvergenceReport:
    """A run's figures against the reference's.

    Attributes:
        reference: The reference simulator (its ``repr``).
        figures: Figure name -> ``{"run", "reference", "relative", "tolerance",
            "converged"}``, for the figures both runs have.
        status: The run's and the reference's status.
        reason: Why the check was not made, when the reference run did not
            run to its end (``interrupted`` by Ctrl-C or SIGTERM, or
            ``failed``: an error of its code); empty otherwise.
        warnings: The warning codes of :data:`COMPARED_WARNINGS` that one run
            has and the other has not: code -> ``{"run": bool, "reference": bool}``
            (a label that moves with the step: a run clean where its reference
            saturates its torque is not converged).
    """

    reference: str
    figures: dict
    status: tuple[str, str]
    reason: str = ""
    warnings: dict = field(default_factory=dict)

    @property
    def checked(self) -> bool:
        """Whether the reference ran to its end (completed or diverged), so that there was
        something to compare."""
        return self.status[1] in CHECKED_STATUSES

    @property
    def converged(self) -> bool | None:
        """Whether the run's figures are those of the reference; None: not checked."""
        if not self.checked:
            return None
        return (
            self.status[0] == self.status[1]
            and not self.warnings
            and all(f["converged"] for f in self.figures.values())
        )

    def warning(self) -> RunWarning | None:
        """``not_converged`` with the figures past their tolerance, or None (converged,
        or not checked)."""
        if self.converged is not False:
            return None
        bad = {k: f for k, f in self.figures.items() if not f["converged"]}
        parts = [
            f"{k} {f['run']:.4g} against {f['reference']:.4g} ({100 * f['relative']:+.1f} %, "
            f"tolerance {100 * f['tolerance']:g} %)"
            for k, f in bad.items()
        ]
        for code, has in self.warnings.items():
            run, ref = ("warns" if has[k] else "does not" for k in ("run", "reference"))
            parts.append(f"{code}: the run {run}, the reference {ref}")
        if self.status[0] != self.status[1]:
            parts.insert(0, f"the run {self.status[0]}, the reference {self.status[1]}")
        return RunWarning(
            "not_converged",
            "figures move with the integration step: " + "; ".join(parts) + f" ({self.reference})",
            {"reference": self.reference, "figures": bad, "status": list(self.status),
             "warnings": self.warnings},
        )  # fmt: skip

    def to_dict(self) -> dict:
        """As ``summary.json`` holds it; ``reason`` only for a check not made."""
        out = {
            "reference": self.reference,
            "converged": self.converged,
            "status": list(self.status),
            "figures": self.figures,
            "warnings": self.warnings,
        }
        if not self.checked:
            out["reason"] = self.reason
        return out


def reference_simulator(sim: Simulator) -> Simulator:
    """RK4 with at least 4x ``sim``'s sub-steps and the servo resolved (module docstring).

    The stiffness is measured at ``sim``'s current state: call it after
    ``sim.reset`` at the run's start.
    """
    substeps = REFERENCE_FACTOR * sim.substeps
    T = sim.control_period
    omega, rate = sim.base_modes()
    if sim.servo is not None:
        rate = max(rate, sim.servo_stiffness() / sim.h)  # the servo's lambda_max [1/s]
    need = substeps_for(T, rate, omega, REFERENCE_STIFFNESS, REFERENCE_STIFFNESS)[0]
    substeps = max(substeps, need)
    return Simulator(
        sim.robot,
        sim.control_period,
        substeps,
        "rk4",
        sim.servo,
        end_stops=sim.end_stops,
    )


def compare_summaries(
    run: dict, reference: dict, tolerances: ConvergenceTolerances | None = None, name: str = ""
) -> ConvergenceReport:
    """The figures of ``run`` against those of ``reference`` (two summaries).

    A figure missing or not finite in both is skipped; in one only, it does
    not converge.  ``t_end`` is compared only where a run stopped early.  Where
    both give their ``warnings`` (codes), those of :data:`COMPARED_WARNINGS`
    one has and the other has not do not converge either.
    """
    tol = tolerances or ConvergenceTolerances()
    figures = {}
    stopped = run.get("status") != "completed" or reference.get("status") != "completed"
    for key, rel_tol in tol.figures().items():
        if key == "t_end" and not stopped:
            continue
        a, b = run.get(key), reference.get(key)
        fa = isinstance(a, (int, float)) and math.isfinite(a)
        fb = isinstance(b, (int, float)) and math.isfinite(b)
        if not fa and not fb:
            continue
        if fa and fb:
            diff = abs(a - b)
            relative = (a - b) / abs(b) if b else (0.0 if a == b else math.inf)
            ok = diff <= tol.floor or abs(relative) <= rel_tol
        else:
            relative, ok = math.inf, False
        figures[key] = {
            "run": float(a) if fa else None,
            "reference": float(b) if fb else None,
            "relative": relative,
            "tolerance": rel_tol,
            "converged": bool(ok),
        }
    differ = {}
    if "warnings" in run and "warnings" in reference:
        for code in COMPARED_WARNINGS:
            has = {"run": code in run["warnings"], "reference": code in reference["warnings"]}
            if has["run"] != has["reference"]:
                differ[code] = has
    status = (run.get("status", ""), reference.get("status", ""))
    return ConvergenceReport(name, figures, status, warnings=differ)


def convergence_state(check: dict | None) -> str:
    """How a run stands on convergence, from its summary's ``convergence`` (``None``: no
    check was asked for): ``converged``, ``not converged``, ``convergence not checked``, or
    ``convergence not checked (<why>)`` for a check asked for and not made."""
    if check is None:
        return "convergence not checked"
    if check["converged"] is None:
        return f"convergence not checked ({check.get('reason', '')})"
    return "converged" if check["converged"] else "not converged"
