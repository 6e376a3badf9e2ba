r"""The axes of a sweep figure: each swept parameter to scale, with its unit.

A numeric parameter is drawn at its values (its true spacing): on a linear
axis, a log axis for ``scale: log`` or positive values that span more than
:data:`SPAN` times, a symmetric log axis for values of both signs (or zero)
whose magnitudes span more than :data:`SPAN` times (linear within the
smallest nonzero magnitude).  The axis label says which, and the unit of the
parameter (:func:`parameter_unit`).  A parameter that is not a number (a
list, a word) has evenly spaced cells labelled with its values.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from matplotlib.scale import SymmetricalLogTransform

from .plan import SweepPlan, format_value, is_number, sort_key, value_key

__all__ = ["SPAN", "FigureAxis", "parameter_unit"]

#: Ratio of the largest to the smallest nonzero magnitude beyond which values go on a log axis.
SPAN = 20.0


def parameter_unit(plan: SweepPlan, key: str) -> str:
    r"""The unit of a swept recipe key, or ``""`` when it has none or is not known here.

    ``gains.K`` 1/s (eq. 23); ``gains.g_b`` N s/m on a translating base, N m s/rad
    on a rotating one (eq. 7); ``gains.b_b`` and ``resolver.params.b_b`` the
    inverse unit of :math:`\det J_{vs}` (mode ``constant``) or its inverse square
    (``proportional``), ``resolver.params.lam`` its unit (eq. 22); durations and
    periods s; a radius m.
    """
    base = plan.units.get("max_abs_xi", "m")
    if key == "gains.K":
        return "1/s"
    if key == "gains.g_b":
        return {"m": "N s/m", "rad": "N m s/rad"}.get(base, "")
    if key.endswith((".duration", ".control_period", ".period")):
        return "s"
    if key.endswith(".radius"):
        return "m"
    if key in ("gains.b_b", "resolver.params.b_b", "resolver.params.lam"):
        return _gain_unit(plan, key)
    return ""


def _gain_unit(plan: SweepPlan, key: str) -> str:
    from ..figures.units import det_Jvs_unit
    from ..recipe import build_experiment

    det = det_Jvs_unit(build_experiment(plan.recipe).robot)
    if not det:
        return ""
    if key.endswith("lam"):
        return det
    mode = (plan.recipe.data.get("resolver", {}).get("params") or {}).get("mode", "constant")
    return {"constant": f"1/({det})", "proportional": f"1/({det})²"}.get(mode, "")


class FigureAxis(NamedTuple):
    """One parameter on a figure axis: its values, their positions and cell edges."""

    key: str
    values: list
    pos: np.ndarray
    edges: np.ndarray
    to_scale: bool  # positions are the values (else 0, 1, ... labelled with them)
    scale: str  # "linear", "log" or "symlog"
    linthresh: float  # of a symlog axis: linear within this magnitude
    index: dict
    unit: str

    @classmethod
    def of(cls, plan: SweepPlan, key: str) -> FigureAxis:
        vals = {value_key(p.overrides[key]): p.overrides[key] for p in plan.points}
        values = sorted(vals.values(), key=sort_key)
        to_scale = all(is_number(v) for v in values)
        pos = np.array(values, dtype=float) if to_scale else np.arange(len(values), dtype=float)
        scale, linthresh = _scale(plan, key, pos) if to_scale else ("linear", 0.0)
        forward, back = _transforms(scale, linthresh)
        t = forward(pos)
        if len(t) == 1:
            half = 0.3 if scale != "linear" else max(0.5, 0.1 * abs(t[0]))
            mid = np.array([t[0] - half, t[0] + half])
        else:
            inner = (t[1:] + t[:-1]) / 2
            mid = np.concatenate([[2 * t[0] - inner[0]], inner, [2 * t[-1] - inner[-1]]])
        index = {value_key(v): i for i, v in enumerate(values)}
        unit = parameter_unit(plan, key)
        return cls(key, values, pos, back(mid), to_scale, scale, linthresh, index, unit)

    def i(self, row: dict) -> int:
        return self.index[value_key(row["parameters"][self.key])]

    def at(self, row: dict) -> float:
        return float(self.pos[self.i(row)])

    @property
    def label(self) -> str:
        """``key [unit]``, and the kind of axis when it is not linear."""
        unit = f" [{self.unit}]" if self.unit else ""
        kind = {"log": ", log scale", "symlog": ", symmetric log scale"}.get(self.scale, "")
        return f"{self.key}{unit}{kind}"

    def dress(self, ax, which: str) -> None:
        getattr(ax, f"set_{which}label")(self.label)
        if self.scale == "log":
            getattr(ax, f"set_{which}scale")("log")
        elif self.scale == "symlog":
            getattr(ax, f"set_{which}scale")("symlog", linthresh=self.linthresh, linscale=1.0)
        if not self.to_scale:
            getattr(ax, f"set_{which}ticks")(self.pos, [format_value(v) for v in self.values])


def _scale(plan: SweepPlan, key: str, pos: np.ndarray) -> tuple[str, float]:
    """The kind of axis of numeric values (see the module docstring), and its linthresh."""
    if plan.sweep["parameters"][key].get("scale") == "log":
        return "log", 0.0
    nonzero = np.abs(pos[pos != 0.0])
    if nonzero.size < 2 or nonzero.max() <= SPAN * nonzero.min():
        return "linear", 0.0
    if (pos > 0).all():
        return "log", 0.0
    return "symlog", float(nonzero.min())


def _transforms(scale: str, linthresh: float):
    """Forward and back maps of positions to the axis's own (evenly drawn) coordinate."""
    if scale == "log":
        return np.log, np.exp
    if scale == "symlog":
        tf = SymmetricalLogTransform(10.0, linthresh, 1.0)
        inverse = tf.inverted()
        return tf.transform_non_affine, inverse.transform_non_affine
    return (lambda x: np.asarray(x, dtype=float)), (lambda x: np.asarray(x, dtype=float))
