"""Atomic replacement: a file or a folder is swapped into place once it is complete.

:func:`atomic_file` writes a single file beside the one it replaces and
renames it over it; readers see the old file or the new one.  A folder is
swapped with the earlier one in one ``rename`` (:func:`exchange`,
``renameat2(RENAME_EXCHANGE)``) after :func:`fsync_tree` has flushed it
(:class:`~trep_pin.folders.OutputFolder` does this).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import os
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path

from .errors import WriteError, reason_of
from .names import INCOMPLETE

__all__ = [
    "atomic_file",
    "exchange",
    "fsync_dir",
    "fsync_tree",
    "is_temporary",
    "remove_tree",
    "write_text_atomic",
]


def fsync_tree(folder: Path) -> None:
    """Flush every file below ``folder``, and the folders, to the disk."""
    for root, _dirs, files in os.walk(folder):
        for name in files:
            fd = os.open(os.path.join(root, name), os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        fsync_dir(Path(root))


def fsync_dir(folder: Path) -> None:
    """Flush a folder's entries to the disk (where the file system can)."""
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


def exchange(a: Path, b: Path) -> bool:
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


def remove_tree(path: Path) -> bool:
    """Remove a folder tree; False if (some of) it could not be removed."""
    shutil.rmtree(path, ignore_errors=True)
    return not os.path.lexists(path)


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
        raise WriteError(path, reason_of(exc), kept) from exc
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
