"""``recording.rrd`` written by a process forked before the run, which imports Rerun meanwhile.

Importing the Rerun SDK takes about as long as simulating the paper's 8 s
run (half a second on the CI machine), and a ``trep-pin run`` needs it only
at the end.  :class:`RecordingProcess` forks before the run: the child
imports :mod:`trep_pin.recording` on another core and waits; once the run
ended, the parent sends the trajectory and the child writes the recording
while the parent writes ``timeseries.csv``.  The child has the experiment
as it was built (forked with it); what the run changed travels in the
trajectory.

Where the child cannot do it — no ``fork`` (not Linux), not the main
thread, its import or its write failed, it died or did not answer — the
parent writes the recording itself, as it would without a child: the file
is the same either way, and so is an error (the parent's own write raises
it).  The parent waits for the child at most :data:`READY_TIMEOUT` to be
ready and :data:`WRITE_TIMEOUT` to write, and :data:`SIGNAL_GRACE` once a
stop signal is held (a stopped or hung child does not hold the command).
The stop signals are blocked while it forks (a signal raised in Python's
at-fork hooks was dropped, the next runs run); the child ignores them (the
parent holds them back while it writes the files,
:func:`trep_pin.signals.deferred`), closes what it inherited but its pipes
(the run folder's lock among them: it outlived a killed parent), dies with
its parent and leaves when the parent closes its pipe.
"""

from __future__ import annotations

import io
import os
import pickle
import select
import signal
import struct
import sys
import threading
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from .signals import held

if TYPE_CHECKING:
    from .experiment import Experiment
    from .trajectory import Trajectory

__all__ = ["RecordingProcess", "forked_writer"]

#: Longest wait [s] for the child to have imported Rerun once the parent needs it.
READY_TIMEOUT = 30.0
#: Longest wait [s] for the child's write (a recording of an hour takes about 30 s).
WRITE_TIMEOUT = 600.0
#: Longest wait [s] for the child once a stop signal is held (it writes in about 0.1 s).
SIGNAL_GRACE = 3.0
_READY, _WRITTEN, _FAILED = b"R", b"W", b"F"
_LENGTH = struct.Struct("<Q")
_STOP_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


class RecordingProcess:
    """A forked child that writes one run's ``recording.rrd`` (see the module's text).

    ::

        worker = RecordingProcess.start(exp)      # None where it cannot fork
        tr = simulate(exp)
        if worker is not None and worker.send(path, tr, recipe_text, **options):
            ...                                   # write the other files meanwhile
            log = worker.result()                 # None: not written, write it here
        worker.close()
    """

    def __init__(self, pid: int, jobs: int, answers: int, robot: object) -> None:
        self.pid = pid
        self._jobs = jobs  # the parent's end of the job pipe
        self._answers = answers  # the parent's end of the answer pipe
        self._robot = robot
        self._sent = False  # the job given, its answer not read
        self._answered = False  # the child answered: it leaves by itself

    @classmethod
    def start(cls, exp: Experiment) -> RecordingProcess | None:
        """Fork the child for ``exp``'s run; None where it cannot (then write in-process)."""
        if not (sys.platform.startswith("linux") and hasattr(os, "fork")):
            return None
        if threading.current_thread() is not threading.main_thread():
            return None
        job_r, job_w = os.pipe()
        ans_r, ans_w = os.pipe()
        parent = os.getpid()
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
        try:
            pid = os.fork()
        except OSError:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
            for fd in (job_r, job_w, ans_r, ans_w):
                os.close(fd)
            return None
        if pid == 0:  # the child: never returns
            code = 1
            try:
                for signum in _STOP_SIGNALS:
                    signal.signal(signum, signal.SIG_IGN)
                signal.pthread_sigmask(signal.SIG_SETMASK, mask)
                _detach(parent, (job_r, ans_w))
                _serve(exp, job_r, ans_w)
                code = 0
            finally:
                os._exit(code)
        os.close(job_r)
        os.close(ans_w)
        worker = cls(pid, job_w, ans_r, exp.robot)
        try:  # a stop signal that came meanwhile is raised here
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        except BaseException:
            worker.close()
            raise
        return worker

    def send(self, path: Path, tr: Trajectory, recipe_text: str | None, **options) -> bool:
        """Give the child the recording to write: ``write_recording(path, tr, exp,
        recipe_text, **options)``.  False if it cannot take it (then write it here)."""
        if self._jobs < 0 or not _wait_for(self._answers, _READY, READY_TIMEOUT):
            self.close()  # not ready: it hangs, or it died
            return False
        robot = self._robot

        class _Pickler(pickle.Pickler):
            def persistent_id(self, obj):  # the robot: the child's own copy
                return "robot" if obj is robot else None

        buffer = io.BytesIO()
        try:
            _Pickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(
                (str(path), tr, recipe_text, options)
            )
            payload = buffer.getvalue()
            _write_all(self._jobs, _LENGTH.pack(len(payload)) + payload)
        except (OSError, pickle.PicklingError, TypeError, AttributeError):
            return False
        self._sent = True
        return True

    def result(self) -> str | None:
        """Wait for the child: what native code printed meanwhile if it wrote the file
        (its Python warnings issued here, as the write's here would be), None if it did
        not (then write it here)."""
        if not self._sent:
            return None
        self._sent = False
        if not _readable(self._answers, WRITE_TIMEOUT):
            self.close()  # stopped, hung, or the user asked to stop: written here
            return None
        try:
            head = _read_exactly(self._answers, 1 + _LENGTH.size)
            self._answered = head is not None
            if head is None or head[:1] != _WRITTEN:
                return None
            (size,) = _LENGTH.unpack(head[1:])
            answer = _read_exactly(self._answers, size)
            if answer is None:
                return None
            log, caught = pickle.loads(answer)
        except (OSError, pickle.UnpicklingError, EOFError, ValueError):
            return None
        _issue(caught)
        return log

    def close(self) -> None:
        """End the child (it leaves at once unless it is writing) and reap it."""
        if self._jobs < 0:
            return
        for fd in (self._jobs, self._answers):
            os.close(fd)
        self._jobs = self._answers = -1
        if self._answered is False:  # not asked, or asked and not answered: not waited for
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        _reap(self.pid)

    def __enter__(self) -> RecordingProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@contextmanager
