"""Agents: the planner API every planner implements (api), its call budgets and warm-up, the checked
loader of learned planners' weights (weights) and the learned-planner base (learned: weights path, checks,
the trained-LiDAR check, info, the trained-profile variants)."""
