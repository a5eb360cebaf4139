"""The episode: one planner driving the simulated robot through one world, and its record.

``loop`` holds the one episode loop (run_episode, EpisodeOptions), ``step`` the one step it, BarnNav-v0 and
the trainers share (StepJudge: a command held for a control period, the verdict after every physics step,
the clock rule), ``records`` its result, ``change_rate`` the scan change rate the paper measures.
``barn_eval.episode:run_episode`` (the benchmark's default episode function, recorded in run.json)
resolves here lazily, so importing this package is cheap.
"""

__all__ = ["EpisodeOptions", "run_episode"]


def __getattr__(name):
    if name in __all__:
        from barn_eval.episode import loop

        return getattr(loop, name)
    raise AttributeError(f"module 'barn_eval.episode' has no attribute {name!r}")
