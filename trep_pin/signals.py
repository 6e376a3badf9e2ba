"""Stopping cleanly: SIGINT, SIGTERM and SIGHUP stop a run alike, never in the middle
of its files.

The command line handles these signals with :func:`stop_signals`: each
raises :class:`Stop`, a :class:`KeyboardInterrupt`, so that the control loop
ends the run as it does on Ctrl-C (the run is kept, marked ``interrupted``)
and no further run starts.  While a folder's files are written, the signals
are held back by :func:`deferred` and delivered once the folder is complete.
A run holds them from its start to its files' end (its judging, its
convergence check's set-up: a signal there once lost the run whole) but for
its control loop's steps, :func:`interruptible`, where they stop it at once.
A signal that is ignored when the command starts (``nohup``, a background
job's SIGINT) stays ignored.

Exit statuses follow the shell's convention, 128 + the signal number: 130
after SIGINT (Ctrl-C), 143 after SIGTERM (``kill``, a batch scheduler's time
limit, ``docker stop``), 129 after SIGHUP (the terminal closed); see
:func:`exit_status`.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import import_module

__all__ = [
    "STOP_SIGNALS",
    "Deferred",
    "Stop",
    "deferred",
    "exit_status",
    "held",
    "holding",
    "import_held",
    "interruptible",
    "interrupted_by",
    "last_signal",
    "received",
    "signal_name",
    "stop_signals",
]

#: The signals that stop a run cleanly (SIGHUP where the system has it).
STOP_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)

_received: list[int] = []  # stop signals received under stop_signals(), in order
_holding: list[Deferred] = []  # the deferred() blocks open, innermost last
_open: list[bool] = []  # interruptible() blocks open: a held signal raises now


class Stop(KeyboardInterrupt):
    """A stop signal: a :class:`KeyboardInterrupt` that says which signal it was.

    Attributes:
        signum: One of :data:`STOP_SIGNALS`.
    """

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(signal_name(signum))


def signal_name(signum: int) -> str:
    """``SIGINT``, ``SIGTERM``, ..."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _install(handler) -> dict:
    """``handler`` for the stop signals not ignored now; returns the handlers it replaced."""
    old = {}
    for s in STOP_SIGNALS:
        if signal.getsignal(s) != signal.SIG_IGN:
            old[s] = signal.signal(s, handler)
    return old


@contextmanager
def stop_signals() -> Iterator[None]:
    """Within the block, the stop signals raise :class:`Stop` (and are recorded).

    Signals ignored on entry stay ignored.  Outside the main thread (where
    Python cannot handle signals) it does nothing.
    """
    if not _main_thread():
        yield
        return

    def handler(signum, frame):
        _received.append(signum)
        raise Stop(signum)

    _received.clear()
    old = _install(handler)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def received() -> tuple[int, ...]:
    """Every stop signal received under :func:`stop_signals`, in order: one more than a
    command handled was raised where Python drops what is raised (a garbage collector's
    callback), and no further run should start."""
    return tuple(_received)


def last_signal() -> int | None:
    """The last stop signal received under :func:`stop_signals`, or None."""
    return _received[-1] if _received else None


def interrupted_by(tr) -> int | None:
    """The signal that interrupted a run, or None.

    Args:
        tr: A :class:`~trep_pin.trajectory.Trajectory`; when SIGTERM stopped it,
            its ``reason`` is made to say so.  The signal is the one its control
            loop was stopped by (:attr:`~trep_pin.trajectory.Trajectory.stop_signal`:
            a :class:`Stop` says which; a plain ``KeyboardInterrupt`` is SIGINT), not
            the last one received, which may be an earlier command's in this process;
            for a trajectory without it, the last one received, else SIGINT.
    """
    if not tr.interrupted:
        return None
    signum = getattr(tr, "stop_signal", None) or last_signal() or signal.SIGINT
    if signum != signal.SIGINT:
        t = float(tr.t[-1]) if len(tr.t) else 0.0
        tr.reason = f"stopped by {signal_name(signum)} after t = {t:.3f} s"
    return signum


