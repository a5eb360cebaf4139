"""Progress of a benchmark: episodes done, rate and time left."""

from __future__ import annotations

import math
import sys
import time


class Progress:
    """Episodes done, rate and time left: a bar on a terminal, plain lines in CI logs."""

    def __init__(self, total: int, already: int, stream=None, enabled: bool = True):
        self.total, self.done, self.new = total, already, 0
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.monotonic()
        self.last = self.t0
        self.errors = 0
        self.every = max(1, (total - already) // 20)

    def _text(self) -> str:
        el = time.monotonic() - self.t0
        rate = self.new / el if el > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        eta = f"{int(left // 60)}m{int(left % 60):02d}s" if math.isfinite(left) else "?"
        err = f", {self.errors} errors" if self.errors else ""
        return f"{self.done}/{self.total} episodes, {rate:.2f}/s, {eta} left{err}"

    def update(self, status: str) -> None:
        self.done += 1
        self.new += 1
        self.errors += status == "error"
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            if now - self.last > 0.2 or self.done == self.total:
                frac = self.done / self.total if self.total else 1.0
                bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
                self.stream.write(f"\r[{bar}] {self._text()}   ")
                self.stream.flush()
                self.last = now
        elif self.new % self.every == 0 or self.done == self.total or now - self.last > 30:
            self.stream.write(f"benchmark: {self._text()}\n")
            self.stream.flush()
            self.last = now

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()
