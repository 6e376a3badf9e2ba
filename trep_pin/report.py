r"""The paper, reproduced: ``trep-pin report [--out DIR]``.

Runs Exp. 1 and Exp. 2 and the other resolvers on the TREP-R circle, measures
the base's free vibration, draws equivalents of Figs. 2, 6 and 7, and writes
``report.md``: each of the paper's claims beside what the simulation
measured, the numeric criteria it is scored by, and a verdict computed from
them.

**Verdicts.**  Each claim is a list of :class:`Check`: a measured figure
against a named threshold of :class:`Criteria`.  Some checks are *gates*
(the run stays bounded, as the paper's did): a failed gate makes the claim
``differs``.  Otherwise the other checks decide: all met, ``agrees``; some,
``partly``; none, ``differs``.

**Windows.**  Deflections are :math:`|\Delta\xi|` (norm over the base
coordinates, from the static equilibrium).  *Initially* is
:math:`t < t_{start}`; *near the kinematic singularity* is
:math:`|t - t_{ks}| \le t_{near}`, :math:`t_{ks}` the time of the minimum of
:math:`\det JJ^T` on the circle (:math:`t \le` the path's duration) of that
run.  *Late* is the last :math:`t_{late}` seconds of the circle that every
run compared has: :math:`[T - t_{late}, T]`, :math:`T` the end of the circle
or the earliest end of those runs, whichever comes first (a run that
stopped early shortens the window of both, and the report says so).

**Criteria** (:data:`CRITERIA`, the table in ``report.md``):

==================  ==========  ===============================================
name                value       meaning
==================  ==========  ===============================================
``t_start``         0.5 s       "initially": :math:`t < t_{start}`
``t_near``          0.5 s       "near the kinematic singularity": within
                                :math:`t_{near}` of :math:`t_{ks}`
``t_late``          2 s         length of the late window
``slight``          0.5         "initially only slight" (and "significant
                                near the singularity"): the start's peak at
                                most ``slight`` x the near-singularity peak
``as_exp1``         0.5         "as in the first experiment": the peak near
                                the singularity at least ``as_exp1`` x Exp. 1's
``not_suppressed``  0.5         "not suppressed": late RMS at least this x
                                the RMS near the singularity
``decayed``         0.5         "thereafter suppressed": late RMS at most this
                                x the RMS near the singularity
``suppressed``      0.1         "suppresses the vibration": late RMS at most
                                this x Exp. 1's, same window
``crossing_time``   0.02 s      "changes sign at 2 ms": first sign change of
                                :math:`\det J_{vs}` within this of 2 ms
``as_near``         1e-5 kg m³  "J_vs singular": :math:`|\det J_{vs}|` below
``blowup``          10          "destabilises": the joint speed the law asks for
                                above this x the servo's velocity limit
``tracking``        0.05        "ensures path tracking": tracking error below
                                this x the circle's radius (above it: lost)
``omega_tol``       0.005       natural frequency within this of the paper's
``zeta_tol``        0.05        damping ratio within this of the paper's
==================  ==========  ===============================================

Each claim is a function of trajectories (:func:`exp1_vibrations`,
:func:`exp1_not_suppressed`, :func:`exp2_near_singularity`,
:func:`exp2_suppressed`, :func:`exp2_crossing`, :func:`constant_suppresses`,
:func:`exact_destabilises`, :func:`path_tracking`) or of the measured free
vibration (:func:`free_vibration`); :func:`paper_claims` evaluates them all on
the report's runs.

The report folder is written whole (:class:`~trep_pin.folders.OutputFolder`,
marker ``.trep-pin-report``): an earlier report is replaced only once the new
one is complete; an interrupted or failed report leaves it as it was.

"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from .exceptions import TrepPinError
from .folders import REPORT_MARKER, OutputFolder
from .job import JobResult, run_recipe
from .metrics import sign_changes
from .modal import damped_oscillation, free_response
from .recipe import load_recipe
from .rollout import sign_changes as sign_change_times
from .signals import Stop, deferred, exit_status
from .trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[1]
#: The recipes of the report, by role.
RECIPES = {
    "exp1": "trep_r_pinv",
    "exp2": "trep_r_pinv_sc",
    "constant": "trep_r_pinv_sc_constant",
    "exact": "trep_r_exact",
    "qp": "trep_r_qp",
}
PAPER_OMEGA, PAPER_ZETA = 12.66, 0.011  # [rad/s], [-]
PAPER_CROSSING = 0.002  # [s], "det J_vs changes sign at 2 ms"
#: The verdicts, from best to worst.
VERDICTS = ("agrees", "partly", "differs")


def _c(value: float, unit: str, meaning: str):
    return field(default=value, metadata={"unit": unit, "meaning": meaning})


@dataclass(frozen=True)
class Criteria:
    """The named thresholds the claims are scored by (see the module's table)."""

    t_start: float = _c(0.5, "s", '"initially": t < t_start')
    t_near: float = _c(
        0.5, "s", '"near the kinematic singularity": within t_near of the minimum of det JJᵀ'
    )
    t_late: float = _c(2.0, "s", "length of the late window, the same in every run compared")
    slight: float = _c(
        0.5, "-", '"initially only slight": the start\'s peak at most slight × the peak near '
        "the singularity (the same test reads \"significant near the singularity\")",
    )  # fmt: skip
    as_exp1: float = _c(
        0.5, "-", '"as in the first experiment": the peak near the singularity at least '
        "as_exp1 × Exp. 1's",
    )  # fmt: skip
    not_suppressed: float = _c(
        0.5, "-", '"not suppressed": late RMS at least not_suppressed × the RMS near the '
        "singularity",
    )  # fmt: skip
    decayed: float = _c(
        0.5, "-", '"thereafter suppressed": late RMS at most decayed × the RMS near the '
        "singularity",
    )  # fmt: skip
    suppressed: float = _c(
        0.1, "-", '"suppresses the vibration": late RMS at most suppressed × Exp. 1\'s over the '
        "same window",
    )  # fmt: skip
    crossing_time: float = _c(
        0.02, "s", '"det J_vs changes sign at 2 ms": the first sign change within crossing_time '
        "of 2 ms",
    )  # fmt: skip
    as_near: float = _c(1e-5, "kg m³", '"J_vs singular": |det J_vs| below as_near')
    blowup: float = _c(
        10.0, "-", '"destabilises": the joint speed the law asks for (before the joint-limit '
        "guard) above blowup × the servo's velocity limit",
    )  # fmt: skip
    tracking: float = _c(
        0.05, "-", '"ensures path tracking": tracking error below tracking × the circle\'s '
        "radius (above it: tracking lost)",
    )  # fmt: skip
    omega_tol: float = _c(0.005, "-", "natural frequency within omega_tol of the paper's")
    zeta_tol: float = _c(0.05, "-", "damping ratio within zeta_tol of the paper's")

    def table(self) -> str:
        """The criteria as a markdown table: name, value, meaning."""
        lines = ["| criterion | value | meaning |", "|---|---|---|"]
        for f in fields(self):
            unit = f.metadata["unit"]
            value = f"{getattr(self, f.name):g}" + ("" if unit == "-" else f" {unit}")
            lines.append(f"| `{f.name}` | {value} | {f.metadata['meaning']} |")
        return "\n".join(lines)


#: The criteria of the report.
CRITERIA = Criteria()


@dataclass(frozen=True)
class Check:
    """One criterion of a claim, evaluated.

    Attributes:
        criterion: The criterion in words, with its threshold.
        measured: The figures it was decided on.
        passed: Whether the measurement meets it (``False`` when the data lack the window).
        gate: A check whose failure alone makes the claim differ (the run stays bounded).
    """

    criterion: str
    measured: str
    passed: bool
    gate: bool = False

    def __str__(self) -> str:
        return f"{'✓' if self.passed else '✗'} {self.criterion}: {self.measured}"


def verdict_of(checks: tuple[Check, ...] | list[Check]) -> str:
    """``differs`` if a gate fails, else ``agrees`` / ``partly`` / ``differs`` as all / some /
    none of the other checks pass (``agrees`` when there are only gates, all passed)."""
    if not checks:
        raise TrepPinError("a claim needs at least one check")
    if any(c.gate and not c.passed for c in checks):
        return "differs"
    scored = [c.passed for c in checks if not c.gate]
    if all(scored):
        return "agrees"
    return "partly" if any(scored) else "differs"


#: What a report folder holds (one written before it had a marker holds only these).
REPORT_FILES = frozenset(
    {
        "report.md",
        "fig2_singularities.png",
        "fig2_start.png",
        "fig2_singularities.csv",
        "fig6_pinv.png",
        "fig7_pinv_sc.png",
        "all_resolvers.png",
        "runs",
    }
)


@dataclass(frozen=True)
class Claim:
    """One statement of the paper, what the simulation measured, and its checks."""

    source: str
    claim: str
    measured: str
    checks: tuple[Check, ...]

    @property
    def verdict(self) -> str:
        return verdict_of(self.checks)


# --------------------------------------------------------------- measurements
def deflection(tr: Trajectory) -> np.ndarray:
    """:math:`|\\Delta\\xi|` per row [m or rad]."""
    return np.linalg.norm(tr.dxi, axis=1)


def _mask(tr: Trajectory, a: float, b: float) -> np.ndarray:
    return (tr.t >= a - 1e-9) & (tr.t <= b + 1e-9)


def peak(tr: Trajectory, a: float, b: float) -> tuple[float, float]:
    """Largest :math:`|\\Delta\\xi|` for ``a <= t <= b`` and its time; nan when no row is there."""
    m = _mask(tr, a, b) & np.isfinite(tr.t)
    if not m.any():
        return math.nan, math.nan
    d = deflection(tr)[m]
    i = int(np.argmax(d))
    return float(d[i]), float(tr.t[m][i])


def rms(tr: Trajectory, a: float, b: float) -> float:
    """RMS of :math:`|\\Delta\\xi|` for ``a <= t <= b``; nan when no row is there."""
    d = deflection(tr)[_mask(tr, a, b)]
    return float(np.sqrt(np.mean(d * d))) if d.size else math.nan


def ks_time(tr: Trajectory, path_end: float) -> float:
    """Time of the closest approach to the kinematic singularity: the minimum of det JJᵀ."""
    m = (tr.t <= path_end + 1e-9) & np.isfinite(tr.det_JJt)
    if not m.any():
        return math.nan
    return float(tr.t[m][np.argmin(tr.det_JJt[m])])


def t_end(tr: Trajectory) -> float:
    return float(tr.t[-1]) if tr.t.size else 0.0


def late_window(path_end: float, runs: dict[str, Trajectory], length: float):
    """The last ``length`` seconds of the circle every run has, and a note when one stopped early.

    Returns:
        ``(a, b, note)``: the window [s] and ``""`` or e.g. ``"trep_r_pinv stopped at 6.08 s"``.
    """
    b = min([path_end] + [t_end(tr) for tr in runs.values()])
    early = [f"{n} stopped at {t_end(tr):.2f} s" for n, tr in runs.items() if t_end(tr) < path_end]
    return b - length, b, "; ".join(early)


def _mm(x: float) -> str:
    return "no data" if not math.isfinite(x) else f"{x * 1e3:.3g} mm"


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0.0 and math.isfinite(a) else math.nan


def _state(tr: Trajectory, why: bool = True) -> str:
    """How a run ended: ``completed (8.00 s)``, ``diverged at 6.08 s (reason)``, ..."""
    if tr.completed:
        return f"completed ({t_end(tr):.2f} s)"
    how = "diverged" if tr.diverged else "stopped"
    reason = f" ({tr.reason or 'no reason recorded'})" if why else ""
    return f"{how} at {t_end(tr):.2f} s{reason}"


def bounded(tr: Trajectory) -> Check:
    """Gate: the run stays bounded to its end, as the paper's did."""
    return Check("stays bounded: the run completes without diverging", _state(tr, why=False),
                 tr.completed, gate=True)  # fmt: skip


# --------------------------------------------------------------- the claims
def free_vibration(omega: float, zeta: float, c: Criteria = CRITERIA) -> Claim:
    """Sec. 5.1: the base's natural frequency and damping ratio."""
    dw, dz = omega / PAPER_OMEGA - 1.0, zeta / PAPER_ZETA - 1.0
    checks = (
        Check(f"|ω/{PAPER_OMEGA} - 1| ≤ {c.omega_tol:g}", f"{dw:+.4f}", abs(dw) <= c.omega_tol),
        Check(f"|ζ/{PAPER_ZETA} - 1| ≤ {c.zeta_tol:g}", f"{dz:+.3f}", abs(dz) <= c.zeta_tol),
    )
    return Claim(
        "Sec. 5.1",
        f"Free vibration of the base: natural frequency {PAPER_OMEGA} rad/s, damping ratio "
        f"{PAPER_ZETA} (logarithmic decrement).",
        f"{omega:.3f} rad/s ({100 * dw:+.2f} %), damping ratio {zeta:.4f} ({100 * dz:+.1f} %), "
        "from a simulated free response with the arm held at the start configuration",
        checks,
    )


def _near_ks(tr: Trajectory, path_end: float, c: Criteria):
    """t_ks, the peak and RMS of |Δξ| within t_near of it, and the start's peak."""
    tks = ks_time(tr, path_end)
    near, t_near = peak(tr, tks - c.t_near, tks + c.t_near)
    near_rms = rms(tr, tks - c.t_near, tks + c.t_near)
    start, t_start = peak(tr, 0.0, c.t_start - 1e-9)
    return tks, (near, t_near), near_rms, (start, t_start)


def _largest_near_ks(tr: Trajectory, path_end: float, tks: float, c: Criteria) -> Check:
    """The largest deflection of the circle after the start lies near the singularity."""
    top, t_top = peak(tr, c.t_start, path_end)
    near = abs(t_top - tks) <= c.t_near
    return Check(
        f"the largest |Δξ| on the circle after t = {c.t_start:g} s lies within {c.t_near:g} s of "
        "the closest approach",
        f"{_mm(top)} at t = {t_top:.2f} s, {abs(t_top - tks):.2f} s from it",
        bool(near),
    )


def _start_slight(start: float, near: float, c: Criteria, what: str) -> Check:
    return Check(
        f"{what}: peak for t < {c.t_start:g} s ≤ {c.slight:g} × the peak near the singularity",
        f"{_mm(start)} against {_mm(near)} ({_ratio(start, near):.2f}×)",
        bool(start <= c.slight * near),
    )


def _largest(tr: Trajectory, c: Criteria) -> str:
    """The run's largest deflection and when, said of the start transient if it is that."""
    top, t_top = peak(tr, 0.0, t_end(tr))
    start = " (the start transient)" if t_top < c.t_start else ""
    return f"largest |Δξ| of the run {_mm(top)} at t = {t_top:.2f} s{start}"


def exp1_vibrations(e1: Trajectory, path_end: float, c: Criteria = CRITERIA) -> Claim:
    """Exp. 1: initially slight vibration, large vibration near the kinematic singularity."""
    tks, (near, _), _, (start, _) = _near_ks(e1, path_end, c)
    checks = (
        _start_slight(start, near, c, "initially slight, large near the singularity"),
        _largest_near_ks(e1, path_end, tks, c),
    )
    return Claim(
        "Exp. 1, Fig. 6",
        "Pseudoinverse only (b_b = 0): initially only slight vibrations; large vibrations when "
        "the end tip passes close to the kinematic singularity.",
        f"max |Δξ| {_mm(start)} for t < {c.t_start:g} s, {_mm(near)} within {c.t_near:g} s of "
        f"the closest approach to the kinematic singularity (t = {tks:.2f} s); {_largest(e1, c)}; "
        f"run {_state(e1)}",
        checks,
    )


def exp1_not_suppressed(e1: Trajectory, path_end: float, c: Criteria = CRITERIA) -> Claim:
    """Exp. 1: the vibrations are not suppressed (and stay bounded, as in Fig. 6)."""
    tks, _, near_rms, _ = _near_ks(e1, path_end, c)
    a, b, note = late_window(path_end, {"Exp. 1": e1}, c.t_late)
    late = rms(e1, a, b)
    checks = (
        bounded(e1),
        Check(
            f"late RMS ≥ {c.not_suppressed:g} × the RMS near the singularity",
            f"{_mm(late)} over {a:.2f}–{b:.2f} s against {_mm(near_rms)} "
            f"({_ratio(late, near_rms):.2f}×)",
            bool(late >= c.not_suppressed * near_rms),
        ),
    )
    return Claim(
        "Exp. 1, Fig. 6",
        "These vibrations are not suppressed (Fig. 6: they persist, bounded, to the end).",
        f"RMS |Δξ| {_mm(late)} over {a:.2f}–{b:.2f} s"
        + (f" ({note})" if note else "")
        + f", {_mm(near_rms)} within {c.t_near:g} s of t = {tks:.2f} s; {_largest(e1, c)}; "
        f"run {_state(e1)}",
        checks,
    )


def exp2_near_singularity(
    e2: Trajectory, e1: Trajectory, path_end: float, c: Criteria = CRITERIA
) -> Claim:
    """Exp. 2: the base deflects significantly near the kinematic singularity, as in Exp. 1."""
    tks, (near, _), _, (start, _) = _near_ks(e2, path_end, c)
    _, (near1, _), _, _ = _near_ks(e1, path_end, c)
    checks = (
        _start_slight(start, near, c, "significant near the singularity"),
        _largest_near_ks(e2, path_end, tks, c),
        Check(
            f"as in the first experiment: peak near the singularity ≥ {c.as_exp1:g} × Exp. 1's",
            f"{_mm(near)} against {_mm(near1)} ({_ratio(near, near1):.2f}×)",
            bool(near >= c.as_exp1 * near1),
        ),
    )
    return Claim(
        "Exp. 2, Fig. 7",
        "Pseudoinverse + SC vibration suppression: the base deflects significantly near the "
        "kinematic singularity, as in the first experiment.",
        f"max |Δξ| {_mm(near)} within {c.t_near:g} s of the closest approach (t = {tks:.2f} s), "
        f"{_mm(near1)} in Exp. 1; max |Δξ| {_mm(start)} for t < {c.t_start:g} s; "
        f"{_largest(e2, c)}",
        checks,
    )


def exp2_suppressed(
    e2: Trajectory, e1: Trajectory, path_end: float, c: Criteria = CRITERIA
) -> Claim:
    """Exp. 2: thereafter the vibrations are suppressed (against its own peak and Exp. 1)."""
    tks, _, near_rms, _ = _near_ks(e2, path_end, c)
    a, b, note = late_window(path_end, {"Exp. 1": e1, "Exp. 2": e2}, c.t_late)
    late2, late1 = rms(e2, a, b), rms(e1, a, b)
    hold = rms(e2, path_end, t_end(e2)) if t_end(e2) > path_end else math.nan
    checks = (
        bounded(e2),
        Check(
            f"late RMS ≤ {c.decayed:g} × its RMS near the singularity",
            f"{_mm(late2)} against {_mm(near_rms)} ({_ratio(late2, near_rms):.2f}×)",
            bool(late2 <= c.decayed * near_rms),
        ),
        Check(
            f"late RMS ≤ {c.suppressed:g} × Exp. 1's over the same window",
            f"{_mm(late2)} against {_mm(late1)} ({_ratio(late2, late1):.3f}×)",
            bool(late2 <= c.suppressed * late1),
        ),
    )
    extra = ""
    if math.isfinite(hold):
        top, t_top = peak(e2, path_end, t_end(e2))
        extra = (
            f"; while holding the end point ({path_end:g}–{t_end(e2):g} s, which Exp. 1 "
            f"{'does not reach' if t_end(e1) < t_end(e2) else 'has too'}) RMS {_mm(hold)}, "
            f"peak {_mm(top)} at t = {t_top:.2f} s"
        )
    return Claim(
        "Exp. 2, Fig. 7",
        "Thereafter vibrations are suppressed.",
        f"RMS |Δξ| over {a:.2f}–{b:.2f} s (the same window in both runs"
        + (f"; {note}" if note else "")
        + f"): {_mm(late2)} against {_mm(late1)} in Exp. 1; {_mm(near_rms)} within "
        f"{c.t_near:g} s of the closest approach (t = {tks:.2f} s){extra}; run {_state(e2)}",
        checks,
    )


def exp2_crossing(e2: Trajectory, c: Criteria = CRITERIA) -> Claim:
    """Exp. 2: no destabilisation although det J_vs changes sign (at 2 ms in the paper)."""
    times = sign_change_times(e2.t, e2.det_Jvs)
    first = float(times[0]) if times.size else math.nan
    checks = (
        bounded(e2),
        Check("det J_vs changes sign at least once", f"{times.size} time(s)", times.size >= 1),
        Check(
            f"the first sign change within {c.crossing_time * 1e3:g} ms of "
            f"{PAPER_CROSSING * 1e3:g} ms",
            f"at {first * 1e3:.0f} ms" if times.size else "none",
            bool(abs(first - PAPER_CROSSING) <= c.crossing_time),
        ),
    )
    return Claim(
        "Exp. 2, Fig. 7",
        "The system does not destabilise, despite crossing the algorithmic singularity "
        "(det J_vs changes sign at 2 ms).",
        f"det J_vs changes sign {sign_changes(e2.det_Jvs)} time(s), first at {first * 1e3:.0f} ms; "
        f"{_largest(e2, c)}; run {_state(e2)}",
        checks,
    )


def constant_suppresses(
    cst: Trajectory, e1: Trajectory, path_end: float, c: Criteria = CRITERIA, name: str = ""
) -> Claim:
    """Exp. 2 as the paper ran it: a constant b_b suppresses the vibration."""
    tks, _, near_rms, _ = _near_ks(cst, path_end, c)
    a, b, note = late_window(path_end, {"Exp. 1": e1, "constant b_b": cst}, c.t_late)
    late, late1 = rms(cst, a, b), rms(e1, a, b)
    checks = (
        bounded(cst),
        Check(
            f"late RMS ≤ {c.decayed:g} × its RMS near the singularity",
            f"{_mm(late)} against {_mm(near_rms)} ({_ratio(late, near_rms):.2f}×)",
            bool(late <= c.decayed * near_rms),
        ),
        Check(
            f"late RMS ≤ {c.suppressed:g} × Exp. 1's over the same window",
            f"{_mm(late)} against {_mm(late1)} ({_ratio(late, late1):.3f}×)",
            bool(late <= c.suppressed * late1),
        ),
    )
    return Claim(
        "Exp. 2, Sec. 6",
        "b_b set to a nonzero constant (2 m⁻³s⁻¹ in the paper's units) suppresses the vibration.",
        (f"{name}: " if name else "")
        + f"det J_vs changes sign {sign_changes(cst.det_Jvs)} times; RMS |Δξ| over "
        f"{a:.2f}–{b:.2f} s (the same window in both runs"
        + (f"; {note}" if note else "")
        + f"): {_mm(late)} against {_mm(late1)} in Exp. 1; {_largest(cst, c)}; run {_state(cst)}",
        checks,
    )


def exact_destabilises(ex: Trajectory, radius: float, c: Criteria = CRITERIA) -> Claim:
    """Sec. 3: the exact solution J_vs⁻¹ destabilises the system near algorithmic singularities.

    The speed is the one the law asks for (``Trajectory.dq_res``, before the
    joint-limit guard, which sends at most the servo limit); the tracking
    error is what the arm then did.
    """
    vmax = float(np.max(ex.robot.dq_max))
    near = np.abs(ex.det_Jvs) < c.as_near
    asked = ex.dq_cmd if getattr(ex, "dq_res", None) is None else ex.dq_res
    cmd = np.abs(asked[near])
    speed = float(np.nanmax(cmd)) if near.any() and np.isfinite(cmd).any() else 0.0
    sent = np.abs(ex.dq_cmd[near])
    sent_max = float(np.nanmax(sent)) if near.any() and np.isfinite(sent).any() else 0.0
    err = float(np.nanmax(ex.e_track[near])) if near.any() else 0.0
    share = float(np.mean(near)) if near.size else 0.0
    checks = (
        Check(
            f"joint speed the law asks for where |det J_vs| < {c.as_near:g} kg m³ above "
            f"{c.blowup:g} × the servo limit ({vmax:g} rad/s)",
            f"up to {speed:.3g} rad/s",
            speed > c.blowup * vmax,
        ),
        Check(
            f"tracking lost there: error above {c.tracking:g} × the radius ({_mm(c.tracking * radius)})",
            f"up to {_mm(err)}",
            err > c.tracking * radius,
        ),
    )
    return Claim(
        "Sec. 3",
        "The exact solution J_vs⁻¹ (eq. 9) destabilises the system when J_vs becomes singular "
        "(near algorithmic singularities).",
        f"|det J_vs| < {c.as_near:g} kg m³ on {100 * share:.1f} % of the steps; there the "
        f"law asks for up to {speed:.3g} rad/s (servo limit {vmax:g} rad/s; sent, after the "
        f"joint-limit guard: {sent_max:.3g} rad/s) and the tracking error is {_mm(err)}; "
        f"det J_vs changes sign {sign_changes(ex.det_Jvs)} times; "
        f"{_largest(ex, c)}; run {_state(ex)}",
        checks,
    )


def path_tracking(e2: Trajectory, radius: float, c: Criteria = CRITERIA) -> Claim:
    """Sec. 4: pseudoinverse-based control ensures end-tip path tracking (Exp. 2)."""
    err = float(np.nanmax(e2.e_track)) if e2.t.size else math.nan
    checks = (
        bounded(e2),
        Check(
            f"tracking error ≤ {c.tracking:g} × the radius ({_mm(c.tracking * radius)})",
            f"up to {_mm(err)}",
            bool(err <= c.tracking * radius),
        ),
    )
    return Claim(
        "Sec. 4",
        "Pseudoinverse-based control ensures end-tip path tracking while the redundancy "
        "suppresses vibration.",
        f"Exp. 2 tracking error at most {_mm(err)} on a circle of {radius * 1e3:.0f} mm radius "
        f"({2e3 * radius:.0f} mm diameter); run {_state(e2)}",
        checks,
    )


def paper_claims(
    runs: dict[str, JobResult], omega: float, zeta: float, c: Criteria = CRITERIA
) -> list[Claim]:
    """Every claim of the paper, evaluated on the report's runs (roles of :data:`RECIPES`)."""
    e1, e2 = runs["exp1"].trajectory, runs["exp2"].trajectory
    path = runs["exp2"].experiment.path
    end, radius = float(path.duration), float(path.radius)
    cst = runs["constant"]
    return [
        free_vibration(omega, zeta, c),
        exp1_vibrations(e1, end, c),
        exp1_not_suppressed(e1, end, c),
        exp2_near_singularity(e2, e1, end, c),
        exp2_suppressed(e2, e1, end, c),
        exp2_crossing(e2, c),
        constant_suppresses(cst.trajectory, e1, end, c, f"constant {cst.experiment.resolver!r}"),
        exact_destabilises(runs["exact"].trajectory, radius, c),
        path_tracking(e2, radius, c),
    ]


def headline(claims: list[Claim]) -> str:
    """``"4 agree, 3 partly, 2 differ"``: how many claims got each verdict."""
    n = {v: sum(c.verdict == v for c in claims) for v in VERDICTS}
    words = {"agrees": ("agrees", "agree"), "partly": ("partly", "partly"),
             "differs": ("differs", "differ")}  # fmt: skip
    return ", ".join(f"{n[v]} {words[v][n[v] != 1]}" for v in VERDICTS)


def make_report(out_dir: Path, recipes_dir: Path | None = None, progress=print) -> Path:
    """Run everything and write ``out_dir/report.md`` with its figures.

    Raises:
        KeyboardInterrupt: A run was interrupted (Ctrl-C, SIGTERM); the
            earlier report is kept.
        FolderInUse, WriteError: See :class:`~trep_pin.folders.OutputFolder`.
    """
    recipes_dir = Path(recipes_dir or ROOT / "recipes")
    paths = {role: recipes_dir / f"{name}.yaml" for role, name in RECIPES.items()}
    for path in paths.values():
        if not path.is_file():
            raise TrepPinError(f"{path}: recipe of the report not found")
    with OutputFolder(out_dir, REPORT_MARKER, legacy=REPORT_FILES) as folder:
        _make_report(folder, paths, progress)
        with deferred("the report's files"):
            folder.commit()
    return Path(out_dir) / "report.md"


def _make_report(folder: OutputFolder, paths: dict[str, Path], progress) -> None:
    """The report's runs, figures and ``report.md``, into ``folder``."""
    from .figures import plot_run, plot_runs
    from .singularities import plot_maps, singularity_map
    from .singularities import write_csv as write_singularity_csv

    t0 = time.perf_counter()
    runs: dict[str, JobResult] = {}
    for role, path in paths.items():
        progress(f"  running {RECIPES[role]}")
        res = runs[role] = run_recipe(load_recipe(path), folder.path("runs"))
        if res.summary["interrupted"] or res.stop_signal:
            raise Stop(res.stop_signal or signal.SIGINT)
    e2 = runs["exp2"]
    robot, q0 = e2.experiment.robot, e2.experiment.q0
    progress("  free vibration of the base")
    omega, zeta = damped_oscillation(*free_response(robot, q0))
    progress("  singularity maps (Fig. 2)")
    first = robot.arm_joints[0]
    maps = [
        singularity_map(robot, {first: math.radians(a)}) for a in (0.0, 45.0, math.degrees(q0[0]))
    ]
    path = e2.experiment.path
    reference = np.array([path.sample(t)[0] for t in np.linspace(0.0, path.duration, 400)])
    with folder.writing("fig2_singularities.png") as out:
        plot_maps(out, maps[:2], None, "Algorithmic singularities (Fig. 2)")
    with folder.writing("fig2_start.png") as out:
        plot_maps(out, maps[2:], reference, f"{first} at the start, with the circle")
    with folder.writing("fig2_singularities.csv") as out:
        write_singularity_csv(out, maps)
    progress("  figures")
    with folder.writing("fig6_pinv.png") as out:
        plot_run(out, RECIPES["exp1"], runs["exp1"].trajectory, runs["exp1"].experiment)
    with folder.writing("fig7_pinv_sc.png") as out:
        plot_run(out, RECIPES["exp2"], e2.trajectory, e2.experiment)
    with folder.writing("all_resolvers.png") as out:
        plot_runs(
            out,
            [(RECIPES[r], runs[r].trajectory, runs[r].experiment) for r in RECIPES],
            "TREP-R circle, every resolver",
        )
    claims = paper_claims(runs, omega, zeta)
    text = _markdown(runs, claims, time.perf_counter() - t0, folder.target)
    with folder.writing("report.md") as out:
        out.write_text(text)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _shown(path: Path) -> str:
    """A path as a user types it from the folder the command ran in (``--out`` as given)."""
    return path.as_posix() if not path.is_absolute() else str(path)


def _warning_text(w) -> str:
    if isinstance(w, dict):
        kind = w.get("kind") or w.get("code") or w.get("name") or ""
        rest = w.get("message") or ", ".join(f"{k}: {v}" for k, v in w.items() if k != "kind")
        return f"{kind} ({rest})" if kind and rest else str(kind or rest)
    return str(w)


def _run_lines(runs: dict[str, JobResult], out_dir: Path) -> list[str]:
    """One line per run: how it ended, its warnings (when the summary has them), its recording."""
    lines = []
    for role in RECIPES:
        job = runs[role]
        s, tr = job.summary, job.trajectory
        status = s.get("status") or ("completed" if tr.completed else _state(tr))
        line = f"- `{s['recipe']}`: {status}"
        if s.get("status") and not tr.completed:
            line += f" ({tr.reason})"
        warnings = s.get("warnings")
        if warnings:
            line += "; **warnings**: " + "; ".join(_warning_text(w) for w in warnings)
        rrd = out_dir / "runs" / s["recipe"] / "recording.rrd"
        if (job.out_dir / "recording.rrd").is_file():
            line += f"; `rerun {_shown(rrd)}`"
        lines.append(line)
    return lines


def _markdown(runs: dict[str, JobResult], claims: list[Claim], wall: float, out_dir: Path) -> str:
    from .outputs import summary_table

    e2 = runs["exp2"].trajectory
    crossing = sign_change_times(e2.t, e2.det_Jvs)
    q1 = np.degrees(e2.q[:, 0])
    lo, hi = np.degrees(e2.robot.q_min[0]), np.degrees(e2.robot.q_max[0])
    past = (q1 < lo) | (q1 > hi)
    limit = (
        f" (past its joint range [{lo:.0f}°, {hi:.0f}°] from t = {e2.t[np.argmax(past)]:.2f} s)"
        if past.any()
        else ""
    )
    lines = [
        "# TREP-R: the paper's experiments in simulation",
        "",
        "Reproduction of *Pseudoinverse-Based Motion Control of a Redundant Manipulator on a "
        "Flexible Base with Vibration Suppression* with trep-pin: Pinocchio model of TREP-R "
        "(`robots/trep_r.urdf`), ABA simulation with velocity-servoed joints, 1 ms control. "
        f"Generated by `trep-pin report` in {wall:.0f} s; every number below is measured by "
        "that command, and every verdict is computed from those numbers by the criteria below.",
        "",
        f"**{headline(claims)}** (of {len(claims)} claims).",
        "",
        "## The paper's claims",
        "",
        "Each claim is scored by the criteria in its row (✓ met, ✗ not): *agrees* when all are "
        "met, *partly* when some are, *differs* when none are, or when a run diverges where the "
        "paper's stayed bounded (the *stays bounded* criterion).",
        "",
        "| where | the paper says | the simulation measures | criteria | verdict |",
        "|---|---|---|---|---|",
    ]
    for c in claims:
        checks = "<br>".join(_cell(str(k)) for k in c.checks)
        cells = (c.source, _cell(c.claim), _cell(c.measured), checks, c.verdict)
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Criteria",
        "",
        "The thresholds the verdicts use (`trep_pin.report.CRITERIA`). |Δξ| is the base "
        "deflection from its static equilibrium; *near the kinematic singularity* is within "
        "`t_near` of the minimum of det JJᵀ on the circle (t ≤ 6 s) of that run; the *late* "
        "window is the last `t_late` seconds of the circle that every run compared has (a run "
        "that stopped early shortens it for both, as the row says).",
        "",
        CRITERIA.table(),
        "",
        "## Runs",
        "",
        summary_table([runs[r].summary for r in RECIPES]),
        "",
        "Each run's files (`timeseries.csv`, `summary.json`, `recording.rrd`) are in "
        "`runs/<recipe>/` next to this file; the commands below open the recordings from the "
        "folder `trep-pin report` ran in.",
        "",
        *_run_lines(runs, out_dir),
        "",
        "## Fig. 2: algorithmic singularities",
        "",
        "![Fig. 2](fig2_singularities.png)",
        "",
        "With joint 1 at its start value, and the reference circle on top. The map is a slice: "
        f"along Exp. 2 joint 1 moves from {q1.min():.0f}° to {q1.max():.0f}°{limit}, so where the "
        "circle meets a red curve here is not where the run crosses det J_vs = 0; the run "
        "crosses it "
        + (
            f"{len(crossing)} time(s), first at t = {crossing[0]:.3f} s"
            if len(crossing)
            else "nowhere"
        )
        + " (`trep-pin singularities recipes/trep_r_pinv_sc.yaml` finds the crossings along "
        "the run's joint path).",
        "",
        "![Start](fig2_start.png)",
        "",
        "## Fig. 6: Exp. 1, pseudoinverse only",
        "",
        "![Fig. 6](fig6_pinv.png)",
        "",
        "## Fig. 7: Exp. 2, pseudoinverse + singularity-consistent vibration suppression",
        "",
        "![Fig. 7](fig7_pinv_sc.png)",
        "",
        "## Every resolver",
        "",
        "![All](all_resolvers.png)",
        "",
        "## Where the simulation differs, and why",
        "",
    ]
    for c in claims:
        if c.verdict != "agrees":
            unmet = "; ".join(str(k) for k in c.checks if not k.passed)
            lines.append(f"- {c.verdict}: *{c.claim}* — not met: {unmet}.")
    lines += [
        "",
        "The pseudoinverse feeds back the tip position *with* the base deflection (eq. 23), so "
        "it moves the arm against every deflection; through the lag of the feedback gain K the "
        "reaction on the base acts as a negative damping of a few N s/m, more than the beam's "
        "0.33 N s/m (checked in closed form by `tests/test_closed_loop.py`): in Exp. 1 the "
        "vibration grows steadily instead of settling at the level the kinematic singularity "
        "excited. The damping that eq. (22) injects is b_b det J_vs g_b: a constant b_b "
        "injects negative damping wherever det J_vs has the other sign. The real test bed has "
        "friction and structural losses that the model does not.",
        "",
    ]
    return "\n".join(lines)


def add_subcommand(subparsers) -> None:
    p = subparsers.add_parser(
        "report", help="reproduce the paper: runs, Figs. 2/6/7, report.md with verdicts"
    )
    p.add_argument("--out", type=Path, default=Path("runs/report"), help="output folder")
    p.add_argument("--recipes", type=Path, default=None, help="folder of the TREP-R recipes")
    p.set_defaults(func=cmd_report)


def cmd_report(args: argparse.Namespace) -> int:
    print(f"trep-pin report -> {args.out}/")
    try:
        path = make_report(args.out, args.recipes)
    except KeyboardInterrupt as exc:
        print(f"trep-pin: report stopped; {args.out} is as it was", file=sys.stderr)
        return exit_status(getattr(exc, "signum", None))
    text = path.read_text()
    verdict = next(line for line in text.splitlines() if line.startswith("**"))
    print(f"{verdict.replace('**', '')}  See {path}")
    return 0
