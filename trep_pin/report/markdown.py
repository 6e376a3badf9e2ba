"""``report.md``: the paper's claims beside what the simulation measured, the criteria,
the runs, the figures, and where and why the simulation differs."""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import convergence
from ..rollout import sign_changes as sign_change_times
from ..validity import status_label
from .claims import RECIPES
from .criteria import CRITERIA, Claim, headline
from .measures import run_state

if TYPE_CHECKING:
    from ..job import JobResult

__all__ = ["claim_caveats", "convergence_state", "markdown", "run_lines"]


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _shown(path: Path) -> str:
    """A path as a user types it in a shell, from the folder the command ran in."""
    return shlex.quote(path.as_posix() if not path.is_absolute() else str(path))


def _warning_text(w) -> str:
    if isinstance(w, dict):
        kind = w.get("kind") or w.get("code") or w.get("name") or ""
        rest = w.get("message") or ", ".join(f"{k}: {v}" for k, v in w.items() if k != "kind")
        return f"{kind} ({rest})" if kind and rest else str(kind or rest)
    return str(w)


def run_lines(runs: dict[str, JobResult], out_dir: Path) -> list[str]:
    """One line per run: how it ended, its warnings (when the summary has them), its folder
    (a link relative to ``report.md``) and the command that opens its recording.

    Args:
        runs: The report's runs by role.
        out_dir: The report's folder as the user named it (``--out``): the
            command ``trep-pin view <out_dir>/runs/<recipe>`` is typed in the
            folder ``trep-pin report`` ran in.
    """
    lines = []
    for role in RECIPES:
        job = runs[role]
        s, tr = job.summary, job.trajectory
        status = s.get("status") or (tr.status if tr.completed else run_state(tr))
        line = f"- `{s['recipe']}`: {status}"
        if s.get("status") and not tr.completed:
            line += f" ({tr.reason})"
        warnings = s.get("warnings")
        if warnings:
            line += "; **warnings**: " + "; ".join(_warning_text(w) for w in warnings)
        line += f"; {convergence_state(s)}"
        folder = f"runs/{s['recipe']}/"
        line += f"; files in [`{folder}`]({folder})"
        if (job.out_dir / "recording.rrd").is_file():
            line += f", recording: `trep-pin view {_shown(out_dir / 'runs' / s['recipe'])}`"
        lines.append(line)
    return lines


def convergence_state(summary: dict) -> str:
    """``converged``, ``**not converged**`` or ``convergence not checked`` (with why, when a
    check was asked for and not made): :func:`trep_pin.convergence.convergence_state`."""
    state = convergence.convergence_state(summary.get("convergence"))
    return "**not converged**" if state == "not converged" else state


def claim_caveats(claim: Claim, runs: dict[str, JobResult]) -> str:
    """What the claim's measurement rests on that is not a clean result: its completed runs
    with warnings, named with them, and its runs that stopped, with how and when ("" when
    there are none: a measurement that compares with a run that diverged before the moment
    it measures says so here even where its own text does not)."""
    unclean, stopped = [], []
    for role in claim.runs:
        s = runs[role].summary
        if s.get("warnings") and s["status"] == "completed":
            unclean.append(f"`{s['recipe']}` {status_label(s['status'], s['warnings'])}")
        elif s["status"] != "completed":
            when = f" at {s['t_end']:.2f} s" if isinstance(s.get("t_end"), float) else ""
            stopped.append(f"`{s['recipe']}` {s['status']}{when}")
    out = " — **not a clean result**: " + "; ".join(unclean) if unclean else ""
    return out + (" — rests on a run that stopped: " + "; ".join(stopped) if stopped else "")


def markdown(runs: dict[str, JobResult], claims: list[Claim], wall: float, out_dir: Path) -> str:
    """The text of ``report.md``: the runs by role, their claims, the wall time of the
    report [s] and the folder as the user named it (for the recordings' commands)."""
    lines = [
        *_intro(claims, wall, runs),
        *_claims_table(claims, runs),
        *_criteria_and_runs(runs, out_dir),
        *_figures(runs["exp2"], out_dir),
        *_differences(claims),
    ]
    return "\n".join(lines)


