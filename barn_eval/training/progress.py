"""Progress of a training run, one format for every trainer (drl_nsuo, ipaprec, e2e, drl_vo).

    [drl_nsuo] 66,000/200,000 steps 33.0% | 152 steps/s | 7m14s elapsed | 14m41s left | SR 0.93 c 2.5

On a terminal the line is redrawn in place (with a bar after the name) a few times a second;
otherwise (a log file, CI) the same text is written as a plain line each time the trainer logs a
row. The rate and the time left use the steps of the last minute (a SAC run's first steps, before
learning starts, are several times faster than the rest). Messages (a curriculum switch, a
checkpoint) go on their own line above the bar. Output goes to stderr: stdout keeps the trainer's
closing report. The benchmark's progress (episodes weighted by each planner's cost) is
barn_eval.bench.progress.
"""

from __future__ import annotations

import math
import shutil
import sys
import time
from collections import deque

BAR_WIDTH = 24
REDRAW_S = 0.2  # at most five redraws a second on a terminal
RATE_WINDOW_S = 60.0  # the rate is measured over the last minute of steps


def format_duration(seconds: float) -> str:
    """7m14s; 1h02m past an hour; '?' when unknown."""
    if not math.isfinite(seconds) or seconds < 0:
        return "?"
    s = int(round(seconds))
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    return f"{s // 60}m{s % 60:02d}s"


def format_progress(name: str, done: int, total: int, elapsed_s: float, rate: float, status: str = "",
                    *, unit: str = "steps", bar: int = 0) -> str:
    """The progress text: name, [bar,] done/total unit, percent, rate, elapsed, time left, status."""
    frac = min(1.0, done / total) if total > 0 else 1.0
    left = (total - done) / rate if rate > 0 and math.isfinite(rate) else float("nan")
    if done >= total:
        left = 0.0
    head = f"[{name}] "
    if bar > 0:
        n = int(bar * frac)
        head += "[" + "#" * n + "." * (bar - n) + "] "
    rate_s = f"{rate:,.0f} {unit}/s" if math.isfinite(rate) and rate > 0 else f"? {unit}/s"
    text = (f"{head}{done:,}/{total:,} {unit} {100 * frac:.1f}% | {rate_s} | {format_duration(elapsed_s)} elapsed"
            f" | {format_duration(left)} left")
    return f"{text} | {status}" if status else text


class TrainProgress:
    """Steps done of a training run: ``update(step)`` every step (cheap: redraws at most every 0.2 s
    on a terminal), ``log(step, status)`` at each logged row (a plain line when not on a terminal),
    ``note(text)`` for a message, ``close()`` at the end."""

    def __init__(self, name: str, total: int, *, unit: str = "steps", stream=None, enabled: bool = True,
                 tty: bool | None = None, sink=None, clock=time.monotonic):
        """``stream``: where the output goes (default stderr; a bar when it is a terminal, unless
        ``tty`` says otherwise); ``sink``: a callable given each plain line instead (never a bar)."""
        self.name, self.total, self.unit = name, int(total), unit
        self.stream = stream if stream is not None else sys.stderr
        self.sink = sink
        self.enabled = enabled
        if tty is None:
            tty = sink is None and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.tty = enabled and tty and sink is None
        self.clock = clock
        self.t0 = clock()
        self.done = 0
        self.status = ""
        self._last_draw = -math.inf
        self._samples: deque = deque([(self.t0, 0)])  # (time, steps), about one a second
        self._drawn = False

    # ---- numbers --------------------------------------------------------------------------------
    def rate(self, now: float | None = None) -> float:
        """Steps per second over the last RATE_WINDOW_S (since the start before that)."""
        now = self.clock() if now is None else now
        t_then, n_then = self._samples[0]
        dt = now - t_then
        return (self.done - n_then) / dt if dt > 0 and self.done > n_then else float("nan")

    def text(self, now: float | None = None, bar: int = 0) -> str:
        now = self.clock() if now is None else now
        return format_progress(self.name, self.done, self.total, now - self.t0, self.rate(now), self.status,
                               unit=self.unit, bar=bar)

    def _sample(self, now: float) -> None:
        if now - self._samples[-1][0] >= 1.0:
            self._samples.append((now, self.done))
            while len(self._samples) > 2 and now - self._samples[1][0] >= RATE_WINDOW_S:
                self._samples.popleft()

    # ---- output ---------------------------------------------------------------------------------
    def _draw(self, now: float) -> None:
        width = shutil.get_terminal_size((100, 20)).columns
        plain = self.text(now)
        bar = min(BAR_WIDTH, width - 1 - len(plain) - 3)  # "[" + bar + "] "
        # a wrapped line cannot be redrawn in place: a shorter bar, no bar, then cut
        line = self.text(now, bar=bar) if bar >= 10 else plain[: max(10, width - 1)]
        self.stream.write("\r" + line + "\x1b[K")
        self.stream.flush()
        self._last_draw = now
        self._drawn = True

    def update(self, done: int, status: str | None = None) -> None:
        self.done = int(done)
        if status is not None:
            self.status = status
        if not self.enabled:
            return
        now = self.clock()
        self._sample(now)
        if self.tty and (now - self._last_draw >= REDRAW_S or self.done >= self.total):
            self._draw(now)

    def log(self, done: int, status: str | None = None) -> None:
        """A logged row: the line on a terminal is redrawn, elsewhere a plain line is written."""
        self.done = int(done)
        if status is not None:
            self.status = status
        if not self.enabled:
            return
        now = self.clock()
        self._sample(now)
        if self.tty:
            self._draw(now)
        else:
            self._line(self.text(now))

    def _line(self, text: str) -> None:
        if self.sink is not None:
            self.sink(text)
        else:
            self.stream.write(text + "\n")
            self.stream.flush()

    def note(self, text: str) -> None:
        """A message on its own line (above the bar on a terminal)."""
        if not self.enabled:
            return
        if self.tty and self._drawn:
            self.stream.write("\r\x1b[K" + text + "\n")
            self._draw(self.clock())
        else:
            self._line(text)

    def close(self) -> None:
        if self.enabled and self.tty and self._drawn:
            self._draw(self.clock())
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
