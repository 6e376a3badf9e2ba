"""A resolver asked for one step's command, and what it returned checked: :func:`solve_step`.

The single run (:mod:`trep_pin.run`), a lockstep batch's runs solved one by
one (:mod:`trep_pin.batch`) and the kinematic rollout (:mod:`trep_pin.rollout`)
ask a resolver through :func:`solve_step`, so that a ``solve()`` that returns
something else than a :class:`~trep_pin.resolvers.Resolution` of ``n`` joint
velocities and named scalars stops the run with one message, whoever runs it.
A non-finite command is a command: the loop judges it (the run diverges).

A resolver of one's own is given its arrays read-only (:func:`read_only`): the
loop records the kinematics and the reference it was given and computes the
servo's gains from them, so a resolver that changed them in place (``p =
ref.p_d; p -= kin.p``) would change the record and the physics without a word;
it raises instead, with a note saying to copy.  The built-in resolvers, which
change nothing they are given, are spared the cost.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import DimensionError, ResolverError, add_note
from ..kinematics import Kinematics
from ..paths import Reference
from .base import Resolution, Resolver

__all__ = ["read_only", "solve_step"]

#: The diagnostic the joint-limit guard records (its task scaling factor): not a resolver's.
GUARD_DIAGNOSTIC = "limit_scale"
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
    if not _shipped(resolver):
        ref = read_only(kin, ref, v_ref)
    try:
        res = resolver.solve(kin, v_ref, ref)
    except ValueError as exc:
        if "read-only" in str(exc):
            add_note(
                exc,
                "trep-pin: a resolver is given its arrays read-only (the run records them); "
                "copy one before changing it: p = ref.p_d.copy()",
            )
        raise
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
        raw = np.asarray(res.dq)
        if raw.dtype.kind not in "iuf":  # strings, booleans, complex, objects (None -> nan)
            raise TypeError(f"got {_short(res.dq)} (dtype {raw.dtype}), expected real numbers")
        dq = np.asarray(raw, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ResolverError(
            f"{_who(resolver)} returned a Resolution whose dq is not {n} numbers: {exc}"
        ) from None
    if dq.shape != (n,):
        raise DimensionError(
            f"resolver {resolver!r} returned a command of shape {dq.shape}, expected ({n},)"
        )
    return dq, _checked_diagnostics(resolver, res.diagnostics)


def _checked_diagnostics(resolver: Resolver, diagnostics) -> dict:
    """A Resolution's diagnostics: a dict of real scalars, none named as the guard's."""
    if not isinstance(diagnostics, dict):
        raise ResolverError(
            f"{_who(resolver)} returned diagnostics of type {type(diagnostics).__name__}; expected a "
            "dict of names to numbers"
        )
    if GUARD_DIAGNOSTIC in diagnostics:
        raise ResolverError(
            f"{_who(resolver)} returned the diagnostic {GUARD_DIAGNOSTIC!r}: the name of the "
            "joint-limit guard's task scaling factor; give yours another name"
        )
    for key, val in diagnostics.items():
        if not (isinstance(key, str) and key.strip()):  # a column and a plot are named by it
            raise ResolverError(
                f"{_who(resolver)} returned a diagnostic named {key!r}; expected a name "
                "(a string, not blank)"
            )
        if not (isinstance(val, _SCALARS) or _real_0d(val)):
            raise ResolverError(
                f"{_who(resolver)} returned the diagnostic {key!r} = {_short(val)} "
                f"({type(val).__name__}); expected a real number"
            )
    return diagnostics


def read_only(kin: Kinematics, ref: Reference, v_ref: np.ndarray) -> Reference:
    """Make the arrays of ``kin`` and ``v_ref`` read-only in place (the loop's own, made
    for this step) and return ``ref`` with read-only views of its arrays (a path of one's
    own may write the next reference into the array it returned).  Field by field: about
    4 µs a step (a loop over the named tuple took twice that)."""
    for a in (kin.xi, kin.dxi, kin.q, kin.p, kin.J, kin.J_base, kin.H_b, kin.H_bm, kin.H_m):
        a.setflags(write=False)
    for a in (kin.K_b, kin.D_b, kin.J_vs, kin.n_b, kin.R, v_ref):
        if a is not None:
            a.setflags(write=False)
    p_d, v_d = np.asarray(ref.p_d).view(), np.asarray(ref.v_d).view()  # a path's lists too
    p_d.setflags(write=False)
    v_d.setflags(write=False)
    R_d = ref.R_d
    if R_d is not None:
        R_d = np.asarray(R_d).view()
        R_d.setflags(write=False)
    return Reference(ref.t, p_d, v_d, R_d)


def _shipped(resolver: Resolver) -> bool:
    """One of trep-pin's resolvers, its ``solve`` its class's: it changes nothing it is given."""
    return type(resolver).__module__.startswith("trep_pin.resolvers.") and "solve" not in getattr(
        resolver, "__dict__", ()
    )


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
