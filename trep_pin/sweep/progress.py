"""The progress line of a running sweep, on stderr."""

from __future__ import annotations

import sys
import time


class SweepProgress:
    """``done/total``, diverged count, elapsed time and ETA on stderr.

    Redrawn in place on a terminal; otherwise one line every 10 %.
    """

    def __init__(self, name: str, total: int, done: list[dict] = (), stream=None):
        self.name, self.total, self.start = name, total, len(done)
        self.done = len(done)
        self.diverged = sum(r.get("status") == "diverged" for r in done)
        self.invalid = sum(r.get("status") in ("failed", "invalid") for r in done)
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty()
        self.t0 = time.perf_counter()
        self._drawn, self._decile = 0.0, -1

    def update(self, row: dict | None = None) -> None:
        """Count a finished row (or just refresh the clock with ``None``)."""
        if row is not None:
            self.done += 1
            self.diverged += row.get("status") == "diverged"
            self.invalid += row.get("status") in ("failed", "invalid")
        now = time.perf_counter()
        decile = 10 * self.done // max(self.total, 1)
        if self.tty and (now - self._drawn > 0.1 or self.done == self.total):
            self.stream.write("\r" + self.line() + "\033[K")
            self.stream.flush()
            self._drawn = now
        elif not self.tty and row is not None and decile != self._decile:
            self.stream.write(self.line() + "\n")
            self.stream.flush()
        self._decile = decile

    def line(self) -> str:
        el = time.perf_counter() - self.t0
        ran, left = self.done - self.start, self.total - self.done
        eta = "done" if not left else (f"ETA {el / ran * left:.0f} s" if ran else "ETA ?")
        pct = 100 * self.done // max(self.total, 1)
        bar = "#" * (pct // 5) + "-" * (20 - pct // 5)
        bad = f", {self.invalid} failed or invalid" if self.invalid else ""
        return (
            f"  {self.name} [{bar}] {self.done}/{self.total} {pct:3d}%  "
            f"{self.diverged} diverged{bad}  {el:.1f} s  {eta}"
        )

    def clear(self) -> None:
        """Clear the line on a terminal, for a message of its own (redrawn on the next update)."""
        if self.tty:
            self.stream.write("\r\033[K")
            self.stream.flush()
            self._drawn = 0.0

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
