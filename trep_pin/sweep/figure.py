"""The figure of a sweep: ``sweep.png``, the metric over the swept parameters."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from ..recipe.sweep_section import excluded_warnings
from ..validity import WARNING_CODES
from .axes import FigureAxis
from .plan import SweepPlan, format_parameters
from .store import clean_rows, is_warned, lowest_row, not_clean, status_counts, warned_text

#: Characters of a line of the title (fontsize 10) and of the legend (9) across the figure.
_TITLE_WIDTH, _LEGEND_WIDTH = 86, 105


def _runs_shown(exclude: frozenset[str]) -> str:
    """Which completed runs a cell's minimum is over: the clean ones where every warning is
    excluded, else those without the excluded ones (the others are in it, warned)."""
    if set(WARNING_CODES) <= exclude:
        return "clean completed runs"
    if exclude:
        return f"completed runs without {', '.join(c for c in WARNING_CODES if c in exclude)}"
    return "completed runs"


def _wrapped(text: str, width: int) -> str:
    """``text`` with each of its lines broken at spaces to ``width`` characters at most."""
    return "\n".join(textwrap.fill(line, width, break_on_hyphens=False) or line
                     for line in text.split("\n"))  # fmt: skip


#: Metrics whose colour scale ``auto`` makes logarithmic when they span > 30x.
_LOG_METRICS = {"max_abs_xi", "rms_xi_last_2s", "max_e_track", "rms_e_track", "max_abs_dq_cmd"}


class _SweepFigure:
    """The figure of :func:`plot_sweep`: shared data, one method per kind."""

    def __init__(self, rows: list[dict], plan: SweepPlan):
        from matplotlib.colors import LogNorm, Normalize
        from matplotlib.figure import Figure

        self.rows, self.plan, self.metric = rows, plan, plan.metric
        sw = plan.sweep
        self.unit = plan.units.get(self.metric)
        self.exclude = excluded_warnings(sw)
        self.ok = clean_rows(rows, self.metric, self.exclude)  # the clean results
        self.warned = [
            r for r in rows if is_warned(r, self.exclude) and r.get(self.metric) is not None
        ]
        # shown as results though they have warnings (exclude_warnings let theirs through)
        self.let_through = [r for r in self.ok if r.get("warnings")]
        vals = np.array([r[self.metric] for r in self.ok], dtype=float)
        vals = vals[np.isfinite(vals)]
        positive = vals[vals > 0]
        # a log scale asked for values that are not all positive cannot show them: linear
        refused = sw["colour_scale"] == "log" and positive.size < vals.size
        self.log = (sw["colour_scale"] == "log" and not refused) or (
            sw["colour_scale"] == "auto"
            and self.metric in _LOG_METRICS
            and positive.size == vals.size > 1
            and positive.max() > 30 * positive.min()
        )
        shown = positive if self.log else vals
        norm = LogNorm if self.log else Normalize
        self.norm = norm(shown.min(), shown.max()) if shown.size else None
        unit = f" [{self.unit}]" if self.unit else ""
        self.label = f"{self.metric}{unit}" + (", log scale" if self.log else "")
        if refused:
            self.label += (
                f" (linear: {vals.size - positive.size} values <= 0, which a log scale cannot show)"
            )
        self.n = status_counts(rows, self.exclude)
        self.best = lowest_row(rows, self.metric, self.exclude)
        self.fig = Figure(figsize=(8.0, 6.2), dpi=120, layout="constrained")
        self.ax = self.fig.subplots()
        self.legend: list = []

    def _codes(self) -> str:
        """The warning codes of the warned runs, each once."""
        codes = dict.fromkeys(c for r in self.warned for c in r.get("warnings") or ())
        return ", ".join(c for c in codes if c in self.exclude)

    def star(self, x: float, y: float) -> None:
        self.ax.plot([x], [y], "*", color="gold", mec="k", ms=18, zorder=5)

    def mark_let_through(self, xs: list, ys: list) -> None:
        """Ring the shown values of runs with warnings, in the legend with their count: a
        value among the clean ones, not one of them."""
        if xs:
            (ring,) = self.ax.plot(xs, ys, "o", mfc="none", mec="C3", mew=1.6, ms=11,
                                   ls="none", zorder=4)  # fmt: skip
            ring.set_label(f"shown with warnings, not clean ({len(xs)}: exclude_warnings)")
            self.legend.append(ring)

    def line(self, x: FigureAxis) -> str:
        from matplotlib.patches import Patch

        ax, m = self.ax, self.metric
        done = sorted(self.ok, key=x.at)
        (ln,) = ax.plot([x.at(r) for r in done], [r[m] for r in done], "o-", color="C0")
        ln.set_label(f"completed ({len(done)})")
        self.legend.append(ln)
        if self.warned:
            (w,) = ax.plot([x.at(r) for r in self.warned], [r[m] for r in self.warned], "o",
                           mfc="none", mec="C1", ms=7, ls="none")  # fmt: skip
            w.set_label(f"completed with warnings ({len(self.warned)})")
            self.legend.append(w)
        self.mark_let_through([x.at(r) for r in self.let_through], [r[m] for r in self.let_through])
        for status, colour, what in (
            ("diverged", "C3", "diverged"),
            ("failed", "C4", "failed"),
            ("invalid", "0.3", "could not start"),
        ):
            for r in self.rows:
                if r["status"] == status:
                    ax.axvline(x.at(r), color=colour, alpha=0.3, lw=4)
            if self.n[status]:
                self.legend.append(
                    Patch(color=colour, alpha=0.3, label=f"{what} ({self.n[status]})")
                )
        if self.best is not None:
            self.star(x.at(self.best), self.best[m])
        ax.set_ylabel(self.label)
        if self.log:
            ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        return f"{m} over {x.key}"

    def _cells(self, x: FigureAxis, y: FigureAxis):
        """The heat-map's values (the minimum over the other parameters' shown runs), each
        cell's state (0 not run, 1 completed (clean), 2 diverged, 3 invalid or failed, 4
        completed with warnings) and the run of each cell's value."""
        m = self.metric
        Z = np.full((len(y.values), len(x.values)), np.nan)
        state = np.zeros(Z.shape, dtype=int)
        shown: dict[tuple[int, int], dict] = {}
        for r in self.rows:
            i, j = y.i(r), x.i(r)
            if (
                r["status"] == "completed"
                and r.get(m) is not None
                and not is_warned(r, self.exclude)
            ):
                if not r[m] >= Z[i, j] and r[m] == r[m]:  # the lowest, not nan
                    Z[i, j], shown[i, j] = r[m], r
                state[i, j] = 1
            elif state[i, j] != 1:
                if is_warned(r, self.exclude) or state[i, j] == 4:
                    state[i, j] = 4
                else:
                    state[i, j] = 2 if r["status"] == "diverged" or state[i, j] == 2 else 3
        return Z, state, shown

    def heatmap(self, x: FigureAxis, y: FigureAxis, others: tuple[str, ...]) -> str:
        from matplotlib.patches import Patch, Rectangle

        ax = self.ax
        Z, state, shown = self._cells(x, y)
        if self.log:
            Z[~(Z > 0)] = np.nan
        mesh = ax.pcolormesh(
            x.edges, y.edges, np.ma.masked_invalid(Z), cmap="viridis", norm=self.norm
        )
        self.fig.colorbar(mesh, ax=ax, label=self.label)
        looks = {
            2: ("0.82", "xx", "diverged"),
            3: ("white", "..", "failed or could not start"),
            4: ("#f3dcb5", "//", "completed with warnings"),
        }
        for (i, j), s in np.ndenumerate(state):
            if s in looks:
                w, h = x.edges[j + 1] - x.edges[j], y.edges[i + 1] - y.edges[i]
                face, hatch, _ = looks[s]
                ax.add_patch(
                    Rectangle((x.edges[j], y.edges[i]), w, h, lw=0, facecolor=face,
                              edgecolor="0.45", hatch=hatch)
                )  # fmt: skip
        for s, statuses in ((2, ("diverged",)), (3, ("failed", "invalid")), (4, ("warned",))):
            if count := sum(self.n[status] for status in statuses):
                face, hatch, what = looks[s]
                label = f"{what} ({count})"
                self.legend.append(
                    Patch(facecolor=face, edgecolor="0.45", hatch=hatch, label=label)
                )
        if (state == 0).any():
            self.legend.append(Patch(facecolor="white", edgecolor="0.6", label="not run yet"))
        cells = [(i, j) for (i, j), r in shown.items() if r.get("warnings")]
        self.mark_let_through([(x.edges[j] + x.edges[j + 1]) / 2 for _, j in cells],
                              [(y.edges[i] + y.edges[i + 1]) / 2 for i, _ in cells])  # fmt: skip
        if self.best is not None:
            self.star(x.at(self.best), y.at(self.best))
        ax.set_xlim(x.edges[0], x.edges[-1])
        ax.set_ylim(y.edges[0], y.edges[-1])
        runs = _runs_shown(self.exclude)  # as the star
        agg = f"\n(each cell: minimum over {', '.join(others)}, {runs})" if others else ""
        return f"{self.metric} over {x.key} × {y.key}{agg}"

    def scatter(self, x: FigureAxis, y: FigureAxis, others: tuple[str, ...]) -> str:
        ax, m = self.ax, self.metric
        done = sorted(self.ok, key=lambda r: -r[m])  # the lowest drawn last, on top
        xy = ([x.at(r) for r in done], [y.at(r) for r in done])
        sc = ax.scatter(*xy, c=[r[m] for r in done], s=36, cmap="viridis", norm=self.norm)
        if done:
            self.fig.colorbar(sc, ax=ax, label=self.label)
        if self.warned:
            xy = ([x.at(r) for r in self.warned], [y.at(r) for r in self.warned])
            label = f"completed with warnings ({len(self.warned)})"
            self.legend.append(ax.scatter(*xy, s=36, facecolors="none", edgecolors="C1",
                                          label=label))  # fmt: skip
        self.mark_let_through([x.at(r) for r in self.let_through],
                              [y.at(r) for r in self.let_through])  # fmt: skip
        bad = [r for r in self.rows if r["status"] != "completed"]
        if bad:
            label = f"diverged, failed or could not start ({len(bad)})"
            xy = ([x.at(r) for r in bad], [y.at(r) for r in bad])
            self.legend.append(ax.scatter(*xy, marker="x", color="0.35", label=label))
        if self.best is not None:
            self.star(x.at(self.best), y.at(self.best))
        agg = f"\n(each dot one run, over all values of {', '.join(others)})" if others else ""
        return f"{m} over {x.key} × {y.key}{agg}"

    def finish(self, shown: str, path: Path) -> Path:
        ax, total, where = self.ax, len(self.plan.points), ""
        if self.best is not None:
            (star,) = ax.plot([], [], "*", color="gold", mec="k", ms=12, ls="none")
            where = format_parameters(self.best["parameters"])
            unit = f" {self.unit}" if self.unit else ""
            label = f"minimum {self.best[self.metric]:.3g}{unit} at {where}{not_clean(self.best)}"
            star.set_label(_wrapped(label, _LEGEND_WIDTH))
            self.legend.append(star)
        if self.legend:
            ncol = 1 if len(where) > 40 else 2
            self.fig.legend(handles=self.legend, loc="outside lower center", ncol=ncol,
                            frameon=False, fontsize=9)  # fmt: skip
        n = self.n
        counts = f"{len(self.rows)} of {total} runs" if len(self.rows) < total else f"{total} runs"
        counts += f": {n['completed']} completed{warned_text(n)}, {n['diverged']} diverged"
        counts += f", {n['failed']} failed" if n["failed"] else ""
        counts += f", {n['invalid']} could not start" if n["invalid"] else ""
        checked = self.plan.recipe.data["validity"]["convergence"]["check"]
        counts += "; each checked for convergence" if checked else "; convergence not checked"
        title = _wrapped(f"{self.plan.recipe.name}: {shown}\n{counts}", _TITLE_WIDTH)
        ax.set_title(title, fontsize=10)
        self.fig.savefig(path)
        return path


