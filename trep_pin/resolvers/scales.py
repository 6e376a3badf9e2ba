r"""Scale-free parameters: what the built-in resolvers' relative parameters multiply.

The damping :math:`\lambda` of ``pinv_sc`` and the weights of ``qp`` have
units that change from arm to arm (``lam`` is in kg m^3 on TREP-R and in
kg m^4 on the Panda, and its useful values differ by orders of magnitude).
Each also has a *relative* form, a pure number that multiplies a scale the
resolver measures on the arm at the start of the run (the first control
step, at the measured start state), so that one default fits every arm.
The scale is fixed for the run: the resolver stays the same law for the
whole path, and its values are recorded (:meth:`Resolver.resolved`).

``pinv_sc``, ``lam_rel`` (default :data:`LAM_REL`):
:math:`\lambda = \lambda_{rel}\, s_0`, with :math:`s_0` the coupling of the
self-motion to the base at the start: :math:`|\det J_{vs}|` in the adjugate
and cofactor forms, the largest singular value of :math:`H_{bm}N` (``N`` an
orthonormal null basis of ``J``) in the projector form.  The injected damping
is then :math:`\Gamma = 1/(1+\lambda_{rel}^2)` of eq. (7) at the start (0.96
for 0.2) and half of it where the coupling has fallen to :math:`\lambda_{rel}`
of its start value; in the projector form a base direction coupled
:math:`\lambda_{rel}` times as strongly as the strongest one is damped by
half.  The joint speed the suppression may ask per unit of its target
:math:`G_b\Delta\xi` is bounded by :math:`1/(2\lambda)`.

``qp``, ``lam_rel`` and ``epsilon_rel`` (defaults :data:`LAM_REL`,
:data:`EPSILON_REL`): with :math:`s_J` the largest singular value of
:math:`J` at the start,

.. math:: \epsilon = \epsilon_{rel}\, w_t\, s_J^2, \qquad
          w_{vs} = \epsilon/\lambda^2, \quad \lambda = \lambda_{rel}\, s_0,

:math:`s_0` as in ``pinv_sc``'s projector form.  The regulariser acts as a
damped least-squares damping :math:`\mu = \sqrt{\epsilon_{rel}}\, s_J` on
:math:`J` (0.3 % of :math:`s_J` for the default), and with the momentum
target ``added`` and tracking met the QP's self-motion is ``pinv_sc``'s damped
projector form with this :math:`\lambda` (``docs/method.md``, §3.12): the two
resolvers share one scale-free damping.

How the defaults were chosen (``docs/method.md``, §3.12): on the shipped arm
recipes (TREP-R, the vertical 3R, the planar 4R on two base coordinates, the
Panda, the UR5 on two coordinates, the xArm7 on a tilting pedestal; then the
Z1, the Jaco2 and TALOS's arm), values for which the late RMS deflection
falls at least 10x below ``pinv``'s with the tracking error under 5 mm and no
saturation warning; the defaults lie inside every one of these arms' ranges.
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import ResolverError
from ..kinematics import Kinematics
from .forms import null_basis

__all__ = [
    "EPSILON_REL",
    "LAM_REL",
    "UNCOUPLED",
    "absolute_or_relative",
    "base_coupling",
    "check_coupled",
    "coupling_scale",
    "tracking_scale",
]

#: Default ``lam_rel`` of ``pinv_sc`` and ``qp``: :math:`\lambda` over the start's coupling.
LAM_REL = 0.2
#: Default ``epsilon_rel`` of ``qp``: regulariser against tracking (squared DLS damping).
EPSILON_REL = 1.0e-5
#: A base coordinate coupled to the arm by less than this (:func:`base_coupling`) is not
#: coupled at all: its row of :math:`H_{bm}` is round-off.
UNCOUPLED = 1.0e-8


def _checked(resolver: str, key: str, value, zero: bool, requirement: str | None) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or not (value >= 0 if zero else value > 0):
        requirement = requirement or (">= 0" if zero else "> 0")
        raise ResolverError(
            f"{resolver}: {key} must be {requirement}, got {value!r}", field="params"
        )
    return float(value)


def absolute_or_relative(
    resolver: str,
    key: str,
    absolute,
    relative,
    default_relative: float,
    zero: bool = False,
    relative_key: str | None = None,
    requirement: str | None = None,
) -> tuple[float | None, float | None]:
    """``(absolute, relative)`` of a parameter given either way, the other None.

    Neither given: the relative default.  Both given: refused.  ``zero``: 0 is a
    value (a weight switched off), else the parameter must be positive.
    ``relative_key``: the relative form's name (default ``<key>_rel``); ``requirement``:
    how a refusal words the range (default ``> 0`` or ``>= 0``).

    Raises:
        ResolverError: Both given, or one not a finite number in range (``field="params"``).
    """
    rel_key = relative_key or f"{key}_rel"
    if absolute is not None and relative is not None:
        raise ResolverError(
            f"{resolver}: give {key} (absolute) or {rel_key} (relative to the arm's scale), "
            f"not both; got {key} = {absolute!r}, {rel_key} = {relative!r}",
            field="params",
        )
    if absolute is not None:
        return _checked(resolver, key, absolute, zero, requirement), None
    if relative is None:
        return None, float(default_relative)
    return None, _checked(resolver, rel_key, relative, False, requirement)


def coupling_scale(kin: Kinematics) -> float:
    r"""The largest singular value of :math:`H_{bm}N`, ``N`` an orthonormal null basis of
    :math:`J`: the projector form's :math:`s_0` (module docstring); 0 without a null space.
    (The adjugate and cofactor forms take :math:`|\det J_{vs}|` itself.)"""
    HN = kin.H_bm @ null_basis(kin.J)
    return float(np.linalg.norm(HN, 2)) if HN.size else 0.0


def base_coupling(kin: Kinematics) -> np.ndarray:
    r"""Per base coordinate, :math:`c_i = \sqrt{H_{bm,i} H_m^{-1} H_{bm,i}^T / H_{b,ii}}`: the
    share of the coordinate's inertia that the arm's motion is coupled to, a pure number
    in :math:`[0, 1)` (the mass matrix is positive definite; 0.66 on TREP-R).  It is
    round-off (below :data:`UNCOUPLED`) where no motion of the arm moves the coordinate: a
    horizontal planar arm on a base tilting about an axis in its plane."""
    X = np.linalg.solve(kin.H_m, kin.H_bm.T)  # (n, k)
    c2 = np.einsum("ij,ji->i", kin.H_bm, X) / np.diag(kin.H_b)
    return np.sqrt(np.maximum(c2, 0.0))


def check_coupled(kin: Kinematics, robot, resolver: str, every: bool, give: str) -> None:
    r"""Refuse a relative parameter whose scale is the start's coupling where that is
    round-off: with a base coordinate the arm's motion does not move (``every``: only
    where none of them moves), :math:`|\det J_{vs}|` is round-off (the largest singular
    value of :math:`H_{bm}N` too), and ``lam_rel`` times it asked for self-motions of
    1e15 rad/s.  ``robot``: the resolver's (its base joints' names), or None; ``give``:
    what to give instead.

    Raises:
        ResolverError: Naming the coordinates and their coupling (``field="params"``).
    """
    c = base_coupling(kin)
    loose = c < UNCOUPLED
    if not (loose.all() if every else loose.any()):
        return
    base_joints = robot.base_joints if robot is not None else ()
    names = ", ".join(
        f"{base_joints[i]!r} ({c[i]:.1e})" if i < len(base_joints) else f"{i} ({c[i]:.1e})"
        for i in np.flatnonzero(loose).tolist()
    )
    raise ResolverError(
        f"{resolver}: no motion of the arm moves base coordinate {names} (the share of "
        "its inertia coupled to the arm, below 1e-8: round-off), so lam_rel's scale, the "
        f"coupling at the start, is round-off; give {give}, or mount the arm on axes its "
        "motion moves",
        field="params",
    )


def tracking_scale(kin: Kinematics) -> float:
    r""":math:`s_J`: the largest singular value of :math:`J`."""
    return float(np.linalg.norm(kin.J, 2))
