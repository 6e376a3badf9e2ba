r"""Several runs side by side: ``trep-pin compare RECIPE... [--resolvers ...] [--out DIR]``.

The runs are simulated in-process, one after the other, and written into one
folder (default ``runs/compare/``, or ``runs/compare-<recipe>/`` when all
runs come from one recipe):

==================  =========================================================
``compare.png``     the Figs. 6/7-style figure, one line per run
                    (:func:`trep_pin.figures.plot_runs`)
``comparison.md``   the summary table (as ``trep-pin run`` prints it), how
                    each run ended, the figure
``comparison.csv``  one row per run: ``run``, ``recipe``, ``recipe_file``,
                    ``resolver``, ``status``, ``completed``, ``diverged``,
                    ``interrupted``, ``failed``, ``reason``, the metrics of
                    :func:`trep_pin.metrics.summarize` (SI units) and
                    ``sim_wall_time_s``
``comparison.rrd``  one Rerun recording of all runs on one ``time``
                    timeline: the robots side by side, their end-tip paths,
                    and one line per run in shared plots
                    (:mod:`trep_pin.recording.multi`)
==================  =========================================================

A run that diverges is kept and marked, as is a run stopped by an error of
its code (``failed``, with its reason; the runs after it run, and the errors
are in :attr:`CompareResult.errors`); after a run interrupted with Ctrl-C
(or SIGTERM) no further run starts, and the files hold the runs so far.
The folder is written whole (:class:`~trep_pin.folders.OutputFolder`:
locked, written beside it and renamed into place, an earlier comparison
kept until then).

``--resolvers`` runs every recipe once per resolver; without it, a recipe
with a ``compare.resolvers`` section runs once per resolver listed there
(:func:`recipe_resolvers`), any other once.  Each entry is
``NAME`` or ``NAME:KEY=VALUE;KEY=VALUE``, entries separated by commas;
values are read like YAML in a recipe (``3e-5`` is a number, ``[1, 2]`` a
list).  ``NAME`` is a registry name or an import path, as in a recipe (a
``file.py:Class`` relative to the current folder).  The recipe's own
resolver given without parameters keeps the recipe's parameters; any other
resolver, or parameters given here, replace them (``resolver.params`` and
``gains.b_b``)::

    trep-pin compare recipes/trep_r_pinv_sc.yaml --resolvers pinv,pinv_sc,exact,qp
    trep-pin compare recipes/trep_r_pinv.yaml --resolvers 'pinv,pinv_sc:mode=damped;lam=3e-5'

In the recording (:func:`trep_pin.recording.write_comparison_recording`,
entity paths in :mod:`trep_pin.recording.multi`) each run is under
``/runs/<key>/``, its label made safe for entity paths.

The package: :mod:`~trep_pin.compare.specs` (the resolvers to compare),
:mod:`~trep_pin.compare.labels` (the runs' labels),
:mod:`~trep_pin.compare.comparison` (running: each run through
:func:`trep_pin.job.simulate_recipe`, the one runner of a recipe) and
:mod:`~trep_pin.compare.writers` (the files).  The command is
:mod:`trep_pin.cli.compare`.
"""

from .comparison import MARKER, CompareResult, compare, compare_folder, default_out_dir
from .labels import run_labels
from .specs import ResolverSpec, parse_resolvers, recipe_resolvers, with_resolver
from .writers import FILES, comparison_table

__all__ = [
    "FILES",
    "MARKER",
    "CompareResult",
    "ResolverSpec",
    "compare",
    "compare_folder",
    "comparison_table",
    "default_out_dir",
    "parse_resolvers",
    "recipe_resolvers",
    "run_labels",
    "with_resolver",
]
