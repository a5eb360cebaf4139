"""The navigation stack the classical planners share, as the challenge's move_base ran it (navigation 1.16.7):
scan-built costmaps with footprint clearing (costmap, raytrace, footprint), navfn's global planner (navfn on
the logged, resumable search of wavefront), the per-episode MoveBase machinery (movebase) and move_base's
state machine (movebase_fsm)."""

from barn_eval.nav.costmap import INSCRIBED, LETHAL, Costmap, CostmapParams, inflation_cost
from barn_eval.nav.navfn import NavFn, navfn_costs

__all__ = ["Costmap", "CostmapParams", "INSCRIBED", "LETHAL", "NavFn", "inflation_cost", "navfn_costs"]
