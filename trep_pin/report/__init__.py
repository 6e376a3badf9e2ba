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
one is complete; an interrupted report leaves it as it was.  A run stopped by
an error of its resolver's code is kept in the report, ``failed`` (its claims
say they rest on a run that stopped), and the error raised once the report is
written, as :func:`~trep_pin.job.run_recipe` raises it once the run's files are.
Modules: :mod:`~trep_pin.report.criteria` (criteria, checks, verdicts),
:mod:`~trep_pin.report.measures` (what is measured on a run),
:mod:`~trep_pin.report.claims` (the paper's statements),
:mod:`~trep_pin.report.plots` (the figures), :mod:`~trep_pin.report.markdown`
(``report.md``), :mod:`~trep_pin.report.make` (:func:`make_report`) and
:mod:`~trep_pin.report.cli` (the command).
"""

from ..lazy import exports

#: Where each public name lives; imported on first use (:mod:`trep_pin.lazy`).
_HOMES = {
    "claims": (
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
        "paper_claims",
        "path_tracking",
    ),
    "cli": (
        "add_subcommand",
        "cmd_report",
    ),
    "criteria": (
        "CRITERIA",
        "VERDICTS",
        "Check",
        "Claim",
        "Criteria",
        "headline",
        "verdict_of",
    ),
    "make": (
        "REPORT_FILES",
        "ROOT",
        "make_report",
    ),
    "markdown": (
        "claim_caveats",
        "convergence_state",
        "markdown",
        "run_lines",
    ),
    "measures": (
        "deflection",
        "ks_time",
        "late_window",
        "peak",
        "rms",
        "t_end",
    ),
}
__getattr__, __dir__ = exports(__name__, _HOMES)

#: The public names: those of the homes above.
__all__ = [name for names in _HOMES.values() for name in names]
