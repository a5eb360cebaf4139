"""Compatibility names: the benchmark runner now lives in :mod:`barn_eval.bench` (one module per concern).

Nothing is defined here; ``from barn_eval.runner import run_benchmark`` (and the other names that
module used to hold) keeps working for existing scripts and plugins. New code imports from
``barn_eval.bench.*``.
"""

from barn_eval.bench.config import (  # noqa: F401
    DEFAULT_EPISODE_FN,
    DEFAULT_WORLD_SET,
    PROTOCOLS,
    TRACE_WORLD_DEFAULT,
    BenchmarkConfig,
    BenchmarkError,
    EpisodeKey,
    episode_keys,
    episode_seed,
    paper_world_ids,
    protocol_defaults,
    resolve_config,
)
from barn_eval.bench.files import (  # noqa: F401
    COLUMNS,
    EPISODES_NAME,
    MAX_ERROR_CHARS,
    RUN_JSON_NAME,
    TRACES_DIR,
    WORLDS_NAME,
    fmt_value,
    read_episode_file,
    row_key,
    trace_filename,
    trace_world_filename,
    write_episode_file,
)
from barn_eval.bench.local_pool import run_local  # noqa: F401
from barn_eval.bench.progress import Progress  # noqa: F401
from barn_eval.bench.provenance import git_commit, package_versions, planner_metadata  # noqa: F401
from barn_eval.bench.ray_tasks import run_ray  # noqa: F401
from barn_eval.bench.run import RunSummary, run_benchmark  # noqa: F401
from barn_eval.bench.worker import make_row, run_one  # noqa: F401
