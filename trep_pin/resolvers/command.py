"""A resolver asked for one step's command, and what it returned checked: :func:`solve_step`.

The single run (:mod:`trep_pin.run`), a lockstep batch's runs solved one by
one (:mod:`trep_pin.batch`) and the kinematic rollout (:mod:`trep_pin.rollout`)
ask a resolver through :func:`solve_step`, so that a ``solve()`` that returns
something else than a :class:`~trep_pin.resolvers.Resolution` of ``n`` joint
velocities and named scalars stops the run with one message, whoever runs it.
A non-finite command is a command: the loop judges it (the run diverges).
"""

from __future__ import annotations

import numpy as np

from ..exceptions import DimensionError, ResolverError
from ..kinematics import Kinematics
from ..paths import Reference
from .base import Resolution, Resolver

__all__ = ["solve_step"]

#: Scalar types a diagnostic may have (``bool`` is an ``int``, ``numpy.float64`` a ``float``).
_SCALARS = (float, int, np.floating, np.integer)


def solve_step(
    resolver: Resolver, kin: Kinematics, v_ref: np.ndarray, ref: Reference, n: int
) -> tuple[np.ndarray, dict]:
    """``resolver.solve(kin, v_ref, ref)``: its command as floats of shape ``(n,)``, and its
    diagnostics.

    Raises:
        ResolverError: ``solve()`` returned something that is not a
            :class:`~trep_pin.resolvers.Resolution`, a ``dq`` that is not numbers, or
            diagnostics that are not a dict of real scalars.
        DimensionError: ``dq`` does not have ``n`` values.
        Exception: Whatever ``solve()`` raised; a ``SystemExit`` as a ResolverError (a
            resolver does not end the program: its run fails, its files written).
    """
    try:
        res = resolver.solve(kin, v_ref, ref)
    except SystemExit as exc:  # sys.exit() in solve(): an error of the run, not an exit
        raise ResolverError(
            f"{_who(resolver)} raised SystemExit({exc.code!r}); a resolver may not end the program"
        ) from exc
    if not isinstance(res, Resolution):
        raise ResolverError(
            f"{_who(resolver)} returned {type(res).__name__}; expected a trep_pin.Resolution "
            "(dq, diagnostics)"
        )
    try:
        dq = np.asarray(res.dq, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ResolverError(
            f"{_who(resolver)} returned a Resolution whose dq is not {n} numbers: {exc}"
        ) from None
    if dq.shape != (n,):
        raise DimensionError(
            f"resolver {resolver!r} returned a command of shape {dq.shape}, expected ({n},)"
        )
    diagnostics = res.diagnostics
    if not isinstance(diagnostics, dict):
        raise ResolverError(
            f"{_who(resolver)} returned diagnostics of type {type(diagnostics).__name__}; expected a "
            "dict of names to numbers"
        )
    for key, val in diagnostics.items():
        if not (isinstance(val, _SCALARS) or _real_0d(val)):
            raise ResolverError(
                f"{_who(resolver)} returned the diagnostic {key!r} = {_short(val)} "
                f"({type(val).__name__}); expected a real number"
            )
    return dq, diagnostics


def _who(resolver: Resolver) -> str:
    """The resolver's ``solve()``, named for a message (formed only when one is raised:
    :func:`solve_step` runs at every control step)."""
    return f"resolver {type(resolver).__name__}.solve()"


def _real_0d(value) -> bool:
    """A 0-d array of real numbers (what ``float(array)`` reads)."""
    return isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "biuf"


def _short(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
