"""A plane map as files: its figure (:func:`plot_plane_map`), its table
(:func:`write_plane_csv`) and its figures in ``singularities.json`` (:func:`plane_summary`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..robot import Robot
from .plane_map import PlaneMap, reference_crossings

#: Decades of a measure the figures' colours span, below its largest value.
DECADES = 8.0

_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
_REFERENCE = "#1f5fd6"
_ZERO = "#d62728"
_UNREACHED = "#d0d0d0"


def _unit(kg: int, m: int) -> str:
    """``kg^a m^b`` as text, e.g. ``"kg m⁴"``."""
    parts = [(u, e) for u, e in (("kg", kg), ("m", m)) if e]
    return " ".join(u + (str(e).translate(_SUPERSCRIPT) if e != 1 else "") for u, e in parts)


def measure_units(robot: Robot) -> dict[str, str]:
    r"""Units of ``det_JJt``, ``det_Jvs`` and ``det_HPH``, for an arm of revolute joints.

    A position row of ``J`` is in metres (per rad/s), an orientation row has
    no unit; a row of :math:`H_{bm}` is in kg m for a linear base coordinate
    (momentum per rad/s), kg m² for a rotational one; :math:`P` has none.
    Empty strings where an arm joint is prismatic (the units then mix).
    """
    if any(robot.is_prismatic(j) for j in robot.arm_joints):
        return {"det_JJt": "", "det_Jvs": "", "det_HPH": ""}
    npos = len(robot.task.position_axes)
    rows_m = sum(1 if robot.is_prismatic(b) else 2 for b in robot.base_joints)
    return {
        "det_JJt": _unit(0, 2 * npos),
        "det_Jvs": _unit(robot.k, npos + rows_m),
        "det_HPH": _unit(2 * robot.k, 2 * rows_m),
    }


def _label(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name


def log_field(values: np.ndarray) -> tuple[np.ndarray, tuple[float, float]]:
    """``log10 |values|`` (``nan`` where not finite) and colour limits spanning at most
    :data:`DECADES` below the largest (exact zeros at the lower limit)."""
    a = np.abs(np.asarray(values, dtype=float))
    finite = np.isfinite(a)
    if not finite.any():
        return np.full(a.shape, np.nan), (0.0, 1.0)
    top = float(np.log10(max(np.max(a[finite]), 1e-300)))
    low = max(float(np.log10(max(np.min(a[finite]), 1e-300))), top - DECADES)
    with np.errstate(divide="ignore"):
        out = np.where(finite, np.log10(np.maximum(a, 10.0**low)), np.nan)
    return out, (low, max(top, low + 1e-6))


def axis_labels(pmap: PlaneMap) -> tuple[str, str]:
    """The figure's axis labels: world axes, or the plane's directions in world coordinates."""
    plane = pmap.grid.plane
    if plane.names != ("u", "v"):
        return f"{plane.names[0]} [m]", f"{plane.names[1]} [m]"
    show = lambda d: "(" + ", ".join(f"{c:.2f}" for c in d) + ")"  # noqa: E731
    return f"u [m] along {show(plane.u)}", f"v [m] along {show(plane.v)}"


def plot_plane_map(path_png: str | Path, pmap: PlaneMap, units: dict[str, str], title: str = ""):
    """Draw the kinematic and the algorithmic measure side by side over the plane; write a PNG.

    Colours: ``log10`` of each measure (:func:`log_field`); grey: nodes the
    IK does not reach; red: :math:`\\det J_{vs} = 0` (square :math:`J_{vs}`);
    blue, dashed: the reference path projected on the plane, its start a dot.
    Axes in metres, equal aspect.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    fig, axs = plt.subplots(1, 2, figsize=(12.4, 5.9), layout="constrained")
    g = pmap.grid
    h = g.spacing
    box = (g.us[0] - h / 2, g.us[-1] + h / 2, g.vs[0] - h / 2, g.vs[-1] + h / 2)
    alg = "|det J_vs|" if pmap.square else "det(H_bm P H_bmᵀ)"
    panels = (
        (pmap.det_JJt, _label("log₁₀ det(J Jᵀ)", units["det_JJt"]), "(a) kinematic: det(J Jᵀ)"),
        (pmap.algorithmic, _label(f"log₁₀ {alg}", units[pmap.measure]), f"(b) algorithmic: {alg}"),
    )
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad=_UNREACHED)
    xl, yl = axis_labels(pmap)
    handles = [Patch(color=_UNREACHED, label="not reached by the IK from the start")]
    for n, (ax, (values, label, name)) in enumerate(zip(axs, panels)):
        Z, (lo, hi) = log_field(values)
        im = ax.imshow(Z, origin="lower", extent=box, cmap=cmap, vmin=lo, vmax=hi,
                       interpolation="nearest")  # fmt: skip
        fig.colorbar(im, ax=ax, shrink=0.85, label=label)
        if n == 1:
            for c in pmap.zero_curves:
                (zero,) = ax.plot(c[:, 0], c[:, 1], color=_ZERO, lw=1.6,
                                  label="algorithmic singularity (det J_vs = 0)")  # fmt: skip
            if pmap.zero_curves:
                handles.append(zero)
        P = pmap.path_uv
        (ref,) = ax.plot(P[:, 0], P[:, 1], color=_REFERENCE, lw=1.5, ls="--",
                         label="reference path (projected)")  # fmt: skip
        (start,) = ax.plot(P[0, 0], P[0, 1], ls="none", marker="o", ms=7, mfc=_REFERENCE,
                           mec="white", mew=1.0, label="start of the path")  # fmt: skip
        ax.set_title(name)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlim(box[0], box[1])
        ax.set_ylim(box[2], box[3])
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(True, lw=0.4, alpha=0.4)
    handles[1:1] = [ref, start]
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), frameon=False)
    if title:
        fig.suptitle(title, fontsize="large")
    fig.savefig(path_png, dpi=130)
    plt.close(fig)


