"""Text in a recording: the run's status and properties, the recipe, code blocks."""

from __future__ import annotations

import numpy as np
import rerun as rr

from ..convergence import CHECKED_STATUSES, convergence_state
from ..experiment import Experiment
from ..trajectory import Trajectory
from ..validity import status_label
from .framing import deflection_note
from .run_plots import joint_units

__all__ = ["code_document", "convergence_line", "log_documents", "run_properties", "run_status"]


def run_status(tr: Trajectory, warnings: list[dict] | None = None) -> str:
    """``completed``, ``completed (joint_limit, ...)`` with the codes of the run's warnings,
    ``diverged: <reason>``, ``interrupted: <reason>`` or ``failed: <reason>``."""
    label = status_label(tr.status, warnings)
    return label if tr.completed else f"{label}: {tr.reason}"


def code_document(title: str, lang: str, body: str) -> rr.TextDocument:
    """A Markdown document: ``# title`` and ``body`` in a fenced block of language ``lang``."""
    body = body.rstrip("\n")
    fence = "````" if "```" in body else "```"
    text = f"# {title}\n\n{fence}{lang}\n{body}\n{fence}\n"
    return rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN)


def run_properties(
    tr: Trajectory, exp: Experiment, status: str, scale: float, warnings: list[dict]
) -> rr.AnyValues:
    """The recording's ``run`` property: what ran, how it ended, its deflection factor."""
    return rr.AnyValues(
        name=exp.name,
        robot=repr(tr.robot),
        resolver=repr(exp.resolver),
        path=repr(exp.path),
        status=status,
        warnings=", ".join(w["code"] for w in warnings) or "none",
        duration_s=float(exp.duration),
        recorded_s=float(tr.t[-1]) if tr.t.shape[0] else 0.0,
        steps=int(tr.t.shape[0]),
        wall_time_s=float(tr.wall_time_s),
        deflection_scale=float(scale),
    )


#: The status document's convergence paragraph for a kinematic rollout (``Trajectory.dynamics``).
ROLLOUT = (
    "**Convergence:** a kinematic rollout (rigid base, ideal servo): no integration to check, "
    "no vibration; `trep-pin run` simulates it"
)


def convergence_line(check: dict | None, status: str = "completed") -> str:
    """The status document's paragraph on the run's convergence check (``summary.json``'s
    ``convergence``; ``None``: none made) for a run of ``status``: only a run that
    completed or diverged is checked, so only there does it point to the check."""
    state = convergence_state(check).removeprefix("convergence ")
    if check is None and status not in CHECKED_STATUSES:
        return f"**Convergence:** {state}: {status} runs are not checked"
    if check is None:
        how = "`--check-convergence` compares the run with a reference integration"
        return f"**Convergence:** {state}: {how}"
    if check["converged"] is None:
        return f"**Convergence:** {state}"
    return f"**Convergence:** {state}, against `{check['reference']}`"


def _status_text(
    tr: Trajectory,
    exp: Experiment,
    status: str,
    scale: float,
    warnings: list[dict],
    convergence: dict | None = None,
) -> str:
    r = tr.robot
    check = convergence_line(convergence, str(tr.status)) if tr.dynamics else ROLLOUT
    lines = [f"**{exp.name}** · **Status:** {status}", "", check, ""]
    if warnings:
        lines += ["**Warnings** (the figures are not a clean result):", ""]
        lines += [f"- `{w['code']}`: {w['message']}" for w in warnings]
        lines.append("")
    lines += ["**The run:**" if tr.dynamics else "**The rollout:**", ""]
    if tr.t.shape[0] and tr.dynamics:
        dxi = np.max(np.abs(tr.dxi), axis=0) * 1e3
        units = joint_units(r, r.base_joints, "milli")
        each = ", ".join(f"{b} {v:.3g} {u}" for b, v, u in zip(r.base_joints, dxi, units))
        if len(units) > 1 and len(set(units)) == 1:  # the summary's figure: the norm's peak
            norm = float(np.nanmax(np.linalg.norm(tr.dxi, axis=1))) * 1e3
            each = f"{norm:.3g} {units[0]} (the norm; per coordinate: {each})"
        lines.append(f"- max |Δξ|: {each}")
    if tr.t.shape[0]:
        lines.append(f"- max tracking error: {np.nanmax(tr.e_track) * 1e3:.3g} mm")
    t_end = tr.t[-1] if tr.t.shape[0] else 0.0
    samples = f"{t_end:.3f} s of {exp.duration:g} s ({tr.t.shape[0]} samples from t = 0)"
    lines += [
        f"- simulated: {samples}, wall time {tr.wall_time_s:.2f} s"
        if tr.dynamics
        else f"- rolled out: {samples}",
        deflection_note(scale) if tr.dynamics else "- 3D view: the base rigid at its equilibrium",
        f"- robot: `{r!r}`",
        f"- resolver: `{exp.resolver!r}`",
        f"- path: `{exp.path!r}`",
    ]
    return "\n".join(lines) + "\n"


def _experiment_text(exp: Experiment) -> str:
    return "\n".join(
        [
            f"robot: {exp.robot!r}",
            f"path: {exp.path!r}",
            f"resolver: {exp.resolver!r}",
            f"K: {np.asarray(exp.K).tolist()}",
            f"G_b: {np.asarray(exp.G_b).tolist()}",
            f"q0: {np.asarray(exp.q0).tolist()}",
            f"duration: {exp.duration}",
            f"simulator: {exp.simulator!r}",
        ]
    )


def log_documents(
    rec: rr.RecordingStream,
    tr: Trajectory,
    exp: Experiment,
    recipe_text: str | None,
    status: str,
    scale: float,
    warnings: list[dict],
    convergence: dict | None = None,
) -> None:
    """``/docs/status`` (how the run ended, its warnings, its convergence check) and
    ``/docs/recipe``, static.

    Without ``recipe_text`` the experiment's parameters stand in for the recipe.
    """
    text = _status_text(tr, exp, status, scale, warnings, convergence)
    status_doc = rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN)
    rec.log("docs/status", status_doc, static=True)
    if recipe_text is None:
        recipe_doc = code_document("Experiment (no recipe file)", "text", _experiment_text(exp))
    else:
        recipe_doc = code_document("Recipe", "yaml", recipe_text)
    rec.log("docs/recipe", recipe_doc, static=True)
