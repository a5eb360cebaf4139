"""The DRL-NSUO curriculum on the learning factor c of r_env.

c starts at ``c_start`` (1.5). Every finished training episode is recorded; once
the window holds ``window`` episodes and their success rate reaches ``rho_T``
(0.9), c rises by ``c_step`` (0.5) and the window empties (the paper's
"rho <- 0"). The rise stops at ``c_max``: reaching rho_T there completes the
curriculum, and every later window that reaches rho_T at c_max is another
completion event (c stays). Each event is a point at which the trainer saves
the network; the paper ships the network of the last switch, here the network
of the last event: the latest one whose success rate reached rho_T.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class CurriculumConfig:
    enabled: bool = True  # False: c stays at c_start forever, no events (IPAPRec)
    c_start: float = 1.5  # initial learning factor c
    c_step: float = 0.5  # increment of c at each switch
    c_max: float = 2.5  # last value of c (1.5 -> 2.0 -> 2.5: raised twice)
    rho_T: float = 0.9  # success-rate threshold of a switch
    window: int = 50  # episodes in the success-rate window (the paper gives none)

    def __post_init__(self):
        if not 0.0 < self.rho_T <= 1.0:
            raise ValueError(f"CurriculumConfig.rho_T must be in (0, 1], got {self.rho_T}")
        if self.window < 1:
            raise ValueError(f"CurriculumConfig.window must be >= 1, got {self.window}")
        if self.c_step <= 0 or self.c_max < self.c_start:
            raise ValueError(
                f"CurriculumConfig needs c_step > 0 and c_max >= c_start, got "
                f"c_step={self.c_step}, c_start={self.c_start}, c_max={self.c_max}"
            )

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class CurriculumEvent:
    episode: int  # index of the episode that triggered it (0-based, in recording order)
    c_before: float
    c_after: float  # == c_before for the completion event
    rate: float  # success rate of the window at the event
    completed: bool  # True: rho_T reached at c_max (c stays)


class Curriculum:
    def __init__(self, cfg: CurriculumConfig):
        self.cfg = cfg
        self.c = cfg.c_start
        self.window: deque[bool] = deque(maxlen=cfg.window)
        self.events: list[CurriculumEvent] = []
        self.episodes = 0
        self.completed = False

    @property
    def rate(self) -> float:
        """Success rate of the current window (nan while empty)."""
        return sum(self.window) / len(self.window) if self.window else float("nan")

    @property
    def switches(self) -> int:
        """How many times c has been raised."""
        return sum(1 for e in self.events if not e.completed)

    def record(self, success: bool) -> CurriculumEvent | None:
        """Record one finished episode; returns the event it triggered, if any."""
        idx = self.episodes
        self.episodes += 1
        self.window.append(bool(success))
        if not self.cfg.enabled or len(self.window) < self.cfg.window:
            return None
        rate = self.rate
        if rate < self.cfg.rho_T:
            return None
        if self.c + self.cfg.c_step <= self.cfg.c_max + 1e-9:
            ev = CurriculumEvent(idx, self.c, self.c + self.cfg.c_step, rate, False)
            self.c = ev.c_after
        else:
            ev = CurriculumEvent(idx, self.c, self.c, rate, True)
            self.completed = True
        self.window.clear()
        self.events.append(ev)
        return ev

    def state(self) -> dict:
        return {
            "c": self.c, "rate": None if math.isnan(self.rate) else self.rate,
            "episodes": self.episodes, "completed": self.completed,
            "events": [asdict(e) for e in self.events],
        }
