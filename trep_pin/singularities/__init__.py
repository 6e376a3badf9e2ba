r"""Singularity maps: where a controller's singularities lie in the task workspace.

Fig. 2 of the paper draws, for TREP-R with :math:`q_1` held at 0° and 45°,
the end-tip positions where :math:`\det J_{vs} = 0` (Section 3.1).  A
:class:`SingularityMap` is that picture for any robot: the arm joints named in
``fixed`` are held, the other ``m`` arm joints (the *free* joints, as many as
task coordinates) span a grid over their ranges, and the base sits at its
unloaded rest :math:`\xi = 0` (its equilibrium where gravity does not load
it).  On that grid:

* **Algorithmic singularities.**  When :math:`J_{vs} = [J; H_{bm}]` of eq. (8)
  is square (``n = m + k``), the zero set of the signed :math:`\det J_{vs}`:
  curves, found by marching squares (``contourpy``), each vertex then moved
  onto the zero set by bracketed root finding (Illinois regula falsi) along
  its grid edge.  Otherwise the general measure
  :math:`\det(H_{bm} P H_{bm}^T)`, :math:`P = I - J^+J`, which for the square
  case equals :math:`\det(J_{vs})^2/\det(JJ^T)`.  It is non-negative, and for
  ``k < n - m`` it vanishes where the ``k x (n-m)`` matrix
  :math:`H_{bm} N` (``N`` a null basis of ``J``) loses rank, a set of
  codimension ``n - m - k + 1 >= 2``: isolated points of the map, found as
  grid minima and refined by Gauss–Newton on the ``k x k`` minors of
  :math:`H_{bm} P` (and traced as curves where, for special values of the
  held joints, they form curves).  For ``k > n - m`` the constraint (7)
  cannot be met anywhere and there is no map.
* **Kinematic singularities.**  By Cauchy–Binet
  :math:`\det(JJ^T) = \sum_S \det(J_S)^2` over the ``m x m`` minors of
  :math:`J`: it vanishes where all minors do, on sets of codimension
  ``n - m + 1`` (points of a TREP-R map: :math:`q_2, q_3 \in \{0, \pi\}`).
  They are found as grid minima of :math:`\det(JJ^T)`, refined by
  Gauss–Newton on the minors; where the minors' Jacobian has rank one the
  zeros form a curve, traced by continuation.  One minor is
  :math:`\det J_{free}`: the kinematic set lies on its zero set.  Every
  kinematic singularity is also an algorithmic one (:math:`J_{vs}` is
  singular where :math:`J` is); the curves of :math:`\det J_{vs} = 0` cross
  there.
* **Workspace boundary.**  The outline of the region the tip reaches with
  the held values: pieces of the fold curves :math:`\det J_{free} = 0`
  (``J_free``, the ``m x m`` Jacobian with respect to the free joints) and
  of the joint-limit edges, mapped to task space; a piece belongs to the
  outline where the image of the grid (its cells as triangles) lies on one
  side of it only.

Every point is mapped to task coordinates by forward kinematics
(:meth:`Robot.tip_position`).  :func:`write_csv`, :func:`plot_maps` and
:func:`write_map_recording` write the maps.

A map is a slice: the held joints at fixed values.  A real joint path moves
them too, so the crossings of a path are taken in full joint space, from the
sign changes of :math:`\det J_{vs}(q(t))` along it (:func:`path_crossings`),
and a slice's curves count as crossed only while the path lies in that slice
(:func:`slice_visit`, :mod:`.crossings`).  ``trep-pin singularities RECIPE``
(:func:`add_subcommand`) does it all from a recipe, with the joint path of a
simulation of the recipe, of a run folder or of a kinematic rollout
(:mod:`trep_pin.rollout`).

**Spatial tasks.**  With three position axes (``m = 3``, or ``m = 6`` with
the orientation) a slice of held joints is one the arm never lies in.  A
:class:`PlaneMap` (:func:`plane_map`, :func:`experiment_plane_map`) maps the
task workspace instead: a square grid on the plane of the reference path
(an arc's own, else the plane of least squares, :mod:`.plane`), at each node
the configuration a damped IK reaches continued from the initial one
(:mod:`.continuation`), the orientation held at the path's, and there
:math:`\det(JJ^T)`, :math:`\det J_{vs}` (square) and
:math:`\det(H_{bm} P H_{bm}^T)`; nodes the IK does not reach are marked.
:func:`plot_plane_map`, :func:`write_plane_csv` and
:func:`write_plane_recording` (a 3-D view with the arm at its start) write
it; the command draws it for every task with ``m != 2``
(:mod:`.spatial`).
"""

from ..lazy import exports

#: Where each public name lives; imported on first use (:mod:`trep_pin.lazy`).
_HOMES = {
    "approach": (
        "NEAR",
        "Approach",
        "Passage",
        "closest_approach",
        "distance_to_curves",
    ),
    "cli": (
        "add_subcommand",
        "cmd_singularities",
        "parse_fixed",
        "main",
    ),
    "command": ("joint_path",),
    "continuation": ("Continuation", "DampedIK", "continue_over_grid"),
    "crossings": (
        "SLICE_TOLERANCE",
        "Interval",
        "PathCrossings",
        "SliceVisit",
        "path_crossings",
        "slice_tolerance",
        "slice_visit",
    ),
    "map": (
        "SingularityMap",
        "SingularityMapError",
        "singularity_map",
    ),
    "outputs": (
        "KINDS",
        "plot_maps",
        "write_csv",
        "write_path_csv",
        "write_summary_json",
    ),
    "plane": ("MapPlane", "PlaneGrid", "path_plane", "plane_grid"),
    "plane_map": (
        "PlaneMap",
        "along_path",
        "experiment_plane_map",
        "plane_map",
        "reference_crossings",
    ),
    "plane_outputs": ("measure_units", "plane_summary", "plot_plane_map", "write_plane_csv"),
    "plane_recording": ("write_plane_recording",),
    "recording": ("write_map_recording",),
}
__getattr__, __dir__ = exports(__name__, _HOMES)

#: The public names: those of the homes above (``main``, the command's entry, aside).
__all__ = [name for names in _HOMES.values() for name in names if name != "main"]
