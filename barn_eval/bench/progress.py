"""Progress of a benchmark: episodes done, rate and time left.

The time left weights the episodes still to run by each planner's measured mean cost so far (the
wall time of its episodes in a worker): a slow learned planner's remaining episodes count for
more than a fast classical one's. Without measured costs it falls back to the plain episode rate.
"""

from __future__ import annotations

import math
import sys
import time


class Progress:
    """Episodes done, rate and time left: a bar on a terminal, plain lines in CI logs."""

    def __init__(self, total: int, already: int, stream=None, enabled: bool = True,
                 remaining: dict[str, int] | None = None):
        self.total, self.done, self.new = total, already, 0
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.monotonic()
        self.last = self.t0
        self.errors = 0
        self.every = max(1, (total - already) // 20)
        self.remaining = dict(remaining or {})  # planner -> episodes still to run
        self.cost_sum: dict[str, float] = {}  # planner -> measured wall s of its episodes run now
        self.cost_n: dict[str, int] = {}

    def seconds_left(self, now: float | None = None) -> float:
        """Estimated wall seconds until the matrix is complete (nan before anything was measured)."""
        el = (time.monotonic() if now is None else now) - self.t0
        if el <= 0 or self.new == 0:
            return float("nan")
        measured = sum(self.cost_sum.values())
        if self.remaining and measured > 0:
            overall = measured / sum(self.cost_n.values())
            work = sum(n * (self.cost_sum[p] / self.cost_n[p] if self.cost_n.get(p) else overall)
                       for p, n in self.remaining.items())
            return work / (measured / el)  # measured parallelism: worker-seconds per wall second
        return (self.total - self.done) / (self.new / el)

    def _text(self) -> str:
        el = time.monotonic() - self.t0
        rate = self.new / el if el > 0 else 0.0
        left = self.seconds_left()
        eta = f"{int(left // 60)}m{int(left % 60):02d}s" if math.isfinite(left) else "?"
        err = f", {self.errors} errors" if self.errors else ""
        return f"{self.done}/{self.total} episodes, {rate:.2f}/s, {eta} left{err}"

    def update(self, status: str, planner: str | None = None, cost_s: float | None = None) -> None:
        self.done += 1
        self.new += 1
        self.errors += status == "error"
        if planner is not None:
            if planner in self.remaining:
                self.remaining[planner] = max(0, self.remaining[planner] - 1)
            if cost_s is not None and math.isfinite(cost_s) and cost_s >= 0:
                self.cost_sum[planner] = self.cost_sum.get(planner, 0.0) + float(cost_s)
                self.cost_n[planner] = self.cost_n.get(planner, 0) + 1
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
