"""The path's references for the control loop, many rows at a time.

The path does not depend on the state: :func:`references` asks it for the
rows of the run's steps in chunks (``reference_many`` / ``sample_many`` where
the path computes many rows at once, the same numbers as one at a time), each
row checked (:func:`checked_rows`), and the loop (and the batch) take them one
per step.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from .exceptions import DimensionError, SimulationError
from .paths import Reference, ReferencePath, sampled

__all__ = ["checked_rows", "chunk_times", "many_rows", "references"]


def references(
    path: ReferencePath,
    oriented: bool,
    dt: float,
    steps: int,
    size: int = 200,
    m: int | None = None,
):
    """The path's :class:`~trep_pin.paths.Reference` at ``i * dt`` for ``i`` in ``range(steps)``.

    A :class:`~trep_pin.paths.ReferencePath` that computes many rows at once
    (``reference_many``, ``sample_many``: the same numbers as one at a time) is
    asked ``size`` rows at a time; any other path one time at a time
    (:func:`_batched`).  With ``m`` (the task's coordinates) each row is checked
    (:func:`checked_rows`): a path of one's own that gives rows of another size
    or non-finite ones fails the run where it does, saying so.
    """
    many = many_rows(path, oriented)
    if many is not None:
        for start in range(0, steps, size):
            t = chunk_times(start, size, steps, dt)
            rows = many(t) if m is None else checked_rows(path, t, many(t), m)
            R_d = rows[2] if oriented else [None] * t.size
            yield from map(Reference, t.tolist(), rows[0], rows[1], R_d)
        return
    yield from _batched(path, oriented, dt, steps, size, m)


def checked_rows(path, t: np.ndarray, rows: tuple, m: int) -> tuple:
    """``rows``, what ``path`` gave for the times ``t`` (positions, velocities and, for an
    oriented task, rotations), as float arrays of ``t.size`` rows of ``m`` values, checked.

    Raises:
        DimensionError: Not one row of ``m`` positions and velocities per time.
        SimulationError: A position or velocity that is not finite (a resolver would be
            blamed for the non-finite command it makes of it).
    """
    p, v = np.asarray(rows[0], dtype=float), np.asarray(rows[1], dtype=float)
    want = (t.size, m)
    if p.shape != want or v.shape != want or (len(rows) > 2 and len(rows[2]) != t.size):
        raise DimensionError(
            f"path: {type(path).__name__} gave positions of shape {p.shape} and velocities of "
            f"shape {v.shape} for {t.size} time(s) from t = {t[0]:.3f} s; expected {want} "
            f"each (the task has {m} coordinates)",
            field="path",
        )
    finite = np.isfinite(p).all(axis=1) & np.isfinite(v).all(axis=1)
    if not finite.all():
        i = int(np.argmin(finite))
        raise SimulationError(
            f"path: {type(path).__name__} gave a reference that is not finite at "
            f"t = {t[i]:.3f} s: p_d = {p[i].tolist()}, v_d = {v[i].tolist()}",
            field="path",
        )
    return (p, v, *rows[2:])


def chunk_times(start: int, size: int, steps: int, dt: float) -> np.ndarray:
    """The times of steps ``start`` to ``start + size`` (the last chunk shorter) [s]: where
    :func:`references` asks a path for many rows at once (the batch too: the same numbers)."""
    return np.arange(start, min(start + size, steps)) * dt


def many_rows(path, oriented: bool) -> Callable | None:
    """The path's method that computes many rows at once (``reference_many`` for an
    oriented task, ``sample_many`` otherwise), or None where it has none that agrees with
    its one-at-a-time method (:func:`_computes_many`)."""
    one, name = ("reference", "reference_many") if oriented else ("sample", "sample_many")
    if isinstance(path, ReferencePath) and _computes_many(type(path), one, name):
        return getattr(path, name)
    return None


def _computes_many(cls: type, one: str, many: str) -> bool:
    """Whether ``cls.<many>`` computes rows at once and agrees with ``cls.<one>``: defined
    below :class:`ReferencePath`, by the class that defines ``<one>`` or a subclass of it
    (a subclass that changes ``<one>`` only is asked one time at a time)."""

    def owner(name: str) -> type:
        return next(c for c in cls.__mro__ if name in c.__dict__)

    return owner(many) is not ReferencePath and issubclass(owner(many), owner(one))


def _batched(
    path, oriented: bool, dt: float, steps: int, size: int = 200, m: int | None = None
) -> Iterator[Reference]:
    """``path.reference(i * dt)`` for ``i`` in ``range(steps)``, computed ``size`` at a time.

    The path does not depend on the state, and a tight loop over it runs
    faster than its calls spread through the control loop.  An exception in
    the path (with ``m``, a row that :func:`checked_rows` refuses) is raised at
    the step that asked for that value.
    """
    for start in range(0, steps, size):
        batch = []
        try:
            for i in range(start, min(start + size, steps)):
                t = i * dt
                ref = Reference(t, *(_referenced(path, t) if oriented else sampled(path, t, m)))
                if m is not None:
                    rows = ([ref.p_d], [ref.v_d], [ref.R_d]) if oriented else ([ref.p_d], [ref.v_d])
                    p, v, *_ = checked_rows(path, np.array([t]), rows, m)
                    ref = ref._replace(p_d=p[0], v_d=v[0])
                batch.append(ref)
        except Exception:
            yield from batch
            raise
        yield from batch


def _referenced(path, t: float) -> tuple:
    """``path.reference(t)``, checked to be ``(p_d, v_d, R_d)``."""
    got = path.reference(t)
    if not (isinstance(got, (tuple, list)) and len(got) == 3):
        raise DimensionError(
            f"path: {type(path).__name__}.reference({t:g}) returned {got!r}; expected "
            "(p_d, v_d, R_d)",
            field="path",
        )
    return got
