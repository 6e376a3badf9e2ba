"""The paper, reproduced: ``trep-pin report [--out DIR]``.

Runs Exp. 1 and Exp. 2 and the other resolvers on the TREP-R circle, measures
the base's free vibration, draws equivalents of Figs. 2, 6 and 7, and writes
``report.md``: each of the paper's claims beside what the simulation
measured, with a verdict (*agrees* / *differs*) computed from the data, not
written by hand.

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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .exceptions import TrepPinError
from .folders import REPORT_MARKER, OutputFolder
from .job import JobResult, run_recipe
from .metrics import sign_changes
from .modal import damped_oscillation, free_response
from .recipe import load_recipe
from .run import Trajectory
from .signals import Stop, deferred, exit_status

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
    """One statement of the paper and what the simulation says of it."""

    source: str
    claim: str
    measured: str
    agrees: bool

    @property
    def verdict(self) -> str:
        return "agrees" if self.agrees else "**differs**"


def _window_max(tr: Trajectory, a: float, b: float) -> float:
    m = (tr.t >= a) & (tr.t < b)
    return float(np.abs(tr.dxi[m]).max()) if m.any() else float("nan")


def _ks_time(tr: Trajectory, until: float) -> float:
    """Time of the closest approach to the kinematic singularity (min det JJᵀ)."""
    m = tr.t <= until
    return float(tr.t[m][np.argmin(tr.det_JJt[m])])


def _mm(x: float) -> str:
    return f"{x * 1e3:.3g} mm"


def _claims(runs: dict[str, JobResult], omega: float, zeta: float) -> list[Claim]:
    c = []
    c.append(
        Claim(
            "Sec. 5.1",
            f"Free vibration of the base: natural frequency {PAPER_OMEGA} rad/s, damping "
            f"ratio {PAPER_ZETA} (logarithmic decrement).",
            f"{omega:.3f} rad/s ({100 * (omega / PAPER_OMEGA - 1):+.2f} %), damping ratio "
            f"{zeta:.4f} ({100 * (zeta / PAPER_ZETA - 1):+.1f} %), from a simulated free "
            "response with the arm held at the start configuration",
            abs(omega / PAPER_OMEGA - 1) < 5e-3 and abs(zeta / PAPER_ZETA - 1) < 0.05,
        )
    )
    e1 = runs["exp1"].trajectory
    path_end = runs["exp1"].experiment.path.duration
    tks = _ks_time(e1, path_end)
    early, near = _window_max(e1, 0.0, 0.5), _window_max(e1, tks - 0.5, tks + 0.5)
    late = runs["exp1"].summary["rms_xi_last_2s"]
    c.append(
        Claim(
            "Exp. 1, Fig. 6",
            "Pseudoinverse only (b_b = 0): initially only slight vibrations; large vibrations "
            "when the end tip passes close to the kinematic singularity.",
            f"max deflection {_mm(early)} in the first 0.5 s, {_mm(near)} within 0.5 s of the "
            f"closest approach to the kinematic singularity (t = {tks:.2f} s)",
            near > 2.0 * early,
        )
    )
    c.append(
        Claim(
            "Exp. 1, Fig. 6",
            "These vibrations are not suppressed.",
            f"RMS deflection over the last 2 s recorded {_mm(late)}; run "
            + ("completed" if e1.completed else f"diverged ({runs['exp1'].summary['reason']})"),
            late > 0.5 * near,
        )
    )
    e2 = runs["exp2"].trajectory
    tks2 = _ks_time(e2, path_end)
    near2 = _window_max(e2, tks2 - 0.5, tks2 + 0.5)
    after2 = _window_max(e2, tks2 + 1.0, path_end)
    s2 = runs["exp2"].summary
    c.append(
        Claim(
            "Exp. 2, Fig. 7",
            "Pseudoinverse + SC vibration suppression: the base deflects significantly near "
            "the kinematic singularity, thereafter vibrations are suppressed.",
            f"{_mm(near2)} near the kinematic singularity (t = {tks2:.2f} s), then at most "
            f"{_mm(after2)} until the end of the circle; RMS over the last 2 s {_mm(s2['rms_xi_last_2s'])} "
            f"against {_mm(late)} in Exp. 1 (b_b from "
            f"{runs['exp2'].experiment.resolver!r})",
            near2 > 1.5 * after2 and s2["rms_xi_last_2s"] < 0.1 * late,
        )
    )
    flips = np.flatnonzero(np.diff(np.sign(e2.det_Jvs[np.isfinite(e2.det_Jvs)])) != 0)
    first = float(e2.t[flips[0] + 1]) if flips.size else float("nan")
    c.append(
        Claim(
            "Exp. 2, Fig. 7",
            "The system does not destabilise, despite crossing the algorithmic singularity "
            "(det J_vs changes sign at 2 ms).",
            f"det J_vs changes sign {sign_changes(e2.det_Jvs)} time(s), first at "
            f"{first * 1e3:.0f} ms; run {'completed' if e2.completed else 'diverged'}",
            flips.size >= 1 and e2.completed,
        )
    )
    cst = runs["constant"]
    c.append(
        Claim(
            "Exp. 2, Sec. 6",
            "b_b set to a nonzero constant (2 m⁻³s⁻¹ in the paper's units) suppresses the "
            "vibration.",
            f"constant {cst.experiment.resolver!r}: det J_vs changes sign "
            f"{cst.summary['det_Jvs_sign_changes']} times, max deflection "
            f"{_mm(cst.summary['max_abs_xi'])}, run "
            + ("completed" if cst.trajectory.completed else f"diverged ({cst.summary['reason']})"),
            cst.trajectory.completed and cst.summary["rms_xi_last_2s"] < 0.1 * late,
        )
    )
    ex = runs["exact"]
    tr = ex.trajectory
    vmax = float(np.max(tr.robot.dq_max))
    near_as = np.abs(tr.det_Jvs) < 1e-5
    peak = float(np.nanmax(np.abs(tr.dq_cmd[near_as]))) if near_as.any() else 0.0
    c.append(
        Claim(
            "Sec. 3",
            "The exact solution J_vs⁻¹ (eq. 9) destabilises the system when J_vs becomes "
            "singular (near algorithmic singularities).",
            f"commanded joint speed up to {peak:.3g} rad/s where det J_vs is within 1e-5 kg m³ of zero "
            f"(servo limit {vmax:g} rad/s); tracking error up to {_mm(ex.summary['max_e_track'])}",
            peak > 10.0 * vmax,
        )
    )
    radius = runs["exp2"].experiment.path.radius
    c.append(
        Claim(
            "Sec. 4",
            "Pseudoinverse-based control ensures end-tip path tracking while the redundancy "
            "suppresses vibration.",
            f"Exp. 2 tracking error at most {_mm(s2['max_e_track'])} on a {radius * 1e3:.0f} mm "
            "circle",
            s2["max_e_track"] < 0.05 * radius,
        )
    )
    return c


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
    claims = _claims(runs, omega, zeta)
    text = _markdown(runs, claims, time.perf_counter() - t0)
    with folder.writing("report.md") as out:
        out.write_text(text)


def _markdown(runs: dict[str, JobResult], claims: list[Claim], wall: float) -> str:
    from .outputs import summary_table

    agree = sum(c.agrees for c in claims)
    lines = [
        "# TREP-R: the paper's experiments in simulation",
        "",
        "Reproduction of *Pseudoinverse-Based Motion Control of a Redundant Manipulator on a "
        "Flexible Base with Vibration Suppression* with trep-pin: Pinocchio model of TREP-R "
        "(`robots/trep_r.urdf`), ABA simulation with velocity-servoed joints, 1 ms control. "
        f"Generated by `trep-pin report` in {wall:.0f} s; every number below is measured by "
        "that command, and every verdict is computed from those numbers.",
        "",
        f"**{agree} of {len(claims)} claims agree.**",
        "",
        "## The paper's claims",
        "",
        "| where | the paper says | the simulation measures | verdict |",
        "|---|---|---|---|",
    ]
    for c in claims:
        cells = (c.source, c.claim, c.measured, c.verdict)
        lines.append("| " + " | ".join(x.replace("|", "\\|") for x in cells) + " |")
    lines += [
        "",
        "## Runs",
        "",
        summary_table([runs[r].summary for r in RECIPES]),
        "",
        "Each run's files (CSV, summary, Rerun recording) are in `runs/<recipe>/`; open a "
        "recording with `rerun runs/<recipe>/recording.rrd`.",
        "",
        "## Fig. 2: algorithmic singularities",
        "",
        "![Fig. 2](fig2_singularities.png)",
        "",
        "With joint 1 at its start value, and the reference circle on top:",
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
        if not c.agrees:
            lines.append(f"- *{c.claim}* — measured: {c.measured}.")
    lines += [
        "",
        "The pseudoinverse feeds back the tip position *with* the base deflection (eq. 23), so "
        "it moves the arm against every deflection; through the lag of the feedback gain K the "
        "reaction on the base acts as a negative damping of a few N s/m, more than the beam's "
        "0.33 N s/m (checked in closed form by `tests/test_closed_loop.py`). The damping that "
        "eq. (22) injects is b_b det J_vs g_b: a constant b_b injects negative damping wherever "
        "det J_vs has the other sign. The real test bed has friction and structural losses that "
        "the model does not.",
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
    print(f"{verdict.strip('*')}  See {path}")
    return 0
