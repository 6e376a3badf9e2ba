r"""Lockstep batches: B runs of one robot advanced together, each its own experiment.

:func:`simulate_batch` runs experiments as :func:`trep_pin.run.simulate`
runs each, and returns what each returns: its trajectory, or the exception
of its code with what it recorded as ``exc.trajectory``.  Experiments that
share a robot's structure, a control period and a length run in batches
of ``batch_size`` in lockstep (:mod:`.loop`): the controller, the servo and
the bookkeeping in NumPy over the batch, Pinocchio once per member
(:mod:`.kinematics`, :mod:`.physics`), the built-in ``pinv`` and
``pinv_sc`` resolvers in their batched form (:mod:`.resolvers`) and any
other resolver member by member.  What the batch does not step as a run
steps itself (another integrator than ``verlet``, energy tracking, no
servo, a coupled base, a subclass of the simulator, its servo, the robot
or its task: :func:`~.physics.why_alone`) runs alone, and so do
fewer than :data:`MIN_BATCH` experiments of one kind.  Each run's
trajectory is the one it records alone, to 1e-12 (``tests/test_batch.py``).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable

import numpy as np

from ..exceptions import SimulationError
from ..experiment import Experiment
from ..run import simulate
from ..trajectory import Status, Trajectory
from .loop import run_lockstep
from .members import Members, prepare
from .physics import why_alone
from .record import record_bytes

__all__ = ["DEFAULT_BATCH", "MIN_BATCH", "LockstepWarning", "check_batch_size", "simulate_batch"]

#: Members of a batch unless told otherwise.
DEFAULT_BATCH = 64
#: Fewer experiments of one kind than this run alone: the batch's bookkeeping per step
#: costs more than it saves on two or three runs.
MIN_BATCH = 4


def _free_memory() -> int | None:
    """Bytes of memory available, where the system says (else None)."""
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


class LockstepWarning(UserWarning):
    """Runs that :func:`simulate_batch` runs one by one where a batch would not step them as
    they step themselves: their results are the same, their speed that of runs alone."""


def check_batch_size(size, exp: Experiment | None = None) -> int:
    """``size`` as a batch size: a positive integer whose runs' records fit in half the
    memory available (checked with ``exp``'s robot and length).

    Raises:
        SimulationError: It is not a positive integer, or too large for the memory.
    """
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1:
        raise SimulationError(f"batch size: expected a positive integer, got {size!r}")
    size = int(size)
    free = _free_memory()
    if exp is not None and free is not None:
        need = record_bytes(exp.robot, size, exp.steps + 1)
        if need > free // 2:
            fits_in = max(1, int(size * (free // 2) / need))
            raise SimulationError(
                f"batch size {size}: the records of {size} runs of {exp.steps} steps take "
                f"{need / 1e9:.2f} GB, more than half the memory available "
                f"({free / 1e9:.2f} GB); use {fits_in} or fewer"
            )
    return size


def _key(exp: Experiment) -> tuple:
    """Experiments with one key can share a batch."""
    r = exp.robot
    return (
        r.model.nq,
        r.model.nv,
        tuple(r.base_joints),
        tuple(r.arm_joints),
        r.task.axes,
        r.frame_id,
        exp.simulator.control_period,
        exp.steps,
    )


def _alone(exp: Experiment) -> Trajectory | BaseException:
    try:
        return simulate(exp)
    except Exception as exc:  # noqa: BLE001 - handed back, as a batch member's error
        return exc


def simulate_batch(
    exps: list[Experiment],
    batch_size: int = DEFAULT_BATCH,
    progress: Callable[[int, int], None] | None = None,
) -> list[Trajectory | BaseException]:
    """Run ``exps``; for each its trajectory or the exception its run raised.

    Args:
        exps: The experiments, each used by one run only (their resolvers and
            simulators are set up and stepped).
        batch_size: Members of a batch at most (:func:`check_batch_size`).
        progress: Called as ``progress(step, steps)`` during each batch.

    Warns:
        LockstepWarning: Experiments the batch does not step as they step
            themselves (:func:`~.physics.why_alone`) run one by one; once per
            reason.

    Ctrl-C (SIGTERM) ends the runs going on as interrupted (as in
    :func:`~trep_pin.run.simulate`) and starts no further run: those come back
    interrupted, without rows.

    Raises:
        SimulationError: A bad batch size (nothing is run).
    """
    batch_size = check_batch_size(batch_size)
    _check_own_parts(exps)
    out: list = [None] * len(exps)
    groups: dict[tuple, list[int]] = {}
    alone: dict[str, list[int]] = {}  # why_alone -> the experiments it holds back
    for i, exp in enumerate(exps):
        why = why_alone(exp.simulator)
        if why:
            alone.setdefault(why, []).append(i)
        else:
            groups.setdefault(_key(exp), []).append(i)
    for idx in groups.values():
        check_batch_size(batch_size, exps[idx[0]])
    try:
        for lockstep, part in _parts(exps, out, alone, groups, batch_size):
            if lockstep:
                results = run_lockstep(Members([exps[i] for i in part]), progress)
            else:
                results = [_alone(exps[i]) for i in part]
            for i, res in zip(part, results):
                out[i] = res
            if any(isinstance(res, Trajectory) and res.interrupted for res in results):
                break  # Ctrl-C (SIGTERM): no further run starts, as in `trep-pin run`
    except KeyboardInterrupt:  # between two runs' loops: the runs not started say so
        pass
    return [_not_started(exps[i]) if res is None else res for i, res in enumerate(out)]


def _check_own_parts(exps: list[Experiment]) -> None:
    """Each experiment, its resolver and its simulator given once: members step together,
    so two that share one would share its state, where runs one after the other reset it."""
    for what in ("experiment", "resolver", "simulator"):
        seen: dict[int, int] = {}
        for i, exp in enumerate(exps):
            obj = exp if what == "experiment" else getattr(exp, what)
            j = seen.setdefault(id(obj), i)
            if j != i:
                raise SimulationError(
                    f"simulate_batch: experiments {j} and {i} share one {what} object; "
                    "each run needs its own (build each experiment anew)"
                )


def _parts(exps, out, alone, groups, batch_size):
    """The runs in the order they run: ``(False, [i])`` for a run alone, ``(True,
    indices)`` for a batch's members (those whose start raises are set in ``out`` here)."""
    for why, idx in alone.items():
        warnings.warn(
            f"runs with {why} run one by one, not in lockstep batches "
            "(the same results, without the batch's speed)",
            LockstepWarning,
            stacklevel=3,
        )
        yield from ((False, [i]) for i in idx)
    for idx in groups.values():
        if len(idx) < MIN_BATCH:
            yield from ((False, [i]) for i in idx)
            continue
        ready = []
        for i in idx:
            try:
                prepare(exps[i])
                ready.append(i)
            except Exception as exc:  # noqa: BLE001 - the run would raise it at its start
                out[i] = exc
        for start in range(0, len(ready), batch_size):
            yield True, ready[start : start + batch_size]


def _not_started(exp: Experiment) -> Trajectory:
    """The trajectory of a run that a Ctrl-C (SIGTERM) kept from starting: no rows."""
    tr = Trajectory.allocate(exp.robot, 0)
    tr.end(Status.INTERRUPTED, "not started: interrupted by the user before its turn")
    return tr.trim()