def _intro(claims: list[Claim], wall: float, runs: dict[str, JobResult]) -> list[str]:
    """The title, what was reproduced and how, the headline of the verdicts, and whether the
    runs' convergence was checked."""
    unchecked = [runs[r].summary["recipe"] for r in RECIPES
                 if convergence_state(runs[r].summary).startswith("convergence not checked")]  # fmt: skip
    note = []
    if unchecked:
        note = [
            "The convergence of "
            + (
                "the runs"
                if len(unchecked) == len(RECIPES)
                else ", ".join(f"`{u}`" for u in unchecked)
            )
            + " was not checked: a figure below may move with the integration step. "
            "`trep-pin report --check-convergence` runs each against a reference integration "
            "(about ten times the time) and marks the runs whose figures move `not_converged`.",
            "",
        ]
    return [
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
        *note,
    ]


def _claims_table(claims: list[Claim], runs: dict[str, JobResult]) -> list[str]:
    """The table of the claims: where, the paper's words, the measurement, criteria, verdict."""
    lines = [
        "## The paper's claims",
        "",
        "Each claim is scored by the criteria in its row (✓ met, ✗ not): *agrees* when all are "
        "met, *partly* when some are, *differs* when none are, or when a run diverges where the "
        "paper's stayed bounded (the *stays bounded* criterion). A measurement on a run that "
        "completed with warnings says so: its figures are not a clean result.",
        "",
        "| where | the paper says | the simulation measures | criteria | verdict |",
        "|---|---|---|---|---|",
    ]
    for c in claims:
        checks = "<br>".join(_cell(str(k)) for k in c.checks)
        cells = (c.source, _cell(c.claim), _cell(c.measured + claim_caveats(c, runs)), checks,
                 c.verdict)  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _criteria_and_runs(runs: dict[str, JobResult], out_dir: Path) -> list[str]:
    """The criteria's table, the runs' summary table and one line per run."""
    from ..outputs import summary_table

    return [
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
        "`runs/<recipe>/` next to this file (the links below); `trep-pin view <folder>` opens "
        "a run's recording in the Rerun viewer, and the commands below are typed in the folder "
        "`trep-pin report` ran in.",
        "",
        *run_lines(runs, out_dir),
        "",
    ]


def _figures(job: JobResult, out_dir: Path) -> list[str]:
    """Fig. 2 with what Exp. 2's joint 1 and its crossings of det J_vs = 0 say of it (and
    the command that finds them along its run, which the report wrote), Figs. 6 and 7, and
    every resolver."""
    e2 = job.trajectory
    recipe = _shown(Path(job.summary["recipe_file"]))
    run = _shown(out_dir / "runs" / job.summary["recipe"])
    crossing = sign_change_times(e2.t, e2.det_Jvs)
    q1 = np.degrees(e2.q[:, 0])
    lo, hi = np.degrees(e2.robot.q_min[0]), np.degrees(e2.robot.q_max[0])
    past = (q1 < lo) | (q1 > hi)
    limit = (
        f" (past its joint range [{lo:.0f}°, {hi:.0f}°] from t = {e2.t[np.argmax(past)]:.2f} s)"
        if past.any()
        else ""
    )
    return [
        "## Fig. 2: algorithmic singularities",
        "",
        "![Fig. 2](fig2_singularities.png)",
        "",
        "With joint 1 at its start value, and the reference circle on top. The map is a slice: "
        + (
            f"along Exp. 2 joint 1 moves from {q1.min():.0f}° to {q1.max():.0f}°{limit}, so "
            "where the circle meets a red curve here is not where the run crosses det J_vs = "
            "0; the run crosses it "
            if q1.size
            else "Exp. 2 recorded no step (it stopped at its start), so it crosses det J_vs = 0 "
        )
        + (
            f"{len(crossing)} time(s), first at t = {crossing[0]:.3f} s"
            if len(crossing)
            else "nowhere"
        )
        + f" (`trep-pin singularities {recipe} --run {run}` finds the crossings along "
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
    ]


def _differences(claims: list[Claim]) -> list[str]:
    """The claims that do not agree, with the criteria they miss, and why the model differs."""
    lines = ["## Where the simulation differs, and why", ""]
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
    return lines
