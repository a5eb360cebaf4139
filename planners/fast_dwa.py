"""Fast-DWA: the BARN challenge's ``fast_dwa`` branch of the DWA baseline.

Exactly two values differ from :mod:`planners.dwa`: ``max_vel_x`` 0.5 -> 1.0
and ``vx_samples`` 6 -> 12. The linear speed is still capped at the run's
maximal speed, so at 0.5 m/s what remains different is the denser sampling of
the velocity window (with ``use_run_speed``, inherited from DWA, the linear
limit is the run's speed; ``use_run_speed=false`` gives min(1.0, run speed),
the same at the benchmark's 0.5 and 1.0 m/s).
"""

from __future__ import annotations

from dataclasses import dataclass

from barn_eval.nav.movebase import F
from planners.dwa import DWAConfig, DWAPlanner


@dataclass(frozen=True)
class FastDWAConfig(DWAConfig):
    max_vel_x: float = F(1.0, "m/s, forward speed limit (capped at the run's maximal speed)")
    vx_samples: int = F(12, "number of linear velocity samples")


class FastDWAPlanner(DWAPlanner):
    """DWA with max_vel_x 1.0 and 12 linear velocity samples."""

    name = "fast_dwa"
    # how tables and figures show it (barn_eval.results.planner_meta)
    paper_method = "Fast-DWA"
    plot_style = {"color": "#E69F00", "ls": (0, (5, 2.5)), "lw": 2.0, "marker": "s"}
    Config = FastDWAConfig
