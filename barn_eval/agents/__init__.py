"""Agents: the planner API every planner implements (api), its call budgets and warm-up, and the checked
loader of learned planners' weights."""
