r"""Figures of runs: the end-tip path and the time series of the paper's Figs. 6 and 7.

:func:`plot_runs` puts several runs side by side, one line per run;
:func:`plot_run` draws one run the same way (:mod:`~trep_pin.figures.comparison`).
The panels:

(a) the end-tip path in the task plane against the reference (equal aspect;
    a one-axis task shows the tip coordinate against time instead;
    :mod:`~trep_pin.figures.path_panel`),
(b) the base deflection :math:`\Delta\xi` [mm or mrad] (its norm for a base
    with several coordinates),
(c) :math:`\det(J J^T)`, zero at kinematic singularities,
(d) :math:`\det J_{vs}` (eq. 8), zero at algorithmic singularities; left
    out when no run has a square :math:`J_{vs}`,
(e) the tracking error :math:`\|p_d - p\|` [mm], on a log scale
    (:mod:`~trep_pin.figures.time_panels`).

The time panels share one time axis.  Each run has a colour and a line style
(:data:`STYLES`, :mod:`~trep_pin.figures.styles`), so that the lines stay
apart in greyscale print too; a run that stopped early (diverged or
interrupted) ends in a cross and says so in the legend.  The units of the
plotted quantities are in :mod:`~trep_pin.figures.units`.

The figures are drawn on a :class:`matplotlib.figure.Figure` with the Agg
canvas, without ``pyplot``: no display is needed and no global matplotlib
state is touched.
"""

from ..lazy import exports

# imported on first use: the units (which a recording needs) without matplotlib
_HOMES = {
    "comparison": ("comparison_figure", "plot_run", "plot_runs"),
    "styles": ("STYLES", "run_style"),
    "units": ("deflection_unit", "units"),
}
__getattr__, __dir__ = exports(__name__, _HOMES)

#: The public names: those of the homes above.
__all__ = sorted(name for names in _HOMES.values() for name in names)
