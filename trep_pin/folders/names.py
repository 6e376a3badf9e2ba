"""Names that become folders, and the suffixes trep-pin keeps for the folders it writes.

A name that becomes a folder (a recipe's ``name``) must be one plain path
component (:func:`name_problem`): not empty, not ``.`` or ``..``, no ``/``,
not hidden, and not one of the names trep-pin gives its own temporary
folders (``<name>.incomplete``, ``<name>.replaced``).  :func:`check_target`
says whether a path can be an output folder.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from .errors import FolderError

__all__ = ["INCOMPLETE", "REPLACED", "check_target", "folder_argument", "name_problem"]

#: Suffix of the folder being written, and of an earlier one being replaced.
INCOMPLETE = ".incomplete"
REPLACED = ".replaced"
_MAX_NAME_BYTES = 200  # a component may have 255; room for prefixes and suffixes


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
    for sep in sorted({"/", "\\", os.sep, os.altsep or "/"}):
        if sep in name:
            return f"contains '{sep}', so it is a path, not one folder name"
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


def folder_argument(text: str) -> Path:
    """An ``--out`` folder of the command line (an ``argparse`` type): not an empty name,
    which would be the current folder, unsaid, and one that UTF-8 can write (recordings
    and reports store it, and failed to at their very end, the runs lost)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a folder, got {text!r}")
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise argparse.ArgumentTypeError(
            f"expected a folder name in UTF-8, got {text!r} (a byte that is not UTF-8)"
        ) from None
    return Path(text)
