"""Navigation parts shared by the classical planners: scan-built costmaps and a navfn-style global planner."""

from barn_eval.nav.costmap import INSCRIBED, LETHAL, Costmap, CostmapParams, inflation_cost
from barn_eval.nav.navfn import NavFn, navfn_costs

__all__ = ["Costmap", "CostmapParams", "INSCRIBED", "LETHAL", "NavFn", "inflation_cost", "navfn_costs"]
