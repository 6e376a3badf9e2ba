r"""Output folders: written whole or not at all, by one process at a time.

Every folder trep-pin writes (a run's, a comparison's, a sweep's, the
report's) goes through this module:

* **Names.**  A name that becomes a folder (a recipe's ``name``) must be one
  plain path component (:func:`name_problem`): not empty, not ``.`` or
  ``..``, no ``/``, not hidden, and not one of the names trep-pin gives its
  own temporary folders.
* **A lock.**  :class:`FolderLock` holds ``.<name>.lock`` beside the folder
  (an exclusive ``flock``) while it is written; a second writer is refused
  with :class:`FolderInUse`, which names the holder (pid, host, since when).
  A lock file left by a process that died (the kernel released its
  ``flock``) is taken over, with a warning naming that process.
* **Atomic replacement.**  :class:`OutputFolder` writes into
  ``<name>.incomplete`` beside the target and, once every file is written
  and synced, swaps it with the earlier folder in one ``rename``
  (``renameat2(RENAME_EXCHANGE)``; where the file system lacks it, two
  renames that the next writer completes or undoes).  The earlier folder
  is never deleted before the new one is complete; a process killed while
  writing leaves the earlier folder as it was and its own files in
  ``<name>.incomplete``, which the next writer removes.
* **Errors.**  A file that cannot be written (a read-only or full disk, a
  path that is not a folder) raises :class:`WriteError`, a one-line
  message naming the path and saying what was kept.

Single files that are rewritten in place (a sweep's ``sweep.json`` and
tables) are replaced atomically by :func:`atomic_file`.
"""

from __future__ import annotations

import contextlib
import ctypes
import datetime
import errno
import json
import os
import re
import shutil
import socket
import sys
import tempfile
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from .exceptions import TrepPinError

__all__ = [
    "COMPARE_MARKER",
    "INCOMPLETE",
    "REPLACED",
    "REPORT_MARKER",
    "RUN_MARKER",
    "SWEEP_MARKER",
    "FolderError",
    "FolderInUse",
    "FolderLock",
    "LockHolder",
    "OutputFolder",
    "WriteError",
    "atomic_file",
    "check_target",
    "is_temporary",
    "name_problem",
    "write_text_atomic",
]

#: Marker files that tell what wrote a folder.
RUN_MARKER = ".trep-pin-run"
COMPARE_MARKER = ".trep-pin-compare"
REPORT_MARKER = ".trep-pin-report"
SWEEP_MARKER = "sweep.json"
_OWNERS = {
    RUN_MARKER: "trep-pin run",
    COMPARE_MARKER: "trep-pin compare",
    REPORT_MARKER: "trep-pin report",
    SWEEP_MARKER: "trep-pin sweep",
}
#: Suffix of the folder being written, and of an earlier one being replaced.
INCOMPLETE = ".incomplete"
REPLACED = ".replaced"
_MAX_NAME_BYTES = 200  # a component may have 255; room for prefixes and suffixes


# ------------------------------------------------------------------ errors
class FolderError(TrepPinError):
    """An output folder that cannot be written.

    Attributes:
        path: The folder or file concerned.
    """

    def __init__(self, path: Path | str, message: str):
        self.path = Path(path)
        super().__init__(message)


class FolderInUse(FolderError):
    """The folder is being written by another process.

    Attributes:
        path: The folder.
        holder: Who holds its lock (None if the lock file was unreadable).
        lock: The lock file.
    """

    def __init__(self, path: Path | str, holder: LockHolder | None, lock: Path):
        self.holder, self.lock = holder, Path(lock)
        who = f"by {holder}" if holder else f"by another process (lock file {lock})"
        super().__init__(
            path,
            f"{path}: is being written {who}; wait until it ends, or choose another folder "
            "with --out",
        )


class WriteError(FolderError):
    """A file or folder that could not be written (read-only, disk full, not a folder, ...).

    Attributes:
        path: What could not be written.
        reason: Why (the system's words, e.g. ``No space left on device``).
        kept: What is on disk now (e.g. ``the earlier run in runs/a is kept``).
    """

    def __init__(self, path: Path | str, reason: str, kept: str = ""):
        self.reason, self.kept = reason, kept
        super().__init__(path, f"cannot write {path}: {reason}" + (f"; {kept}" if kept else ""))


