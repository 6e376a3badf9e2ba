"""What native code writes to the standard error stream, captured.

Pinocchio's URDF parser (urdfdom, C++) reports why it refuses a file on file
descriptor 2, before Pinocchio raises an error that only says the file is
not valid.  :func:`captured_stderr` points that descriptor at a temporary
file for the time of a call, so that the reason can go into trep-pin's own
error instead of the terminal; :func:`parser_messages` reads urdfdom's
lines (``Error:   <message>`` followed by ``at line <n> in <file>``).
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator

__all__ = ["Captured", "captured_stderr", "parser_messages"]


class Captured:
    """The text written to file descriptor 2 inside :func:`captured_stderr`
    (``text``, set when the block ends)."""

    def __init__(self):
        self.text = ""


@contextlib.contextmanager
def captured_stderr() -> Iterator[Captured]:
    """Capture file descriptor 2 (native code's ``stderr``) for the time of a block.

    Python's own ``sys.stderr`` is flushed before and after, so that nothing
    written before the block is captured.  Where descriptor 2 cannot be
    duplicated (closed), or no temporary file can be made (``TMPDIR`` missing
    or read-only), nothing is captured.
    """
    captured = Captured()
    sys.stderr.flush()
    try:
        tmp = tempfile.TemporaryFile()  # noqa: SIM115 - closed below, after descriptor 2
    except OSError:  # no writable temporary folder: nothing is captured
        yield captured
        return
    try:
        saved = os.dup(2)
    except OSError:
        tmp.close()
        yield captured
        return
    with tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield captured
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            captured.text = tmp.read().decode("utf-8", errors="replace")


def parser_messages(text: str) -> list[str]:
    """urdfdom's messages in captured text, without their source lines (``at line ..``)."""
    messages = []
    for line in text.splitlines():
        line = " ".join(line.split())
        if not line or (line.startswith("at line ") and " in " in line):
            continue
        for prefix in ("Error: ", "Warning: ", "Error:", "Warning:"):
            if line.startswith(prefix):
                line = line[len(prefix) :].strip()
                break
        messages.append(line)
    return messages
