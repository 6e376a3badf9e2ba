r"""The built-in resolvers over a batch: :class:`~trep_pin.resolvers.Pinv` and
:class:`~trep_pin.resolvers.PinvSC` (cofactor and square forms), each member with its own
parameters.

:func:`batched_form` says whether a resolver has a batched form: its exact
class is one of these (a subclass may change :meth:`solve`) and, for
``pinv_sc``, its form is the cofactor (``n - m = k = 1``) or the square
:math:`J_{vs}` one.  The arithmetic is that of
:func:`~trep_pin.resolvers.forms.pinv_apply` and
:meth:`PinvSC.null_motion <trep_pin.resolvers.PinvSC.null_motion>`, elementwise
or as stacked ``matmul`` and ``numpy.linalg.solve`` (one product, one LAPACK
call per member).  A member whose :math:`JJ^T` (or :math:`J_{vs}`) is
singular is solved by its resolver alone, as its run would.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..resolvers import Pinv, PinvSC, Resolver
from .kinematics import BatchKinematics, mat_vec
from .physics import own_methods

__all__ = ["FormGroups", "batch_constants", "batched_form", "solve_batch", "solve_rows"]


def batched_form(resolver: Resolver) -> str:
    """The key of the batched form of ``resolver`` (members with one key are solved
    together), or ``""`` when it has none (a resolver that replaces a method of its class
    on itself, :func:`~.physics.own_methods`, is solved by its own ``solve``)."""
    if own_methods(resolver):
        return ""
    if type(resolver) is Pinv:
        return "pinv"
    if type(resolver) is PinvSC and resolver.form != "projector":
        r = resolver.robot
        if r.n - r.m == 1 and r.k == 1:
            return f"pinv_sc:cofactor:{resolver.mode}"
        if r.n == r.m + r.k and resolver.mode != "exact":
            return f"pinv_sc:square:{resolver.mode}"
    return ""


class FormGroups:
    """The members of a batch by batched form (:func:`batched_form`; ``""``: none).

    Called with the active members, it gives for each form the rows of
    ``act`` that have it, their resolvers and their :func:`batch_constants`;
    computed once per set of members (a batch only loses members).

    Args:
        resolvers: Each member's resolver.
    """

    def __init__(self, resolvers: list[Resolver]):
        self.resolvers = resolvers
        self.forms = np.array([batched_form(x) for x in resolvers])
        self._of: tuple[bytes, list] = (b"", [])

    def __call__(self, act: np.ndarray) -> list[tuple[str, np.ndarray, list, dict]]:
        key = act.tobytes()
        if self._of[0] != key:
            forms, out = self.forms[act], []
            for form in np.unique(forms).tolist():
                rows = (forms == form).nonzero()[0]
                resolvers = [self.resolvers[b] for b in act[rows].tolist()]
                out.append((form, rows, resolvers, batch_constants(form, resolvers)))
            self._of = (key, out)
        return self._of[1]


def solve_rows(A: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r""":func:`trep_pin.linalg.solve` of each member, (B, n, n) and (B, n); and which
    members' ``A`` is singular (their rows are nan: solved alone)."""
    n = A.shape[-1]
    if n == 1:
        a = A[:, 0, 0]
        bad = a == 0.0
        return y / np.where(bad, 1.0, a)[:, None], bad
    if n == 2:
        a, c, d, e = A[:, 0, 0], A[:, 0, 1], A[:, 1, 0], A[:, 1, 1]
        dt = a * e - c * d
        bad = dt == 0.0
        dt = np.where(bad, 1.0, dt)
        b0, b1 = y[:, 0], y[:, 1]
        return np.stack(((e * b0 - c * b1) / dt, (a * b1 - d * b0) / dt), axis=1), bad
    return _lu_rows(A, y)


