r"""Parameter sweeps: many runs of one recipe, in parallel, resumable.

A recipe's ``sweep`` section (checked with the rest of the recipe by
:mod:`trep_pin.recipe`; ``trep-pin run`` ignores it) names dotted recipe keys
and their values::

    sweep:
      mode: grid                  # grid: every combination | random: `samples` draws
      samples: 200                # random mode
      seed: 0                     # random mode
      metric: rms_xi_last_2s      # a key of trep_pin.metrics.summarize, for the figure
      colour_scale: auto          # auto | linear | log (auto: log for wide-ranging metrics)
      parameters:
        gains.g_b: {values: [0, 5, 10, 20]}                 # explicit values
        gains.b_b: {range: [-20000, 0], num: 15}            # linspace (grid) / uniform (random)
        robot.base.stiffness: {range: [100, 400], num: 5, scale: log}   # geomspace / log-uniform
        initial.q_deg.1: {values: [-50, -53, -56]}          # an index into a list
        robot.masses.tip: {values: [0.05, 0.095, 0.2]}      # an entry of a mapping

Each point of a sweep is the recipe with those keys replaced
(:meth:`~trep_pin.recipe.Recipe.with_overrides`, which re-validates it); its
id is a hash of the overrides.  :func:`run_point`, the worker, takes plain
data (recipe text, source path, overrides and the text of the files the
recipe names) and returns one row: the parameters, how the run ended, every
summary metric, and its wall and CPU time.  It writes no per-run files.

Rows are appended to ``DIR/results.jsonl``, one JSON line each, as they
arrive.  ``DIR/sweep.json`` holds hashes of the sweep's definition: the
recipe (without name, description, outputs and the sweep section), the sweep
section (without ``metric`` and ``colour_scale``, which change no run) and
the files the recipe names.  A rerun of the same sweep skips the points
already in ``results.jsonl``; a folder holding a different definition is
refused unless ``--restart``.  At the end the rows go to ``DIR/results.csv``
(and ``results.parquet`` when pyarrow imports), and ``DIR/sweep.png`` shows
the metric (see :func:`plot_sweep`).

Backends: ``local`` processes (:class:`LocalBackend`) or a ``ray`` cluster
(:class:`RayBackend`); any object with the same methods works.  The local
workers are fresh interpreters ("spawn"), so a script that calls
:func:`run_sweep` must do so under ``if __name__ == "__main__":``.

Modules: :mod:`~trep_pin.sweep.plan` (points, ids, checks),
:mod:`~trep_pin.sweep.worker` (:func:`run_point`),
:mod:`~trep_pin.sweep.backends`, :mod:`~trep_pin.sweep.store` (the folder
and the tables), :mod:`~trep_pin.sweep.driver` (:func:`run_sweep`),
:mod:`~trep_pin.sweep.progress`, :mod:`~trep_pin.sweep.figure` and
:mod:`~trep_pin.sweep.cli`.
"""

from ..lazy import exports

#: Where each public name lives; imported on first use (:mod:`trep_pin.lazy`).
_HOMES = {
    "backends": (
        "LocalBackend",
        "RayBackend",
        "make_backend",
    ),
    "cli": (
        "add_subcommand",
        "cmd_sweep",
    ),
    "driver": (
        "SweepOutcome",
        "run_sweep",
    ),
    "figure": ("plot_sweep",),
    "plan": (
        "Point",
        "SweepPlan",
        "expand",
        "plan_sweep",
        "point_id",
    ),
    "progress": ("SweepProgress",),
    "store": (
        "FINISHED",
        "SWEEP_FILES",
        "SweepStore",
        "table_columns",
        "write_tables",
    ),
    "worker": ("run_point",),
}
__getattr__, __dir__ = exports(__name__, _HOMES)

#: The public names: those of the homes above.
__all__ = [name for names in _HOMES.values() for name in names]
