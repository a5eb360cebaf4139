"""The keeper of a private Ray cluster: ``python -m barn_eval.bench.ray_reaper RUNNER_PID TAG [DIR] -- CMD...``.

Started by the runner in a session of its own, it starts ``CMD`` (``ray start --head --block ...``)
with ``BARN_EVAL_RAY_SESSION=TAG`` in its environment, and ends the cluster (SIGTERM, then SIGKILL
of every process carrying the tag, whatever session it moved to) when the runner exits or dies
(even ``kill -9``), when it is sent SIGTERM, or when the cluster exits by itself. Then it removes
``DIR`` (the cluster's temp folder, which holds its authentication token), if given.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time

TAG_VAR = "BARN_EVAL_RAY_SESSION"


def tagged_pids(tag: str) -> list[int]:
    """Processes whose environment holds ``TAG_VAR=tag`` (this process excluded)."""
    needle = f"{TAG_VAR}={tag}".encode() + b"\0"
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit() or int(d) == os.getpid():
            continue
        try:
            with open(f"/proc/{d}/environ", "rb") as f:
                if needle in f.read() + b"\0":
                    out.append(int(d))
        except OSError:
            continue
    return out


def _kill_all(tag: str, child: subprocess.Popen) -> None:
    if child.poll() is None:
        child.terminate()  # `ray start --block` stops the node's processes on SIGTERM
        try:
            child.wait(timeout=4)
        except subprocess.TimeoutExpired:
            pass
    for _ in range(3):
        pids = tagged_pids(tag)
        if not pids:
            return
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        time.sleep(0.3)
        child.poll()


def main(argv: list[str]) -> int:
    sep = argv.index("--")
    runner, tag, cmd = int(argv[0]), argv[1], argv[sep + 1:]
    folder = argv[2] if sep == 3 else None
    stop = []
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the runner, which then stops us
    env = dict(os.environ, **{TAG_VAR: tag})
    child = subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL)
    try:
        while not stop and child.poll() is None and os.getppid() == runner:
            time.sleep(0.25)
    finally:
        _kill_all(tag, child)
        if folder:
            shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
