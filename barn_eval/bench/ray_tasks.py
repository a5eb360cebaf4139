"""The Ray executor: the same episodes as Ray tasks, on an existing cluster or a private one.

With ``--ray-address`` (or ``$RAY_ADDRESS``) the runner joins that cluster and only disconnects at
the end. Otherwise it starts a private single-node cluster with ``ray start --head`` under
:mod:`barn_eval.bench.ray_reaper`, in a session of its own, so that every Ray process ends with the
runner: on a normal exit, on SIGTERM / SIGHUP / Ctrl-C, and within seconds of a ``kill -9``.
Token authentication (Ray releases that have it): :mod:`barn_eval.bench.ray_auth`.
"""

from __future__ import annotations

import logging
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from barn_eval.bench import ray_auth
from barn_eval.bench.config import BenchmarkError
from barn_eval.bench.worker import died_row, run_one

HEAD_START_S = 90.0  # s, how long a private cluster may take to come up


def _ray_task(payload, key_tuple):
    return run_one(payload, key_tuple)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def _signals_raise():
    """SIGTERM and SIGHUP end the run like Ctrl-C, so the cluster is shut down on the way out."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    old = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _keeper_env(token_file: Path | None) -> dict:
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    here = str(Path(__file__).resolve().parents[2])  # the folder holding barn_eval/
    env["PYTHONPATH"] = os.pathsep.join([here, *filter(None, [env.get("PYTHONPATH")])])
    return ray_auth.cluster_env(env, token_file)


@dataclass(frozen=True)
class Head:
    """A running private Ray head: its address and (Ray with token authentication) its token's file."""

    address: str
    token_file: Path | None


@contextmanager
def start_head(workers: int):
    """A local Ray head of ``workers`` CPUs (a :class:`Head`) that lives exactly as long as this runner.

    With token authentication (Ray that has it), the cluster's token is made for it, lives in its
    private temp folder, and goes with it."""
    tmp = Path(tempfile.mkdtemp(prefix="barn-eval-ray-"))  # 0700, and stays so
    token_file = ray_auth.new_token_file(tmp) if ray_auth.supported() else None
    (tmp / "ray").mkdir()  # Ray's temp folder, which Ray opens to everyone (0777): not the token's
    port = _free_port()
    tag = f"{os.getpid()}-{time.time_ns()}"
    cmd = [sys.executable, "-c", "import sys; from ray.scripts.scripts import main; sys.argv[0] = 'ray'; main()",
           "start", "--head", "--block", f"--port={port}", f"--num-cpus={workers}", "--num-gpus=0",
           "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={tmp / 'ray'}"]
    log = tempfile.TemporaryFile()  # not in tmp, which the keeper removes when the cluster ends
    keeper = subprocess.Popen([sys.executable, "-m", "barn_eval.bench.ray_reaper", str(os.getpid()), tag, str(tmp),
                               "--", *cmd], start_new_session=True, stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                              env=_keeper_env(token_file))
    try:
        deadline = time.monotonic() + HEAD_START_S
        while True:
            if keeper.poll() is not None:
                log.seek(0)
                tail = log.read().decode(errors="replace").strip().splitlines()[-1:]
                raise BenchmarkError(f"the private Ray cluster did not start ({' '.join(tail)[:200]})")
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=1.0):
                    break
            except OSError:
                if time.monotonic() > deadline:
                    raise BenchmarkError(f"the private Ray cluster did not come up in {HEAD_START_S:g} s") from None
                time.sleep(0.5)
        yield Head(f"127.0.0.1:{port}", token_file)
    finally:
        if keeper.poll() is None:
            keeper.terminate()
            try:
                keeper.wait(timeout=20)
            except subprocess.TimeoutExpired:
                keeper.kill()
        log.close()
        shutil.rmtree(tmp, ignore_errors=True)


@contextmanager
def private_cluster(ray, workers: int):
    """:func:`start_head`, with this process connected to it for the block."""
    with start_head(workers) as head, ray_auth.driver_env(head.token_file):  # ray.init with the cluster's token
        try:
            ray.init(address=head.address, log_to_driver=False, logging_level=logging.WARNING)
            yield
        finally:
            if ray.is_initialized():
                ray.shutdown()


def run_ray(payload: dict, tasks: list[tuple], workers: int, episode_wall_s: float, address: str | None):
    """The same episodes as Ray tasks, on an existing cluster (address / RAY_ADDRESS) or a private one."""
    try:
        import ray
    except ImportError:
        raise BenchmarkError("--executor ray needs Ray: pip install 'barn-eval[ray]'") from None
    address = address or os.environ.get("RAY_ADDRESS")
    if ray.is_initialized():
        yield from _run(ray, payload, tasks, workers, episode_wall_s)
    elif address:
        _connect(ray, address)
        try:
            yield from _run(ray, payload, tasks, workers, episode_wall_s)
        finally:
            ray.shutdown()
    else:
        with private_cluster(ray, workers):
            yield from _run(ray, payload, tasks, workers, episode_wall_s)


def _connect(ray, address: str) -> None:
    """Join the cluster at ``address`` with the user's own token (RAY_AUTH_TOKEN / RAY_AUTH_TOKEN_PATH)."""
    ray_auth.reset_token_cache()  # the token of this environment, not one loaded earlier in this process
    try:
        ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
    except (ConnectionError, RuntimeError, ValueError) as e:
        if ray.is_initialized():
            ray.shutdown()
        raise BenchmarkError(ray_auth.connect_error(address, e)) from None


def _run(ray, payload: dict, tasks: list[tuple], workers: int, episode_wall_s: float):
    with _signals_raise():  # installed after ray.init, which sets handlers of its own
        yield from _run_tasks(ray, payload, tasks, workers, episode_wall_s)


def _run_tasks(ray, payload: dict, tasks: list[tuple], workers: int, episode_wall_s: float):
    cpus = int(ray.cluster_resources().get("CPU", workers))
    remote = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
    pref = ray.put(payload)
    pending = list(reversed(tasks))
    inflight: dict = {}  # ref -> (task, submitted)
    try:
        while pending or inflight:
            while pending and len(inflight) < max(1, cpus):
                t = pending.pop()
                inflight[remote.remote(pref, t)] = (t, time.monotonic())
            done, _ = ray.wait(list(inflight), num_returns=1, timeout=1.0)
            for ref in done:
                task, since = inflight.pop(ref)
                try:
                    result = ray.get(ref)
                except Exception as e:  # a worker that crashed or was killed
                    result = task, died_row(payload, task, f"ray task failed: {type(e).__name__}: {e}"), None
                yield (*result, time.monotonic() - since)  # + wall s from submission (<= cpus in flight)
            now = time.monotonic()
            for ref, (task, since) in list(inflight.items()):
                if now - since > episode_wall_s:
                    ray.cancel(ref, force=True)
                    inflight.pop(ref)
                    why = f"episode exceeded the runner's wall-clock limit of {episode_wall_s:g} s; ray task cancelled"
                    yield task, died_row(payload, task, why), None, now - since
    finally:
        for ref in inflight:
            ray.cancel(ref, force=True)