def plot_sweep(rows: list[dict], plan: SweepPlan, path: Path | str) -> Path:
    """Draw the sweep's metric as a PNG at ``path``.

    * One parameter: the metric over it, diverged points as red bands.
    * A grid of two or more: a heat-map over the first two, each cell the
      minimum of the metric over the other parameters' clean completed runs;
      cells where no run completed are grey and hatched (diverged) or
      dotted (failed, or could not start).  Every numeric axis is to scale, with its
      unit (:mod:`~trep_pin.sweep.axes`: log for ``scale: log`` or values
      that span more than 20x, symmetric log for such values of both
      signs); other values get evenly spaced cells labelled with them.
    * A random sweep of two or more: a scatter of every run over the first two.

    Completed runs with a warning among ``sweep.exclude_warnings`` (all, by
    default) are not clean results: they are drawn apart (hollow orange
    markers, or cells hatched in orange where no run of the cell is clean)
    and never chosen as the minimum; those shown among the results though
    they have warnings (the codes ``exclude_warnings`` lets through) are
    ringed in red.  A star marks the minimum; the title
    says what is shown, how many runs completed (with warnings) and diverged, and whether
    each run's convergence was checked (``validity.convergence.check``).  The colour (or y) scale is logarithmic for
    ``colour_scale: log``, and for ``auto`` when a deflection or error
    metric spans more than 30x.
    """
    f = _SweepFigure(rows, plan)
    params = plan.parameters
    heat = len(params) > 1 and plan.sweep["mode"] == "grid"
    axes = [FigureAxis.of(plan, k) for k in params[:2]]
    axes[0].dress(f.ax, "x")
    if len(params) == 1:
        shown = f.line(axes[0])
    else:
        axes[1].dress(f.ax, "y")
        draw = f.heatmap if heat else f.scatter
        shown = draw(axes[0], axes[1], params[2:])
    return f.finish(shown, Path(path))
