"""The local executor: a pool of spawned worker processes, one episode at a time each, with a watchdog.

A worker process that dies, or hangs past ``episode_wall_s`` on one episode, is killed; the episode
is recorded as ``error`` and a new worker started. Workers exit by themselves within a second when
the runner is killed (``kill -9``).
"""

from __future__ import annotations

import time

from barn_eval.bench.worker import died_row, worker_main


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
        return {"proc": proc, "conn": parent, "task": None, "since": 0.0}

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
        if pending and slot["task"] is None:
            slot["task"] = pending.pop()
            slot["since"] = time.monotonic()
            slot["conn"].send(slot["task"])

    try:
        slots = [start() for _ in range(max(1, min(workers, len(tasks))))]
        for s in slots:
            feed(s)
        while any(s["task"] is not None for s in slots):
            objs = [s["conn"] for s in slots if s["task"] is not None]
            objs += [s["proc"].sentinel for s in slots if s["task"] is not None]
            ready = set(wait(objs, timeout=1.0))
            now = time.monotonic()
            for i, s in enumerate(slots):
                if s["task"] is None:
                    continue
                result = None
                if s["conn"] in ready:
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
                    slots[i] = start()
                    yield task, died_row(payload, task, why), None, elapsed
                    feed(slots[i])
    finally:
        for s in slots:
            stop(s, kill=s["task"] is not None)