def write_plane_csv(path: str | Path, pmap: PlaneMap) -> None:
    """Write a plane map, one row per grid node.

    Columns: ``i``, ``j`` (node indices along ``u`` and ``v``), ``u``, ``v``
    (plane coordinates [m]), ``p_x``, ``p_y``, ``p_z`` (the node in the world
    [m]), ``reached`` (1 or 0), ``q_<joint>`` [rad or m], ``det_JJt``,
    ``det_Jvs`` (empty unless :math:`J_{vs}` is square), ``det_HPH``; empty
    where the node is not reached.
    """
    g = pmap.grid
    header = ["i", "j", "u", "v", "p_x", "p_y", "p_z", "reached"]
    header += [f"q_{j}" for j in pmap.joints] + ["det_JJt", "det_Jvs", "det_HPH"]
    rows_j, cols_i = np.meshgrid(np.arange(g.vs.size), np.arange(g.us.size), indexing="ij")
    values = np.column_stack((
        g.uv.reshape(-1, 2), g.points.reshape(-1, 3), pmap.reached.reshape(-1, 1),
        pmap.q.reshape(-1, len(pmap.joints)), pmap.det_JJt.reshape(-1, 1),
        pmap.det_Jvs.reshape(-1, 1), pmap.det_HPH.reshape(-1, 1),
    ))  # fmt: skip
    rows = [
        f"{i},{j}," + ",".join("" if not math.isfinite(v) else f"{v:.12g}" for v in row)
        for i, j, row in zip(cols_i.ravel().tolist(), rows_j.ravel().tolist(), values.tolist())
    ]
    Path(path).write_text(",".join(header) + "\n" + "\n".join(rows) + "\n")


def _smallest(pmap: PlaneMap, values: np.ndarray) -> dict:
    """The smallest ``|values|`` over the reached nodes and where: plane and world [m]."""
    a = np.where(pmap.reached, np.abs(values), np.inf)
    if not np.isfinite(a).any():
        return {"value": None, "uv": None, "p": None}
    j, i = np.unravel_index(int(np.argmin(a)), a.shape)
    g = pmap.grid
    return {
        "value": float(values[j, i]),
        "uv": [float(g.us[i]), float(g.vs[j])],
        "p": g.points[j, i].tolist(),
    }


def plane_summary(pmap: PlaneMap, units: dict[str, str]) -> dict:
    """The plane map in ``singularities.json``: the plane, the grid, what was reached, the
    smallest of each measure and where (lengths [m])."""
    g = pmap.grid
    plane = g.plane
    reached = int(pmap.reached.sum())
    return {
        "what": "singularity measures over a plane through the path (plane.csv)",
        "plane": plane.describe(),
        "kind": plane.kind,
        "origin": plane.origin.tolist(),
        "u": plane.u.tolist(),
        "v": plane.v.tolist(),
        "side": g.side,
        "nodes_per_side": int(g.us.size),
        "spacing": g.spacing,
        "start_node": [int(g.start[1]), int(g.start[0])],
        "path_offset": pmap.path_offset,
        "xi": pmap.xi.tolist(),
        "rotation_held": None if pmap.rotation is None else pmap.rotation.tolist(),
        "reached": reached,
        "nodes": int(pmap.reached.size),
        "det_JJt": {**_smallest(pmap, pmap.det_JJt), "unit": units["det_JJt"]},
        "algorithmic": {
            "measure": pmap.measure,
            **_smallest(pmap, pmap.algorithmic),
            "unit": units[pmap.measure],
            "zero_curves": len(pmap.zero_curves),
            "reference_crossings_t": (
                reference_crossings(pmap).tolist()
                if pmap.square and pmap.path_t is not None
                else None
            ),
        },
    }