def _reason(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return f"{type(exc).__name__}: {exc}"


# ------------------------------------------------------------------- names
def name_problem(name: object) -> str | None:
    """What makes ``name`` unfit as a folder name, or None if it is fit.

    A folder name is one path component: not empty, not ``.`` or ``..``, no
    ``/`` (or ``\\``), no control characters, no leading or trailing blanks,
    not hidden (a leading ``.``), not ending in ``.incomplete`` or
    ``.replaced`` (trep-pin's own temporary folders), at most 200 bytes.
    """
    if not isinstance(name, str):
        return f"is a {type(name).__name__}, not text"
    if name == "":
        return "is empty"
    if name == ".":
        return "is '.', the folder itself"
    if name == "..":
        return "is '..', the folder above"
    if Path(name).is_absolute():
        return "is an absolute path, not a name"
    if any(sep in name for sep in {"/", "\\", os.sep, os.altsep or "/"}):
        return "contains '/', so it is a path, not one folder name"
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        return "contains a control character"
    if name != name.strip():
        return "starts or ends with a blank"
    if name.startswith("."):
        return "starts with '.' (a hidden folder)"
    for suffix in (INCOMPLETE, REPLACED):
        if name.endswith(suffix):
            return f"ends with {suffix!r}, which trep-pin keeps for the folders it is writing"
    if len(name.encode("utf-8", "surrogateescape")) > _MAX_NAME_BYTES:
        return f"is longer than {_MAX_NAME_BYTES} bytes"
    return None


def check_target(path: Path | str) -> Path:
    """The absolute output folder ``path``; raises :class:`FolderError` if it cannot be one.

    Refused: a path whose last part is not a folder name (:func:`name_problem`:
    ``.``, ``..``, ``/``, ...) and the current folder or a folder holding it.
    """
    given = Path(path)
    target = Path(os.path.abspath(given))
    problem = name_problem(target.name) if target.name else "is the root of the file system"
    if problem is None:
        cwd = Path(os.path.realpath(os.getcwd()))
        real = Path(os.path.realpath(target.parent)) / target.name
        if real == cwd or real in cwd.parents:
            problem = "is the current folder, or holds it"
    if problem is not None:
        raise FolderError(
            given, f"{given}: not usable as an output folder: its name {problem}; choose another"
        )
    return target


# -------------------------------------------------------------------- lock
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
                raise WriteError(self.shown.parent, _reason(exc), "nothing was written") from exc
            try:
                got = _flock(fd)
                text = os.pread(fd, 4096, 0).decode("utf-8", "replace")
                holder = LockHolder.parse(text) if text.strip() else None
                if got is False or (got is None and holder is not None and holder.alive()):
                    raise FolderInUse(self.shown, holder, self.path)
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


# ------------------------------------------------------------ file system
def _fsync_tree(folder: Path) -> None:
    """Flush every file below ``folder``, and the folders, to the disk."""
    for root, _dirs, files in os.walk(folder):
        for name in files:
            fd = os.open(os.path.join(root, name), os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        _fsync_dir(Path(root))


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems cannot sync a folder
    finally:
        os.close(fd)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux ``renameat2``); False where it is not available."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p]
    renameat2.restype = ctypes.c_int
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _entries(folder: Path) -> list[str]:
    return sorted(os.listdir(folder))


def _relative(path: Path, folder: Path) -> Path | None:
    """``path`` relative to ``folder`` (both made absolute), or None if outside it."""
    try:
        return Path(os.path.abspath(path)).relative_to(os.path.abspath(folder))
    except ValueError:
        return None


def _remove(path: Path) -> bool:
    """Remove a folder tree; False if (some of) it could not be removed."""
    shutil.rmtree(path, ignore_errors=True)
    return not os.path.lexists(path)


def _write_fd2(text: str) -> None:
    if not text:
        return
    with contextlib.suppress(OSError):
        os.write(2, text.encode("utf-8", "replace"))


@contextlib.contextmanager
def _held_stderr() -> Iterator[list[str]]:
    """File descriptor 2 goes to memory in the block; yields ``[text]``, filled at the end."""
    log = [""]
    with contextlib.suppress(OSError, ValueError, AttributeError):
        sys.stderr.flush()
    try:
        held = os.memfd_create("trep-pin-log") if hasattr(os, "memfd_create") else None
        if held is None:
            held = os.open(tempfile.gettempdir(), os.O_TMPFILE | os.O_RDWR)
        saved = os.dup(2)
    except (OSError, AttributeError):  # cannot hold it: let it through
        yield log
        return
    os.dup2(held, 2)
    try:
        yield log
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.lseek(held, 0, os.SEEK_SET)
        chunks = []
        while chunk := os.read(held, 1 << 16):
            chunks.append(chunk)
        os.close(held)
        log[0] = b"".join(chunks).decode("utf-8", "replace")


# ----------------------------------------------------------- the folder
class OutputFolder:
    """A folder written whole: into ``<name>.incomplete``, then swapped into place.

    ::

        with OutputFolder("runs/a", RUN_MARKER) as folder:
            with folder.writing("summary.json") as path:
                path.write_text(...)
            replaced = folder.commit()

    On entry the lock is taken, leftovers of a killed writer are cleared and
    the target is checked: it may be absent, empty, or a folder of the same
    kind (holding ``marker``, or only files named in ``legacy``); anything
    else is refused, a non-empty folder trep-pin did not write and a folder
    of another kind included, as is a symbolic link.  Files are written into
    :attr:`tmp`.  :meth:`commit` syncs them and swaps the folder into
    place; leaving the block without it (an error, Ctrl-C) removes
    :attr:`tmp` and leaves the target as it was.

    Args:
        target: The folder to write.
        marker: The marker file of its kind (:data:`RUN_MARKER`, ...), written
            first into the new folder.
        legacy: Names that a folder written before markers existed may hold
            (it is then taken as one of this kind).

    Attributes:
        target: The folder (absolute).
        tmp: Where the files are written until :meth:`commit`.
        existed: The target held an earlier folder of this kind on entry.
        notes: What was cleaned up on entry (also given as warnings).
    """

    def __init__(self, target: Path | str, marker: str, legacy: frozenset[str] = frozenset()):
        self.given = Path(target)
        self.target = check_target(target)
        self.marker = marker
        self.owner = _OWNERS.get(marker, "trep-pin")
        self.legacy = frozenset(legacy)
        self.tmp = self.target.parent / f"{self.target.name}{INCOMPLETE}"
        self._old = self.target.parent / f"{self.target.name}{REPLACED}"
        self.lock = FolderLock(self.target, self.owner, self.given)
        self.existed = False
        self.committed = False
        self.notes: list[str] = []
        self._keep = False  # leave tmp in place on exit

    def __repr__(self) -> str:
        return f"OutputFolder({str(self.given)!r}, {self.marker!r})"

    @property
    def kind(self) -> str:
        return self.owner.removeprefix("trep-pin ")

    def __enter__(self) -> OutputFolder:
        parent = self.target.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            what = _reason(exc)
            if isinstance(exc, FileExistsError) or exc.errno == errno.ENOTDIR:
                what = "it (or a folder above it) exists and is not a folder"
            raise WriteError(self.given.parent, what, "nothing was written") from exc
        self.existed = self._check()  # before the lock too: a refusal needs none
        try:
            self.lock.acquire()
        except WriteError as exc:
            raise WriteError(self.given.parent, exc.reason, self._kept()) from exc.__cause__
        try:
            self._recover()
            self.existed = self._check()
            try:
                os.mkdir(self.tmp)
                (self.tmp / self.marker).write_text(
                    f"{self.owner} folder; its files are replaced by the next one\n"
                )
            except OSError as exc:
                _remove(self.tmp)
                raise WriteError(self.given, _reason(exc), self._kept()) from exc
        except BaseException:
            self.lock.release()
            raise
        return self

    def _mine(self, folder: Path) -> bool:
        """``folder`` holds this kind's marker (or only legacy files)."""
        entries = _entries(folder)
        return self.marker in entries or bool(entries) and set(entries) <= self.legacy

    def _recover(self) -> None:
        """Finish or undo what a killed writer left (we hold the lock)."""
        for leftover, fate in ((self.tmp, "incomplete"), (self._old, "replaced")):
            if not os.path.lexists(leftover):
                continue
            if leftover.is_symlink() or not leftover.is_dir() or not self._mine(leftover):
                raise FolderError(
                    leftover,
                    f"{leftover}: exists and was not written by {self.owner}; trep-pin uses "
                    f"this name while it writes {self.given}: move it away",
                )
            if fate == "replaced" and not os.path.lexists(self.target):
                os.rename(leftover, self.target)  # killed between the two renames: undo
                note = f"{self.given}: put back the earlier {self.kind}, which a stopped writer had moved aside"
            elif _remove(leftover):
                note = f"removed {leftover}, left {fate} by a {self.owner} that was stopped"
            else:
                raise WriteError(leftover, "cannot remove this leftover folder of a stopped writer")
            self.notes.append(note)
            warnings.warn(note, stacklevel=3)

    def _check(self) -> bool:
        """Raise unless the target may be replaced; True if it holds an earlier folder."""
        t, given = self.target, self.given
        if t.is_symlink():
            raise WriteError(
                given,
                "it is a symbolic link (trep-pin replaces a folder by renaming it, and does not "
                "follow links); give the real path with --out",
                "nothing was written",
            )
        if not t.exists():
            return False
        if not t.is_dir():
            raise WriteError(given, "it exists and is not a folder", "nothing was written")
        try:
            entries = _entries(t)
        except OSError as exc:
            raise WriteError(given, _reason(exc), "nothing was written") from exc
        if not entries:
            return False
        if not self._mine(t):
            other = next((_OWNERS[m] for m in _OWNERS if m in entries), None)
            what = f"is a {other} folder" if other else "is not empty"
            raise FolderError(
                given,
                f"{given}: output folder exists, {what} and was not written by {self.owner}; "
                "choose another one with --out",
            )
        return True

    def _kept(self) -> str:
        if self.existed:
            return f"the earlier {self.kind} in {self.given} is kept"
        return "nothing was written"

    def path(self, name: str) -> Path:
        """Where the file ``name`` of the folder is written until :meth:`commit`."""
        return self.tmp / name

    @contextlib.contextmanager
    def writing(
        self, name: str, errors: tuple[type[BaseException], ...] = (), hold_log: bool = False
    ) -> Iterator[Path]:
        """The path to write ``name`` to; an ``OSError`` (or one of ``errors``) becomes
        a :class:`WriteError` naming the file.

        Args:
            name: The file's name in the folder.
            errors: Other exceptions that mean the write failed (Rerun's
                file writer raises ``RuntimeError``).
            hold_log: Hold back what native code prints on file descriptor 2
                meanwhile: shown if the write succeeds, replaced by the one
                line of the :class:`WriteError` if it fails (its ``os error N``
                gives the reason).
        """
        failed = None
        try:
            with _held_stderr() if hold_log else contextlib.nullcontext([""]) as log:
                try:
                    yield self.tmp / name
                except (OSError, *errors) as exc:
                    failed = exc
        except BaseException:  # not a write error: what was held back may tell more
            _write_fd2(log[0])
            raise
        if failed is None:
            _write_fd2(log[0])
            return
        reason = _reason(failed)
        code = re.search(r"\(os error (\d+)\)", log[0])
        if not isinstance(failed, OSError) and code:
            reason = os.strerror(int(code.group(1)))
        raise WriteError(self.given / name, reason) from failed

    def commit(self) -> bool:
        """Swap the written folder into place; True if an earlier one was replaced.

        Raises:
            WriteError: The files cannot be synced or the rename fails (the
                target is then as it was).
        """
        try:
            self.existed = self._check()
        except FolderError as exc:  # the target changed meanwhile: keep what was written
            self._keep = True
            kept = f"this {self.kind}'s files are in {self.tmp}"
            if isinstance(exc, WriteError):
                raise WriteError(exc.path, exc.reason, kept) from exc
            raise FolderError(exc.path, f"{exc}; {kept}") from exc
        try:
            _fsync_tree(self.tmp)
            if not os.path.lexists(self.target):
                os.rename(self.tmp, self.target)
            elif _exchange(self.tmp, self.target):
                _remove(self.tmp)  # the earlier folder, now under the temporary name
            else:
                os.rename(self.target, self._old)
                os.rename(self.tmp, self.target)
                _remove(self._old)
            _fsync_dir(self.target.parent)
        except OSError as exc:
            raise WriteError(self.given, _reason(exc)) from exc
        self.committed = True
        return self.existed

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if self.committed or self._keep:
                return
            gone = _remove(self.tmp) if os.path.lexists(self.tmp) else True
            inside = _relative(exc.path, self.tmp) if isinstance(exc, WriteError) else None
            if isinstance(exc, WriteError) and (inside is not None or not exc.kept):
                # said of this folder, as the user named it (a nested folder's error too)
                path = self.given / inside if inside is not None else exc.path
                kept = self._kept()
                if not gone:
                    kept += f"; the files written so far are in {self.tmp}"
                raise WriteError(path, exc.reason, kept) from exc.__cause__
        finally:
            self.lock.release()


@contextlib.contextmanager
def atomic_file(path: Path | str) -> Iterator[Path]:
    """A temporary path beside ``path`` that replaces it when the block ends without error.

    Readers see the old file or the new one, never a part of it; an error
    (raised as :class:`WriteError`) removes the temporary file and keeps the
    old one.
    """
    path = Path(path)
    tmp = path.parent / f".{path.stem}{INCOMPLETE}{path.suffix}"  # keeps the suffix
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        kept = f"the earlier {path.name} is kept" if path.exists() else ""
        raise WriteError(path, _reason(exc), kept) from exc
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def is_temporary(name: str) -> bool:
    """A file :func:`atomic_file` writes (``.<stem>.incomplete<suffix>``), left by a kill."""
    return name.startswith(".") and INCOMPLETE in name


def write_text_atomic(path: Path | str, text: str) -> None:
    """Replace the file ``path`` with ``text`` atomically (:func:`atomic_file`)."""
    with atomic_file(path) as tmp:
        tmp.write_text(text)