def exit_status(signum: int | None = None) -> int:
    """128 + the signal number: 130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP.

    Args:
        signum: The signal; default the last one received, else SIGINT (a
            :class:`KeyboardInterrupt` raised without a signal).
    """
    if signum is None:
        signum = last_signal() or signal.SIGINT
    return 128 + int(signum)


@dataclass
class Deferred:
    """The stop signals that arrived during a :func:`deferred` block, in order."""

    pending: list[int] = field(default_factory=list)

    @property
    def signum(self) -> int | None:
        """The first one, or None."""
        return self.pending[0] if self.pending else None


@contextmanager
def deferred(what: str = "the files") -> Iterator[Deferred]:
    """Hold the stop signals back until the block ends, then deliver the first one.

    Repeated signals (a second Ctrl-C) are held too.  When the block ends
    normally the previous handlers are restored and the first held signal is
    raised again (:func:`signal.raise_signal`): a Python handler then raises
    (:class:`Stop`, :class:`KeyboardInterrupt`) from the ``with`` statement,
    a default SIGTERM ends the process; either way after the files are
    complete.  When the block raises, its exception goes on and the held
    signals are dropped (the command stops anyway).  Outside the main thread
    nothing is deferred.

    Args:
        what: What is being written, for the one line printed on the first
            held signal.
    """
    held = Deferred()
    if not _main_thread():
        yield held
        return

    def handler(signum, frame):
        if _open:  # a control loop's steps (interruptible): the run stops now
            _received.append(signum)
            raise Stop(signum)
        if not held.pending:
            note = f"trep-pin: {signal_name(signum)}: stopping once {what} are complete\n"
            try:  # os.write: no buffered stream to re-enter from a signal handler
                os.write(2, note.encode())
            except OSError:
                pass
        held.pending.append(signum)

    old = _install(handler)
    _holding.append(held)
    try:
        yield held
    except BaseException:
        _holding.remove(held)
        for s, h in old.items():
            signal.signal(s, h)
        raise
    _holding.remove(held)
    for s, h in old.items():
        signal.signal(s, h)
    if held.pending:
        signal.raise_signal(held.pending[0])


def holding() -> bool:
    """Whether a :func:`deferred` block holds the stop signals now (in this thread): a
    KeyboardInterrupt raised there is no signal's."""
    return bool(_holding) and _main_thread() and not _open


def held() -> list[int]:
    """The stop signals the innermost :func:`deferred` block holds now (empty outside one):
    for a wait that should give up once the user has asked to stop."""
    return list(_holding[-1].pending) if _holding else []


@contextmanager
def interruptible() -> Iterator[None]:
    """Within a :func:`deferred` block, a block that the stop signals stop at once: a
    run's control loop, which ends the run as interrupted on the :class:`Stop` raised.

    A signal held before the block (after the run was built, say) is raised at its
    start, and delivered: the enclosing block does not raise it again.  Outside a
    :func:`deferred` block (or the main thread) the signals raise anyway: nothing to do.
    """
    if not (_holding and _main_thread()):
        yield
        return
    held = _holding[-1]
    if held.pending:
        signum = held.pending.pop(0)
        _received.append(signum)
        raise Stop(signum)
    _open.append(True)
    try:
        yield
    finally:
        _open.pop()


def import_held(name: str):
    """``import name``, the stop signals held until it is imported, then delivered.

    Some libraries guard their optional imports with ``except BaseException``
    (trimesh, which yourdfpy imports, in 46 places): a Ctrl-C in the half second
    they take to import was swallowed there, and the command ran every run to its
    end.  Held, it stops the command once the import is done.
    """
    module = sys.modules.get(name)
    if module is not None:
        return module
    with deferred(f"{name}'s imports"):
        module = import_module(name)
    return module
