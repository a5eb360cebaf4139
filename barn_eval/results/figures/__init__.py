"""The result figures (matplotlib Agg): plots, safety_plots, difficulty_plots, their shared style and the
world and trajectory drawing helpers (render)."""
