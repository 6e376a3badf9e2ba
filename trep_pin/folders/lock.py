"""The lock of an output folder: ``.<name>.lock`` beside it, held while it is written.

:class:`FolderLock` holds an exclusive ``flock`` on the lock file; a second
writer is refused with :class:`~trep_pin.folders.FolderInUse`, which names
the holder (:class:`LockHolder`: pid, host, since when).  A lock file left
by a process that died (the kernel released its ``flock``) is taken over,
with a warning naming that process.
"""

from __future__ import annotations

import contextlib
import datetime
import errno
import json
import os
import socket
import warnings
from dataclasses import dataclass
from pathlib import Path

from .errors import FolderInUse, WriteError, reason_of

__all__ = ["FolderLock", "LockHolder"]


@dataclass(frozen=True)
class LockHolder:
    """Who holds (or held) a folder's lock."""

    pid: int
    host: str
    since: str  # ISO 8601, local time with offset
    command: str

    def __str__(self) -> str:
        return f"{self.command} (pid {self.pid} on {self.host}, since {self.since})"

    @classmethod
    def me(cls, command: str) -> LockHolder:
        now = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
        return cls(os.getpid(), socket.gethostname(), now, command)

    @classmethod
    def parse(cls, text: str) -> LockHolder | None:
        try:
            d = json.loads(text)
            return cls(int(d["pid"]), str(d["host"]), str(d["since"]), str(d["command"]))
        except (ValueError, KeyError, TypeError):
            return None

    def dumps(self) -> str:
        return json.dumps(
            {"pid": self.pid, "host": self.host, "since": self.since, "command": self.command}
        )

    def alive(self) -> bool:
        """True unless it is a process of this host that is gone."""
        if self.host != socket.gethostname():
            return True  # cannot tell
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True


def _flock(fd: int) -> bool | None:
    """Take an exclusive flock: True, False if another process holds it, None if unsupported."""
    try:
        import fcntl
    except ImportError:  # not a POSIX system
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    except OSError as exc:
        if exc.errno in (errno.EAGAIN, errno.EACCES):
            return False
        return None  # e.g. ENOLCK, EOPNOTSUPP: a file system without locks
    return True


class FolderLock:
    """The lock of an output folder: ``.<name>.lock`` beside it, held while it is written.

    Use as a context manager, or :meth:`acquire` / :meth:`release`.

    Args:
        target: The folder (it need not exist).
        command: What writes it, e.g. ``trep-pin run`` (shown to a refused writer).
        shown: The folder as messages name it (default ``target``).

    Raises:
        FolderInUse: Another process holds the lock.
        WriteError: The lock cannot be created (read-only location, ...).
    """

    def __init__(self, target: Path | str, command: str, shown: Path | str | None = None):
        self.target = Path(target)
        self.shown = Path(shown) if shown is not None else self.target
        self.path = self.target.parent / f".{self.target.name}.lock"
        self.command = command
        self.previous: LockHolder | None = None  # a dead holder whose lock was taken over
        self._fd: int | None = None

    def __repr__(self) -> str:
        return f"FolderLock({str(self.target)!r}, held={self._fd is not None})"

    def acquire(self) -> FolderLock:
        for _ in range(100):  # retried only when a releasing holder removed the file under us
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise WriteError(self.shown.parent, reason_of(exc), "nothing was written") from exc
            try:
                text, holder = self._take(fd)
                try:
                    same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
                except FileNotFoundError:
                    same = False
                if not same:
                    os.close(fd)
                    continue
                me = LockHolder.me(self.command)
                os.ftruncate(fd, 0)
                os.pwrite(fd, (me.dumps() + "\n").encode(), 0)
            except BaseException:
                os.close(fd)
                raise
            self._fd = fd
            if text.strip():
                self.previous = holder
                who = str(holder) if holder else "a process"
                warnings.warn(
                    f"{self.shown}: took over the lock left by {who}, which is no longer "
                    "running (it was stopped while writing there)",
                    stacklevel=3,
                )
            return self
        raise FolderInUse(self.shown, None, self.path)  # pragma: no cover - a lock storm

    def check(self) -> None:
        """Raise :class:`FolderInUse` if another running process holds the lock now; takes
        nothing (a command checks every folder it will write before its first run)."""
        try:
            fd = os.open(self.path, os.O_RDONLY)
        except OSError:  # no lock file (or none to read): acquire() says what is wrong
            return
        try:
            self._take(fd)
        finally:
            os.close(fd)  # a lock taken here goes with it

    def _take(self, fd: int) -> tuple[str, LockHolder | None]:
        """The flock on ``fd`` and what the lock file says; raises :class:`FolderInUse`
        where another running process holds it."""
        got = _flock(fd)
        text = os.pread(fd, 4096, 0).decode("utf-8", "replace")
        holder = LockHolder.parse(text) if text.strip() else None
        if got is False or (got is None and holder is not None and holder.alive()):
            raise FolderInUse(self.shown, holder, self.path)
        return text, holder

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            with contextlib.suppress(OSError):
                os.unlink(self.path)  # still holding the flock: nobody holds this file
        finally:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
