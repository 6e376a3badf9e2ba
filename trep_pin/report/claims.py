"""The paper's statements, each a function of trajectories that returns a
:class:`~trep_pin.report.criteria.Claim` with its checks; :func:`paper_claims`
evaluates them all on the report's runs (the roles of :data:`RECIPES`)."""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from ..metrics import sign_changes
from ..rollout import sign_changes as sign_change_times
from ..trajectory import Trajectory
from .criteria import CRITERIA, Check, Claim, Criteria
from .measures import ks_time, late_window, mm, peak, ratio, rms, run_state, t_end

if TYPE_CHECKING:
    from ..job import JobResult

__all__ = [
    "PAPER_CROSSING",
    "PAPER_OMEGA",
    "PAPER_ZETA",
    "RECIPES",
    "bounded",
    "constant_suppresses",
    "exact_destabilises",
    "exp1_not_suppressed",
    "exp1_vibrations",
    "exp2_crossing",
    "exp2_near_singularity",
    "exp2_suppressed",
    "free_vibration",
    "path_tracking",
    "paper_claims",
]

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


def bounded(tr: Trajectory) -> Check:
    """Gate: the run stays bounded to its end, as the paper's did."""
    return Check("stays bounded: the run completes without diverging", run_state(tr, why=False),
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
        f"{mm(top)} at t = {t_top:.2f} s, {abs(t_top - tks):.2f} s from it",
        bool(near),
    )


def _start_slight(start: float, near: float, c: Criteria, what: str) -> Check:
    return Check(
        f"{what}: peak for t < {c.t_start:g} s ≤ {c.slight:g} × the peak near the singularity",
        f"{mm(start)} against {mm(near)} ({ratio(start, near):.2f}×)",
        bool(start <= c.slight * near),
    )


def _largest(tr: Trajectory, c: Criteria) -> str:
    """The run's largest deflection and when, said of the start transient if it is that."""
    top, t_top = peak(tr, 0.0, t_end(tr))
    start = " (the start transient)" if t_top < c.t_start else ""
    return f"largest |Δξ| of the run {mm(top)} at t = {t_top:.2f} s{start}"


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
        f"max |Δξ| {mm(start)} for t < {c.t_start:g} s, {mm(near)} within {c.t_near:g} s of "
        f"the closest approach to the kinematic singularity (t = {tks:.2f} s); {_largest(e1, c)}; "
        f"run {run_state(e1)}",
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
            f"{mm(late)} over {a:.2f}–{b:.2f} s against {mm(near_rms)} "
            f"({ratio(late, near_rms):.2f}×)",
            bool(late >= c.not_suppressed * near_rms),
        ),
    )
    return Claim(
        "Exp. 1, Fig. 6",
        "These vibrations are not suppressed (Fig. 6: they persist, bounded, to the end).",
        f"RMS |Δξ| {mm(late)} over {a:.2f}–{b:.2f} s"
        + (f" ({note})" if note else "")
        + f", {mm(near_rms)} within {c.t_near:g} s of t = {tks:.2f} s; {_largest(e1, c)}; "
        f"run {run_state(e1)}",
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
            f"{mm(near)} against {mm(near1)} ({ratio(near, near1):.2f}×)",
            bool(near >= c.as_exp1 * near1),
        ),
    )
    return Claim(
        "Exp. 2, Fig. 7",
        "Pseudoinverse + SC vibration suppression: the base deflects significantly near the "
        "kinematic singularity, as in the first experiment.",
        f"max |Δξ| {mm(near)} within {c.t_near:g} s of the closest approach (t = {tks:.2f} s), "
        f"{mm(near1)} in Exp. 1; max |Δξ| {mm(start)} for t < {c.t_start:g} s; "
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
            f"{mm(late2)} against {mm(near_rms)} ({ratio(late2, near_rms):.2f}×)",
            bool(late2 <= c.decayed * near_rms),
        ),
        Check(
            f"late RMS ≤ {c.suppressed:g} × Exp. 1's over the same window",
            f"{mm(late2)} against {mm(late1)} ({ratio(late2, late1):.3f}×)",
            bool(late2 <= c.suppressed * late1),
        ),
    )
    extra = ""
    if math.isfinite(hold):
        top, t_top = peak(e2, path_end, t_end(e2))
        extra = (
            f"; while holding the end point ({path_end:g}–{t_end(e2):g} s, which Exp. 1 "
            f"{'does not reach' if t_end(e1) < t_end(e2) else 'has too'}) RMS {mm(hold)}, "
            f"peak {mm(top)} at t = {t_top:.2f} s"
        )
    return Claim(
        "Exp. 2, Fig. 7",
        "Thereafter vibrations are suppressed.",
        f"RMS |Δξ| over {a:.2f}–{b:.2f} s (the same window in both runs"
        + (f"; {note}" if note else "")
        + f"): {mm(late2)} against {mm(late1)} in Exp. 1; {mm(near_rms)} within "
        f"{c.t_near:g} s of the closest approach (t = {tks:.2f} s){extra}; run {run_state(e2)}",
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
        f"{_largest(e2, c)}; run {run_state(e2)}",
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
            f"{mm(late)} against {mm(near_rms)} ({ratio(late, near_rms):.2f}×)",
            bool(late <= c.decayed * near_rms),
        ),
        Check(
            f"late RMS ≤ {c.suppressed:g} × Exp. 1's over the same window",
            f"{mm(late)} against {mm(late1)} ({ratio(late, late1):.3f}×)",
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
        + f"): {mm(late)} against {mm(late1)} in Exp. 1; {_largest(cst, c)}; run {run_state(cst)}",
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
            f"tracking lost there: error above {c.tracking:g} × the radius ({mm(c.tracking * radius)})",
            f"up to {mm(err)}",
            err > c.tracking * radius,
        ),
    )
    return Claim(
        "Sec. 3",
        "The exact solution J_vs⁻¹ (eq. 9) destabilises the system when J_vs becomes singular "
        "(near algorithmic singularities).",
        f"|det J_vs| < {c.as_near:g} kg m³ on {100 * share:.1f} % of the steps; there the "
        f"law asks for up to {speed:.3g} rad/s (servo limit {vmax:g} rad/s; sent, after the "
        f"joint-limit guard: {sent_max:.3g} rad/s) and the tracking error is {mm(err)}; "
        f"det J_vs changes sign {sign_changes(ex.det_Jvs)} times; "
        f"{_largest(ex, c)}; run {run_state(ex)}",
        checks,
    )


