"""Speed benchmarks (``barn-eval bench``): planners' act() time and an episode's CPU time by component."""
