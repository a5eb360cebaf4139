"""The local executor: a pool of spawned worker processes, one episode at a time each, with a watchdog.

A worker process that dies, or hangs past ``episode_wall_s`` on one episode, is killed; the episode
is recorded as ``error`` and a new worker started. The wall clock of an episode starts when a worker
that has said it is ready (its imports done: :func:`barn_eval.bench.worker.prepare`) is handed the
episode, so the start of a worker process, slow on a loaded machine, is not charged to any episode.
Workers exit by themselves within a second when the runner is killed (``kill -9``).
"""

from __future__ import annotations

import time

from barn_eval.bench.config import BenchmarkError
from barn_eval.bench.worker import READY, died_row, worker_main

WORKER_START_S = 300.0  # s, how long a worker process may take to get ready (imports on a loaded machine)


def _has_data(conn) -> bool:
    try:
        return conn.poll()
    except (EOFError, OSError):
        return True  # recv() then says what happened


def run_local(payload: dict, tasks: list[tuple], workers: int, episode_wall_s: float):
    """A pool of ``workers`` spawned processes, one episode at a time each: yields (key, row, trace,
    wall s the episode took in its worker)."""
    import multiprocessing as mp
    from multiprocessing.connection import wait

    ctx = mp.get_context("spawn")
    pending = list(reversed(tasks))  # pop() from the end = in key order
    slots: list[dict] = []

    def start():
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=worker_main, args=(child, payload), daemon=True)
        proc.start()
        child.close()
        return {"proc": proc, "conn": parent, "task": None, "since": time.monotonic(), "ready": False}

    def stop(slot, kill=False):
        try:
            if kill:
                slot["proc"].kill()
            else:
                slot["conn"].send(None)
        except (OSError, BrokenPipeError):
            pass
        slot["proc"].join(timeout=5)
        if slot["proc"].is_alive():
            slot["proc"].kill()
            slot["proc"].join(timeout=5)
        slot["conn"].close()

    def feed(slot):
        if pending and slot["ready"] and slot["task"] is None:
            slot["task"] = pending.pop()
            slot["since"] = time.monotonic()  # the episode's wall clock starts here
            slot["conn"].send(slot["task"])

    def starting(slot, ready: set, now: float) -> None:
        """A worker not ready yet: ready now (then fed), still starting, or failed to start (the run stops)."""
        if slot["conn"] in ready:
            try:
                msg = slot["conn"].recv()
            except (EOFError, OSError):
                msg = None
            if msg == READY:
                slot["ready"] = True
                feed(slot)
                return
        if slot["proc"].sentinel in ready or not slot["proc"].is_alive():
            slot["proc"].join(timeout=5)
            raise BenchmarkError(f"a worker process exited (exit code {slot['proc'].exitcode}) before it was ready; "
                                 f"run `barn-eval run` on one episode to see why")
        if now - slot["since"] > WORKER_START_S:
            raise BenchmarkError(f"a worker process was not ready after {WORKER_START_S:g} s (a hanging import?); "
                                 f"run `barn-eval run` on one episode to see why")

    try:
        slots = [start() for _ in range(max(1, min(workers, len(tasks))))]
        while pending or any(s["task"] is not None for s in slots):
            objs = [s["conn"] for s in slots if s["task"] is not None or not s["ready"]]
            objs += [s["proc"].sentinel for s in slots if s["task"] is not None or not s["ready"]]
            ready = set(wait(objs, timeout=1.0))
            now = time.monotonic()
            for i, s in enumerate(slots):
                if not s["ready"]:
                    starting(s, ready, now)
                    continue
                if s["task"] is None:
                    continue
                result = None
                if s["conn"] in ready or _has_data(s["conn"]):  # a result that came in since wait() counts too
                    try:
                        result = s["conn"].recv()
                    except (EOFError, OSError):
                        result = None
                if result is not None:
                    s["task"] = None
                    yield (*result, now - s["since"])
                    feed(s)
                    continue
                dead = s["proc"].sentinel in ready or not s["proc"].is_alive()
                overdue = now - s["since"] > episode_wall_s
                if dead or overdue:
                    task = s["task"]
                    if dead:
                        s["proc"].join(timeout=5)
                        why = f"worker process died (exit code {s['proc'].exitcode}) while running this episode"
                    else:
                        why = f"episode exceeded the runner's wall-clock limit of {episode_wall_s:g} s; worker killed"
                    elapsed = now - s["since"]
                    stop(s, kill=True)
                    slots[i] = start()  # fed once it is ready
                    yield task, died_row(payload, task, why), None, elapsed
    finally:
        for s in slots:
            stop(s, kill=s["task"] is not None or not s["ready"])
