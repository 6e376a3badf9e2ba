"""How the runs of a figure look: a colour and a line style each, the reference's grey band."""

from __future__ import annotations

from ..experiment import Experiment
from ..trajectory import Trajectory

__all__ = ["REFERENCE", "STYLES", "Run", "run_style"]

#: (colour, line style) of the runs, in order: Okabe-Ito colours of different
#: lightness, each with its own dash pattern.
STYLES: tuple[tuple[str, object], ...] = (
    ("#000000", "-"),
    ("#D55E00", (0, (6, 2))),
    ("#0072B2", (0, (6, 1.5, 1.5, 1.5))),
    ("#009E73", (0, (1.5, 1.2))),
    ("#CC79A7", (0, (9, 2, 1.5, 2, 1.5, 2))),
    ("#E69F00", (0, (3, 1.5))),
    ("#56B4E9", (0, (9, 3))),
    ("#7F7F7F", (0, (2, 1, 2, 1, 6, 1))),
)
#: The reference path: a wide light-grey band under the runs' lines (matplotlib keywords).
REFERENCE = dict(color="0.78", linewidth=4.5, solid_capstyle="round", zorder=1)

#: One run: (label, trajectory, experiment).
Run = tuple[str, Trajectory, Experiment]


def run_style(index: int) -> dict:
    """Colour and line style of the ``index``-th run (matplotlib keywords)."""
    color, dashes = STYLES[index % len(STYLES)]
    return {"color": color, "linestyle": dashes}
