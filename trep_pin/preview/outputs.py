"""What ``trep-pin preview`` writes and prints: a table, ``preview.json``, ``preview.png``
and a Rerun recording of the arm following the path (rigid base, no dynamics)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..outputs import json_safe
from ..trajectory import Status, Trajectory
from .measures import NEAR_KINEMATIC, Preview, held_commands


def as_trajectory(p: Preview) -> Trajectory:
    """The rollout as a :class:`~trep_pin.trajectory.Trajectory` (the base at its
    equilibrium, the servo ideal), for the recording writer."""
    exp, r = p.experiment, p.path
    robot, n = exp.robot, len(r.t)
    tr = Trajectory.allocate(robot, n)
    vmax = np.where(robot.dq_max > 0, robot.dq_max, np.inf)
    # the final state has no command (nan, as a run's): the ideal servo holds the last one
    # (taken as zero, the recording's joint speeds dropped to 0 at the end)
    cmd = np.clip(r.dq_cmd, -vmax, vmax)
    tr.t[:], tr.q[:], tr.dq[:], tr.dq_cmd[:], tr.dq_res[:] = (
        r.t,
        r.q,
        held_commands(cmd),
        cmd,
        r.dq_cmd,
    )
    tr.xi[:] = exp.xi_eq
    tr.xi_eq[:] = exp.xi_eq
    tr.xi_rate[:] = 0.0
    tr.tau[:] = np.column_stack([np.interp(r.t, p.t_pass, p.tau[:, j]) for j in range(robot.n)])
    tr.p[:], tr.e[:] = r.p, r.e
    tr.pd[:] = exp.path.reference_many(r.t)[0]
    tr.det_JJt[:], tr.det_Jvs[:], tr.as_measure[:] = r.det_JJt, r.det_Jvs, r.as_measure
    tr.count, tr.dynamics = n, False
    tr.end(Status.COMPLETED, "preview: kinematic rollout, rigid base, no dynamics")
    return tr


def _cell(value, scale: float = 1.0, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value * scale:.{digits}g}"


def preview_table(p: Preview) -> str:
    """The per-joint figures as a Markdown table, and the path's own figures below it."""
    robot, f = p.experiment.robot, p.figures()
    lines = [
        "| joint | min margin to limit | max speed / limit | max torque / limit | max abs torque |",
        "|---|---|---|---|---|",
    ]
    for name in robot.arm_joints:
        prismatic = robot.is_prismatic(name)
        margin = f["min_margin"][name]
        margin_text = (
            "-" if margin is None
            else f"{margin * 1e3:.1f} mm" if prismatic else f"{math.degrees(margin):.1f} deg"
        )  # fmt: skip
        lines.append(
            f"| {name} | {margin_text} | {_cell(f['max_speed_ratio'][name])} "
            f"| {_cell(f['max_torque_ratio'][name])} | {_cell(f['max_abs_tau'][name])} "
            f"{'N' if prismatic else 'N m'} |"
        )
    e_rot = f["max_orientation_error"]
    first = f["first_det_Jvs_sign_change"]
    lines += [
        "",
        f"tracking on a rigid base: max position error {_cell(f['max_position_error'], 1e3)} mm"
        + ("" if e_rot is None else f", max orientation error {_cell(e_rot)} rad"),
        f"kinematic singularity: min sigma_min/sigma_max of J {_cell(f['min_inverse_condition'])}"
        f" at t = {f['t_min_inverse_condition']:.2f} s (near below {NEAR_KINEMATIC}); "
        f"min det(J J^T) {_cell(f['min_det_JJt'])}",
        f"algorithmic singularity: {f['det_Jvs_sign_changes']} sign change(s) of det J_vs"
        + ("" if first is None else f", first at t = {first:.2f} s")
        + (
            ""
            if f["median_abs_det_Jvs"] is None
            else f"; median |det J_vs| {_cell(f['median_abs_det_Jvs'])}"
        )
        + ("" if f["min_as_measure"] is None else f"; min AS measure {_cell(f['min_as_measure'])}"),
    ]
    if f["resolved_params"]:
        chosen = ", ".join(f"{k} = {_cell(v)}" for k, v in f["resolved_params"].items())
        lines.append(f"parameters from the arm's scales at the start: {chosen}")
    return "\n".join(lines)


def preview_dict(p: Preview, recipe_file: str = "") -> dict:
    """What ``preview.json`` holds: the recipe, the resolver, the figures, the warnings."""
    return json_safe(
        {
            "recipe": p.experiment.name,
            "recipe_file": recipe_file,
            "resolver": repr(p.experiment.resolver),
            "what": "kinematic rollout of the resolver along the path: rigid base at its "
            "static equilibrium (zero deflection), ideal servo saturating at the velocity "
            "limits, no joint-limit guard, no dynamics",
            "figures": p.figures(),
            "warnings": [w.to_dict() for w in p.warnings],
        }
    )


def write_preview_json(path: Path, p: Preview, recipe_file: str = "") -> None:
    path.write_text(json.dumps(preview_dict(p, recipe_file), indent=2) + "\n")


def preview_figure(path: Path, p: Preview) -> None:
    """``preview.png``: joint positions in their ranges, speeds and torques against their
    limits, the conditioning of J, det J_vs and the rollout's tracking error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robot, r = p.experiment.robot, p.path
    span = np.where(np.isfinite(robot.q_max - robot.q_min), robot.q_max - robot.q_min, np.nan)
    fig, axes = plt.subplots(3, 2, figsize=(12, 9), sharex=True, constrained_layout=True)
    ax = axes.ravel()
    panels = [
        (ax[0], r.t, (r.q - robot.q_min) / span, "position in range [-]", (0.0, 1.0)),
        (ax[1], r.t, p.speed_ratio, "|joint speed| / limit [-]", (1.0,)),
        (ax[2], p.t_pass, p.torque_ratio, "|torque estimate| / limit [-]", (1.0,)),
    ]
    for a, t, y, label, lines in panels:
        for j, name in enumerate(robot.arm_joints):
            a.plot(t, y[:, j], lw=1.2, label=name)
        for v in lines:
            a.axhline(v, color="0.3", ls="--", lw=0.8)
        a.set_ylabel(label)
    ax[0].legend(fontsize=8, ncol=2, loc="best")
    ax[3].plot(p.t_pass, p.inverse_condition, color="C3")
    ax[3].axhline(NEAR_KINEMATIC, color="0.3", ls="--", lw=0.8)
    ax[3].set_ylabel(r"$\sigma_{min}/\sigma_{max}$ of J [-]")
    ax[4].plot(r.t, r.det_Jvs, color="C4")
    ax[4].axhline(0.0, color="0.3", lw=0.8)
    for tc in r.crossings()[:50]:
        ax[4].axvline(tc, color="C4", ls=":", lw=0.8)
    ax[4].set_ylabel(r"$\det J_{vs}$ (SI units)")
    ax[5].plot(r.t, 1e3 * p.position_error, color="C0", label="position [mm]")
    e_rot = p.orientation_error
    if e_rot is not None:
        ax[5].plot(r.t, 1e3 * e_rot, color="C1", label="orientation [mrad]")
        ax[5].legend(fontsize=8)
    ax[5].set_ylabel("rollout tracking error [mm, mrad]")
    for a in axes[-1]:
        a.set_xlabel("t [s]")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(
        f"preview of {p.experiment.name}: {p.experiment.resolver!r}, kinematic rollout "
        f"(rigid base, no dynamics); {len(p.warnings)} warning(s)",
        fontsize=10,
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)
