r"""Output folders: written whole or not at all, by one process at a time.

Every folder trep-pin writes (a run's, a comparison's, a sweep's, the
report's, the singularity maps') goes through this module:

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

Modules: :mod:`~trep_pin.folders.names` (folder names),
:mod:`~trep_pin.folders.errors`, :mod:`~trep_pin.folders.lock`
(:class:`FolderLock`), :mod:`~trep_pin.folders.atomic` (atomic replacement
of a file or a folder) and :mod:`~trep_pin.folders.output`
(:class:`OutputFolder`).
"""

from .atomic import atomic_file, is_temporary, write_text_atomic
from .errors import FolderError, FolderInUse, WriteError
from .lock import FolderLock, LockHolder
from .names import INCOMPLETE, REPLACED, check_target, folder_argument, name_problem
from .output import (
    COMPARE_MARKER,
    PREVIEW_MARKER,
    REPORT_MARKER,
    RUN_MARKER,
    SINGULARITIES_MARKER,
    SWEEP_MARKER,
    OutputFolder,
)

__all__ = [
    "COMPARE_MARKER",
    "INCOMPLETE",
    "REPLACED",
    "PREVIEW_MARKER",
    "REPORT_MARKER",
    "RUN_MARKER",
    "SINGULARITIES_MARKER",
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
    "folder_argument",
    "name_problem",
    "write_text_atomic",
]
