"""Per-call budgets of planner code (constructor, reset(), act()): CPU time, with a wall-clock backstop.

A call is over budget when the thread that made it spent more than ``budget_s`` of CPU time in it
(``time.thread_time``): a loaded machine slows wall time, not the CPU time a call needs, so the
verdict does not depend on the load. A call that does not return within ``HANG_FACTOR x budget_s``
of wall time (a sleep, a lock, an endless wait) is interrupted with SIGALRM when the caller is the
main thread and nobody else has a real-time timer armed; otherwise it is judged when it returns.
"""

from __future__ import annotations

import signal
import threading
import time
import weakref

HANG_FACTOR = 5.0  # wall-clock backstop = HANG_FACTOR x the CPU budget
WARMUP_WALL_S = 60.0  # s, the least wall-clock backstop of a warm-up call (imports, JIT compilation)


class BudgetExceeded(Exception):
    """A planner call over its budget; the message names the call and the budget."""


class _Alarm(BaseException):
    """Raised by SIGALRM inside a hanging call (BaseException: planners' `except Exception` can't eat it)."""


def _on_alarm(signum, frame):
    raise _Alarm()


def alarm_usable() -> bool:
    return (threading.current_thread() is threading.main_thread() and hasattr(signal, "setitimer")
            and signal.getitimer(signal.ITIMER_REAL)[0] == 0.0)


class CallGuard:
    """``with CallGuard(budget) as g: out, wall_s = g.call("act()", planner.act, obs)``."""

    def __init__(self, budget_s: float, hang_factor: float | None = None, *, warm_up: bool = False):
        self.budget = float(budget_s)
        self.wall_limit = self.budget * (HANG_FACTOR if hang_factor is None else hang_factor)
        if warm_up:  # first calls may import and compile: only a real hang is cut short
            self.wall_limit = max(self.wall_limit, WARMUP_WALL_S)
        self.factor = self.wall_limit / self.budget
        self.use_alarm = False
        self._old = None

    def __enter__(self) -> CallGuard:
        self.use_alarm = alarm_usable()
        if self.use_alarm:
            self._old = signal.signal(signal.SIGALRM, _on_alarm)
        return self

    def __exit__(self, *exc) -> None:
        if self.use_alarm:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, self._old)
            self.use_alarm = False

    def call(self, what: str, fn, *args, timed: bool = True):
        """(fn(*args), wall seconds). BudgetExceeded if over the CPU budget (only when ``timed``)
        or the wall-clock backstop; the function's own exceptions pass through."""
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            if self.use_alarm:
                signal.setitimer(signal.ITIMER_REAL, self.wall_limit)
            try:
                out = fn(*args)
            finally:
                if self.use_alarm:
                    signal.setitimer(signal.ITIMER_REAL, 0.0)
        except _Alarm:
            raise BudgetExceeded(self._hang_text(what)) from None
        wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
        if timed and cpu > self.budget:
            raise BudgetExceeded(f"planner {what} used {cpu:.3f} s of CPU time, over its budget of {self.budget:g} s")
        if wall > self.wall_limit:
            raise BudgetExceeded(self._hang_text(what, wall))
        return out, wall

    def _hang_text(self, what: str, wall: float | None = None) -> str:
        limit = f"{self.wall_limit:g} s of wall time ({self.factor:g} x its budget of {self.budget:g} s)"
        if wall is None:
            return f"planner {what} did not return within {limit} and was interrupted"
        return f"planner {what} took {wall:.3f} s, over {limit}"


def bounded_call(what: str, fn, *args, budget_s: float, timed: bool = True):
    """One guarded call outside an episode (a constructor, a warm-up): its result."""
    with CallGuard(budget_s) as g:
        return g.call(what, fn, *args, timed=timed)[0]


_CALLED_BEFORE: weakref.WeakSet = weakref.WeakSet()  # objects whose first (warm-up) call is done


def first_call(obj) -> bool:
    """True the first time this is asked about ``obj`` (a planner): its first call, like a warm-up,
    is not CPU-timed. Objects that cannot be weakly referenced always count as first (never timed)."""
    try:
        if obj in _CALLED_BEFORE:
            return False
        _CALLED_BEFORE.add(obj)
    except TypeError:
        pass
    return True
