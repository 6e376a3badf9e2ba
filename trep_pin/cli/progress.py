"""The progress display of the commands: one status line per run."""

from __future__ import annotations

import sys
import time


class Progress:
    """One status line per run, redrawn in place on a terminal."""

    def __init__(self, name: str, stream=None):
        self.name = name
        self.stream = sys.stderr if stream is None else stream  # the one of now, not of import
        self.tty = self.stream.isatty()
        self.t0 = time.perf_counter()
        self._last = 0

    def __call__(self, step: int, steps: int) -> None:
        pct = int(100 * step / steps) if steps else 100
        if self.tty:
            bar = "#" * (pct // 5) + "-" * (20 - pct // 5)
            el = time.perf_counter() - self.t0
            self.stream.write(f"\r  {self.name:<28} [{bar}] {pct:3d}%  {el:5.1f} s")
            self.stream.flush()
        elif pct // 25 != self._last // 25:
            self.stream.write(f"  {self.name}: {pct}%\n")
        self._last = pct

    def done(self):
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
