"""The errors of output folders: one that cannot be written, one in use, a failed write."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..exceptions import TrepPinError

if TYPE_CHECKING:
    from .lock import LockHolder

__all__ = ["FolderError", "FolderInUse", "WriteError", "reason_of"]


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


def reason_of(exc: BaseException) -> str:
    """Why ``exc`` failed, in one line: the system's words for an ``OSError``
    (``No space left on device``), else ``Type: message``."""
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return f"{type(exc).__name__}: {exc}"
