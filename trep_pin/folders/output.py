"""The output folder: written into ``<name>.incomplete``, then swapped into place whole.

:class:`OutputFolder` writes into ``<name>.incomplete`` beside the target
and, once every file is written and synced, swaps it with the earlier folder
in one ``rename`` (:func:`~trep_pin.folders.atomic.exchange`; where the file
system lacks it, two renames that the next writer completes or undoes).  The
earlier folder is never deleted before the new one is complete; a process
killed while writing leaves the earlier folder as it was and its own files in
``<name>.incomplete``, which the next writer removes.  A marker file tells
what wrote a folder (:data:`RUN_MARKER`, ...).
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import sys
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path

from .atomic import exchange, fsync_dir, fsync_tree, remove_tree
from .errors import FolderError, WriteError, reason_of
from .lock import FolderLock
from .names import INCOMPLETE, REPLACED, check_target

__all__ = [
    "COMPARE_MARKER",
    "REPORT_MARKER",
    "RUN_MARKER",
    "PREVIEW_MARKER",
    "SINGULARITIES_MARKER",
    "SWEEP_MARKER",
    "OutputFolder",
]

#: Marker files that tell what wrote a folder.
RUN_MARKER = ".trep-pin-run"
COMPARE_MARKER = ".trep-pin-compare"
REPORT_MARKER = ".trep-pin-report"
SWEEP_MARKER = "sweep.json"
PREVIEW_MARKER = ".trep-pin-preview"
SINGULARITIES_MARKER = ".trep-pin-singularities"
_OWNERS = {
    RUN_MARKER: "trep-pin run",
    COMPARE_MARKER: "trep-pin compare",
    REPORT_MARKER: "trep-pin report",
    SWEEP_MARKER: "trep-pin sweep",
    PREVIEW_MARKER: "trep-pin preview",
    SINGULARITIES_MARKER: "trep-pin singularities",
}
#: What a folder of a kind is called in messages, where its command's name does not say it.
_KINDS = {SINGULARITIES_MARKER: "singularities folder"}


def _entries(folder: Path) -> list[str]:
    return sorted(os.listdir(folder))


def _relative(path: Path, folder: Path) -> Path | None:
    """``path`` relative to ``folder`` (both made absolute), or None if outside it."""
    try:
        return Path(os.path.abspath(path)).relative_to(os.path.abspath(folder))
    except ValueError:
        return None


def _write_fd2(text: str) -> None:
    if not text:
        return
    with contextlib.suppress(OSError):
        os.write(2, text.encode("utf-8", "replace"))


@contextlib.contextmanager
def held_stderr() -> Iterator[list[str]]:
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
        files: The names a folder of this kind holds (its files and folders); an
            earlier one that holds anything else (a note, a folder another
            command wrote into it) is refused, not deleted with it.  None: not
            checked.

    Attributes:
        target: The folder (absolute).
        tmp: Where the files are written until :meth:`commit`.
        existed: The target held an earlier folder of this kind on entry.
        notes: What was cleaned up on entry (also given as warnings).
    """

    def __init__(
        self,
        target: Path | str,
        marker: str,
        legacy: frozenset[str] = frozenset(),
        files: frozenset[str] | None = None,
    ):
        self.given = Path(target)
        self.files = None if files is None else frozenset(files) | {marker}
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
        return _KINDS.get(self.marker, self.owner.removeprefix("trep-pin "))

    def __enter__(self) -> OutputFolder:
        parent = self.target.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            what = reason_of(exc)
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
                remove_tree(self.tmp)
                raise WriteError(self.given, reason_of(exc), self._kept()) from exc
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
            elif remove_tree(leftover):
                note = f"removed {leftover}, left {fate} by a {self.owner} that was stopped"
            else:
                raise WriteError(leftover, "cannot remove this leftover folder of a stopped writer")
            self.notes.append(note)
            warnings.warn(note, stacklevel=3)

    def check(self) -> bool:
        """Raise as entering the block would where the target may not be replaced (not a
        folder, a link, a folder of another kind, another process writing it): a command
        checks every folder it will write before it runs anything.  True if it holds an
        earlier folder of this kind."""
        existed = self._check()
        self.lock.check()
        return existed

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
            raise WriteError(given, reason_of(exc), "nothing was written") from exc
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
        foreign = [e for e in entries if e not in self.files] if self.files is not None else []
        if foreign:
            shown = ", ".join(foreign[:5]) + (
                f" and {len(foreign) - 5} more" if foreign[5:] else ""
            )
            raise FolderError(
                given,
                f"{given}: the earlier {self.kind} there holds what {self.owner} did not write "
                f"({shown}), which replacing it would delete; move that out, or choose another "
                "folder with --out",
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
            with held_stderr() if hold_log else contextlib.nullcontext([""]) as log:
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
        reason = reason_of(failed)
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
            fsync_tree(self.tmp)
            if not os.path.lexists(self.target):
                os.rename(self.tmp, self.target)
            elif exchange(self.tmp, self.target):
                remove_tree(self.tmp)  # the earlier folder, now under the temporary name
            else:
                os.rename(self.target, self._old)
                os.rename(self.tmp, self.target)
                remove_tree(self._old)
            fsync_dir(self.target.parent)
        except OSError as exc:
            raise WriteError(self.given, reason_of(exc)) from exc
        self.committed = True
        return self.existed

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if self.committed or self._keep:
                return
            gone = remove_tree(self.tmp) if os.path.lexists(self.tmp) else True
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