def _lu_rows(A: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``numpy.linalg.solve`` of each member (LAPACK ``gesv``), singular ones flagged."""
    try:
        return np.linalg.solve(A, y[:, :, None])[:, :, 0], np.zeros(A.shape[0], dtype=bool)
    except np.linalg.LinAlgError:
        out, bad = np.full(y.shape, np.nan), np.zeros(A.shape[0], dtype=bool)
        for i in range(A.shape[0]):
            try:
                out[i] = np.linalg.solve(A[i], y[i])
            except np.linalg.LinAlgError:
                bad[i] = True
        return out, bad


def _pinv(J: np.ndarray, v: np.ndarray, JJt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~trep_pin.resolvers.forms.pinv_apply` of each member; singular ones flagged."""
    x, bad = solve_rows(JJt, v)
    return mat_vec(J.transpose(0, 2, 1), x), bad


def batch_constants(key: str, resolvers: list[Resolver]) -> dict[str, np.ndarray]:
    """What :func:`solve_batch` reads of the members' resolvers (form ``key``) that a run
    does not change, in arrays: their gains :math:`G_b` and, in the modes ``constant``
    and ``proportional``, their :math:`b_b` (set by ``begin``, read at every step)."""
    if not key.startswith("pinv_sc:"):
        return {}
    out = {"G_b": np.stack([r.gains.G_b for r in resolvers])}
    if key.split(":")[2] in ("constant", "proportional"):
        out["b_b"] = np.array([r.b_b for r in resolvers])
    return out


def _b_b(resolvers: list[PinvSC], mode: str, det: np.ndarray, b_b) -> np.ndarray:
    """:meth:`PinvSC.b_b_of` of each member at its :math:`\\det J_{vs}` (``b_b``: their
    parameters, :func:`batch_constants`)."""
    if mode == "constant":
        return b_b
    if mode == "exact":
        with np.errstate(divide="ignore"):
            return np.where(det != 0.0, 1.0 / np.where(det != 0.0, det, 1.0), np.inf)
    if mode == "damped":
        lam = np.array([r.lam_of(abs(d)) for r, d in zip(resolvers, det.tolist())])
        return det / (det * det + lam * lam)
    return b_b * det


def solve_batch(
    key: str,
    resolvers: list[Resolver],
    kin: BatchKinematics,
    v_ref: np.ndarray,
    constants: dict[str, np.ndarray] | None = None,
) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """The commands (B, n) and diagnostics of members with the batched form ``key``, and
    which members must be solved alone (a singular matrix on the way); ``constants``:
    :func:`batch_constants` of ``resolvers``, computed here if not given."""
    J = kin.J
    JJt = np.matmul(J, J.transpose(0, 2, 1))
    if key == "pinv":
        dq, bad = _pinv(J, v_ref, JJt)
        return dq, {}, bad
    _, form, mode = key.split(":")
    if mode == "damped" and any(r._lam is None for r in resolvers):
        # the first step: each member's own solve fixes lam_rel's scale, and checks it
        return np.full(v_ref.shape[:1] + J.shape[2:], np.nan), {}, np.ones(J.shape[0], bool)
    c = batch_constants(key, resolvers) if constants is None else constants
    w = mat_vec(c["G_b"], kin.dxi)  # target of eq. (7) [N s]
    b = _b_b(resolvers, mode, kin.det_Jvs, c.get("b_b"))
    if form == "cofactor":
        dq_n = (b * w[:, 0])[:, None] * kin.n_b
        bad = np.zeros(J.shape[0], dtype=bool)
    else:  # square: b_b adj(J_vs)[:, m:] w = b_b det(J_vs) J_vs^-1 [0; w]
        y = np.concatenate((np.zeros(J.shape[:2]), w), axis=1)  # [0_m; w] per member
        x, bad = _lu_rows(kin.J_vs, y)
        bad |= kin.det_Jvs == 0.0
        dq_n = b[:, None] * (kin.det_Jvs[:, None] * x)
    dq_t, singular = _pinv(J, v_ref, JJt)
    return dq_t + dq_n, {"b_b": b}, bad | singular


Solver = Callable[..., tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]]
