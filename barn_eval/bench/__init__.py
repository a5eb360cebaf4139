"""The benchmark, one room per concern (nothing is imported here, so importing one room is cheap):

- :mod:`barn_eval.bench.config`: the configuration, protocols, episode identities and seeds;
- :mod:`barn_eval.bench.files`: the output folder's layout, the episode file format and the folder lock;
- :mod:`barn_eval.bench.provenance`: git, package versions, planner metadata and the loaded files' hashes;
- :mod:`barn_eval.bench.worker`: one episode in a worker (a process of the pool or a Ray task);
- :mod:`barn_eval.bench.local_pool`, :mod:`barn_eval.bench.ray_tasks`: the two executors;
- :mod:`barn_eval.bench.ray_auth`: Ray's token authentication (the private cluster's own token);
- :mod:`barn_eval.bench.progress`: the progress bar;
- :mod:`barn_eval.bench.run`: :func:`run_benchmark`, the run itself.
"""
