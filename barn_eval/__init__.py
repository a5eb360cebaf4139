"""barn-eval: a BARN-style benchmark harness for robot navigation.

Importing this package is cheap (no torch, no matplotlib). It registers the
Gymnasium environment ``barn_eval/BarnNav-v0`` through a lazy entry point.
"""

__version__ = "0.1.0"


def _register_envs() -> None:
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:  # gymnasium is a dependency; be tolerant at import time
        return
    if "barn_eval/BarnNav-v0" not in registry:
        register(id="barn_eval/BarnNav-v0", entry_point="barn_eval.envs.barn_nav:BarnNavEnv")


_register_envs()