def path_tracking(e2: Trajectory, radius: float, c: Criteria = CRITERIA) -> Claim:
    """Sec. 4: pseudoinverse-based control ensures end-tip path tracking (Exp. 2)."""
    err = float(np.nanmax(e2.e_track)) if e2.t.size else math.nan
    checks = (
        bounded(e2),
        Check(
            f"tracking error ≤ {c.tracking:g} × the radius ({mm(c.tracking * radius)})",
            f"up to {mm(err)}",
            bool(err <= c.tracking * radius),
        ),
    )
    return Claim(
        "Sec. 4",
        "Pseudoinverse-based control ensures end-tip path tracking while the redundancy "
        "suppresses vibration.",
        f"Exp. 2 tracking error at most {mm(err)} on a circle of {radius * 1e3:.0f} mm radius "
        f"({2e3 * radius:.0f} mm diameter); run {run_state(e2)}",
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
    measured_on = [
        (free_vibration(omega, zeta, c), ()),
        (exp1_vibrations(e1, end, c), ("exp1",)),
        (exp1_not_suppressed(e1, end, c), ("exp1",)),
        (exp2_near_singularity(e2, e1, end, c), ("exp2", "exp1")),
        (exp2_suppressed(e2, e1, end, c), ("exp2", "exp1")),
        (exp2_crossing(e2, c), ("exp2",)),
        (
            constant_suppresses(
                cst.trajectory, e1, end, c, f"constant {cst.experiment.resolver!r}"
            ),
            ("constant", "exp1"),
        ),
        (exact_destabilises(runs["exact"].trajectory, radius, c), ("exact",)),
        (path_tracking(e2, radius, c), ("exp2",)),
    ]
    return [dataclasses.replace(claim, runs=roles) for claim, roles in measured_on]