def forked_writer(exp: Experiment, wanted: bool = True) -> Iterator[RecordingProcess | None]:
    """:meth:`RecordingProcess.start` for ``exp`` if ``wanted`` (else None), closed at the
    end of the block."""
    worker = RecordingProcess.start(exp) if wanted else None
    try:
        yield worker
    finally:
        if worker is not None:
            worker.close()


def _detach(parent: int, keep: tuple[int, ...]) -> None:
    """The child: die with the parent (Linux's ``PR_SET_PDEATHSIG``), and close every file
    descriptor but 0-2 and ``keep`` (the run folder's lock, held by an inherited copy,
    outlived a killed parent and refused the next run)."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # the parent died before the line above
        os._exit(1)
    try:
        fds = [int(name) for name in os.listdir("/proc/self/fd")]
    except OSError:
        fds = []
    for fd in fds:
        if fd > 2 and fd not in keep:
            try:
                os.close(fd)
            except OSError:
                pass


def _serve(exp: Experiment, jobs: int, answers: int) -> None:
    """The child: import, say ready, write the one recording it is sent, answer."""
    from .folders.output import held_stderr
    from .recording import write_recording

    _write_all(answers, _READY)
    head = _read_exactly(jobs, _LENGTH.size)
    if head is None:  # the parent closed the pipe: nothing to write
        return
    payload = _read_exactly(jobs, _LENGTH.unpack(head)[0])
    if payload is None:
        return

    class _Unpickler(pickle.Unpickler):
        def persistent_load(self, pid):
            if pid != "robot":
                raise pickle.UnpicklingError(f"unknown persistent id {pid!r}")
            return exp.robot

    try:
        path, tr, recipe_text, options = _Unpickler(io.BytesIO(payload)).load()
        with held_stderr() as log, warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")  # the parent's filters judge them
            write_recording(Path(path), tr, exp, recipe_text, **options)
        answer = pickle.dumps((log[0], [_warning(w) for w in caught]))
    except BaseException:  # noqa: BLE001 - the parent writes it again and raises what it raises
        _write_all(answers, _FAILED + _LENGTH.pack(0))
        return
    _write_all(answers, _WRITTEN + _LENGTH.pack(len(answer)) + answer)


def _warning(w: warnings.WarningMessage) -> tuple:
    """A warning the child caught, as the parent issues it again (its category by name where
    it does not pickle)."""
    category = w.category
    try:
        pickle.dumps(category)
    except Exception:  # noqa: BLE001 - a class defined where the parent cannot find it
        category = UserWarning
    return str(w.message), category, w.filename, w.lineno


def _issue(caught: list[tuple]) -> None:
    """The child's warnings issued here, as if raised here at their place (the filters and
    the once-per-place registry of the module there apply)."""
    for message, category, filename, lineno in caught:
        module = next(
            (m for m in list(sys.modules.values()) if getattr(m, "__file__", None) == filename),
            None,
        )
        where = vars(module) if module is not None else _ELSEWHERE
        warnings.warn_explicit(
            message,
            category,
            filename,
            lineno,
            module=where.get("__name__", "trep_pin"),
            registry=where.setdefault("__warningregistry__", {}),
        )


#: The registry of warnings from a file no module here was loaded from.
_ELSEWHERE: dict = {}


def _wait_for(fd: int, token: bytes, timeout: float) -> bool:
    """True once ``token`` is read from ``fd`` within ``timeout`` seconds."""
    return _readable(fd, timeout) and _read_exactly(fd, len(token)) == token


def _readable(fd: int, timeout: float) -> bool:
    """Whether ``fd`` has something to read (or its end) within ``timeout`` seconds, and
    within :data:`SIGNAL_GRACE` of a stop signal held meanwhile."""
    start = time.monotonic()
    signalled = None
    while True:
        now = time.monotonic()
        if held() and signalled is None:
            signalled = now
        end = (
            start + timeout if signalled is None else min(start + timeout, signalled + SIGNAL_GRACE)
        )
        if now >= end:
            return False
        ready, _, _ = select.select([fd], [], [], min(0.1, end - now))
        if ready:
            return True


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _read_exactly(fd: int, size: int) -> bytes | None:
    """``size`` bytes from ``fd``, None at the end of the pipe before them."""
    chunks, left = [], size
    while left:
        chunk = os.read(fd, min(left, 1 << 20))
        if not chunk:
            return None
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def _reap(pid: int) -> None:
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:
        pass
