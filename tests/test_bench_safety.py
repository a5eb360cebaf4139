"""Issue 10: results that cannot be corrupted or silently mixed. The folder lock, the loaded files'
hashes on resume, bounded planner hangs, CPU-time budgets, trace worlds checked before writing, a
real planner under Ray (and no Ray process outliving a killed runner), and a runner killed at five
random moments of a 100-episode run losing and doubling nothing."""

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import runner_fakes as fakes
from runner_fakes import registered_fakes  # noqa: F401 - autouse: the fakes registered per test

from barn_eval.bench.config import BenchmarkConfig, BenchmarkError
from barn_eval.bench.files import LOCK_NAME, FolderLock, read_episode_file
from barn_eval.bench.run import run_benchmark

FAKE = "runner_fakes:fake_episode"
TESTS = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return fakes.tiny_world_set(tmp_path_factory.mktemp("worlds") / "tiny", n=5)


def _cfg(tiny, **kw):
    base = dict(world_set=str(tiny.root), worlds=(0, 1), planners=("fake_good",), runs=1, speeds=(0.5,))
    base.update(kw)
    return BenchmarkConfig(**base)


def _script(cfg_py: str, out: Path, extra: str = "") -> str:
    return ("import runner_fakes as f; f.register_fakes()\n"
            "from barn_eval.bench.config import BenchmarkConfig\n"
            "from barn_eval.bench.run import run_benchmark\n"
            f"run_benchmark({cfg_py}, {str(out)!r}, resume=True, workers=2, episode_fn={FAKE!r}, "
            f"progress=False, timing=False{extra})\n")


# --------------------------------------------------------------------------- the folder lock
@pytest.mark.slow
def test_a_second_run_on_a_locked_folder_is_refused_naming_the_pid(tmp_path, tiny):
    out = tmp_path / "race"
    holder = FolderLock(out).acquire()
    try:
        assert (out / LOCK_NAME).read_text().strip() == str(os.getpid())
        for resume in (False, True):
            with pytest.raises(BenchmarkError, match=rf"in use by another barn-eval run \(pid {os.getpid()}\)"):
                run_benchmark(_cfg(tiny), out, resume=resume, episode_fn=FAKE, progress=False)
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]  # nothing written beside the lock
    finally:
        holder.release()
    run_benchmark(_cfg(tiny), out, episode_fn=FAKE, progress=False)
    assert not (out / LOCK_NAME).exists() and len(read_episode_file(out / "episodes.csv")) == 2


@pytest.mark.slow
def test_two_runs_started_together_one_runs_the_other_exits_2(tmp_path, tiny):
    """The issue's probe: one run, then a --resume of the same folder while it runs."""
    cfg_py = f"BenchmarkConfig(world_set={str(tiny.root)!r}, worlds=(0, 1, 2, 3), planners=('fake_good', 'fake_bad'), runs=4)"
    env = dict(os.environ, PYTHONPATH=str(TESTS), FAKE_EPISODE_SLEEP="0.05")
    out = tmp_path / "race"
    a = subprocess.Popen([sys.executable, "-c", _script(cfg_py, out)], env=env)
    deadline = time.monotonic() + 60
    while not (out / "episodes.csv").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    from barn_eval.cli import main

    args = ["benchmark", "--worlds", f"{tiny.root}:0-3", "--planners", "fake_good,fake_bad", "--runs", "4",
            "--speeds", "0.5,1.0", "--out", str(out), "--resume", "--quiet"]
    b = subprocess.run([sys.executable, "-c", "import sys, runner_fakes as f; f.register_fakes(); "
                        "from barn_eval.cli import main; sys.exit(main(sys.argv[1:]))", *args],
                       env=env, capture_output=True, text=True)
    assert a.wait(timeout=120) == 0
    assert b.returncode == 2 and f"pid {a.pid}" in b.stderr and len(b.stderr.strip().splitlines()) == 1
    rows = read_episode_file(out / "episodes.csv")
    assert len(rows) == 64 == len({tuple(r[c] for c in ("planner", "speed", "world", "run")) for r in rows})
    assert main  # imported for the CLI path above


# --------------------------------------------------------------------------- loaded files' hashes
@pytest.mark.slow
def test_resume_with_changed_weights_is_refused_unless_allowed(tmp_path, tiny):
    weights = tmp_path / "w.bin"
    weights.write_bytes(b"network one")
    cfg = _cfg(tiny, planners=("fake_file",), planner_overrides=(("fake_file", (("file", str(weights)),)),))
    out = tmp_path / "run"
    run_benchmark(cfg, out, episode_fn=FAKE, progress=False)
    meta = json.loads((out / "run.json").read_text())
    (recorded, h1), = meta["planners"]["fake_file"]["files"].items()
    assert recorded == str(weights.resolve()) and len(h1) == 64
    run_benchmark(cfg, out, resume=True, episode_fn=FAKE, progress=False)  # same file: fine
    weights.write_bytes(b"network two")
    with pytest.raises(BenchmarkError, match=rf"loaded {weights.resolve()} with sha256 {h1[:12]}.*--allow-changed-weights"):
        run_benchmark(cfg, out, resume=True, episode_fn=FAKE, progress=False)
    run_benchmark(cfg, out, resume=True, allow_changed_weights=True, episode_fn=FAKE, progress=False)
    meta = json.loads((out / "run.json").read_text())
    entry = meta["planners"]["fake_file"]
    assert entry["earlier_files"] == [{recorded: h1}] and entry["files"][recorded] != h1
    sessions = json.loads((out / "sessions.json").read_text())
    assert sessions["history"][-1]["changed_files"][f"fake_file:{recorded}"]["there"] == h1


# --------------------------------------------------------------------------- bounded planner calls
@pytest.mark.slow
def test_hangs_in_constructor_and_reset_are_bounded_and_strings_are_no_command(tmp_path):
    cfg = BenchmarkConfig(world_set="barn300", worlds=(0,), planners=("fake_hanging_init", "fake_hanging_reset",
                          "fake_strings", "fake_seeker"), speeds=(1.0,), runs=1, act_budget_s=0.2)
    t0 = time.monotonic()
    run_benchmark(cfg, tmp_path / "r", workers=2, progress=False)
    assert time.monotonic() - t0 < 40
    rows = {r["planner"]: r for r in read_episode_file(tmp_path / "r" / "episodes.csv")}
    meta = json.loads((tmp_path / "r" / "run.json").read_text())["planners"]
    assert not meta["fake_hanging_init"]["ok"] and "constructor did not return" in meta["fake_hanging_init"]["error"]
    assert rows["fake_hanging_init"]["status"] == "error"
    assert "reset() did not return within 1 s" in rows["fake_hanging_reset"]["error"]
    assert rows["fake_strings"]["status"] == "error" and "real numbers" in rows["fake_strings"]["error"]
    assert rows["fake_seeker"]["status"] != "error"


def test_the_act_budget_counts_cpu_time_not_wall_time():
    """A call that waits (a loaded machine) stays within a CPU budget; one that computes does not."""
    from barn_eval.agents.budget import BudgetExceeded, CallGuard

    def spin(s):
        t0 = time.thread_time()
        while time.thread_time() - t0 < s:
            pass
        return "done"

    with CallGuard(0.1, hang_factor=600.0) as g:  # CPU verdicts: a backstop no busy machine reaches
        assert g.call("act()", time.sleep, 0.3)[1] >= 0.3  # 0.3 s of wall time, ~0 of CPU: within budget
        with pytest.raises(BudgetExceeded, match=r"act\(\) used 0\.[12]\d\d s of CPU time, over its budget of 0\.1 s"):
            g.call("act()", spin, 0.15)
        assert g.call("act() (warm-up)", spin, 0.15, timed=False)[0] == "done"  # the warm-up is untimed
    with CallGuard(0.1) as g:  # the default backstop, 5 x the budget, ends a call that waits
        with pytest.raises(BudgetExceeded, match=r"did not return within 0\.5 s of wall time"):
            g.call("act()", time.sleep, 5)


def test_warm_up_is_untimed_and_unusable_weights_fail_at_load(tmp_path):
    from barn_eval.agents.weights import WeightsError
    from barn_eval.bench.provenance import load_planner
    from barn_eval.episode.loop import EpisodeOptions
    from barn_eval.sim.testworlds import corridor_world

    class SlowFirst(fakes.GoodPlanner):
        calls = 0

        def act(self, obs):
            SlowFirst.calls += 1
            if SlowFirst.calls == 1:  # a first-call cost: JIT, imports
                t0 = time.thread_time()
                while time.thread_time() - t0 < 0.3:
                    pass
            return (0.5, 0.0)

    from barn_eval.episode.loop import run_episode
    from barn_eval.episode.warmup import warm_up

    p = SlowFirst()
    warm_up(p, corridor_world(), max_speed=1.0, options=EpisodeOptions(act_budget_s=0.1))
    res = run_episode(corridor_world(), p, max_speed=1.0, seed=0, options=EpisodeOptions(act_budget_s=0.1))
    assert res.status.value == "success", res.error
    bad = tmp_path / "e2e.pt"
    bad.write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(WeightsError, match=r"not a barn-eval weights file: .*e2e\.pt \(a damaged PyTorch archive"):
        load_planner("e2e", {"weights": str(bad)}, world=corridor_world(), max_speed=1.0,
                     options=EpisodeOptions())


# --------------------------------------------------------------------------- trace worlds
def test_trace_worlds_not_run_leave_no_files(tmp_path, tiny):
    out = tmp_path / "t"
    with pytest.raises(BenchmarkError, match=r"--trace-worlds \[999\]: not among this benchmark's worlds"):
        run_benchmark(_cfg(tiny, trace_worlds=(999,)), out, episode_fn=FAKE, progress=False)
    assert not out.exists()


# --------------------------------------------------------------------------- kill at 5 random moments
@pytest.mark.slow
def test_runner_killed_at_five_random_points_of_100_episodes_loses_and_doubles_nothing(tmp_path, tiny):
    cfg_py = (f"BenchmarkConfig(world_set={str(tiny.root)!r}, worlds=(0, 1, 2, 3, 4), "
              f"planners=('fake_good', 'fake_bad'), speeds=(0.5,), runs=10)")
    env = dict(os.environ, PYTHONPATH=str(TESTS), FAKE_EPISODE_SLEEP="0.01")
    out = tmp_path / "k"
    ep = out / "episodes.csv"
    rng = random.Random(10)
    counts = []
    for _ in range(5):
        before = len(read_episode_file(ep)) if ep.exists() else 0
        proc = subprocess.Popen([sys.executable, "-c", _script(cfg_py, out)], env=env, start_new_session=True)
        target = before + rng.randint(1, 14)  # kill after a random number of new episodes...
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and proc.poll() is None:
            if ep.exists() and ep.read_bytes().count(b"\n") - 1 >= target:
                break
            time.sleep(rng.uniform(0.0, 0.01))  # ...at a random moment of the write loop
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        time.sleep(1.2)  # the workers notice their parent's death within a second
        os.killpg(proc.pid, signal.SIGKILL) if _alive_group(proc.pid) else None
        counts.append(len(read_episode_file(ep)) if ep.exists() else 0)
    assert counts == sorted(counts) and 0 < counts[-1] < 100, counts
    cfg = BenchmarkConfig(world_set=str(tiny.root), worlds=(0, 1, 2, 3, 4), planners=("fake_good", "fake_bad"),
                          speeds=(0.5,), runs=10)
    s = run_benchmark(cfg, out, resume=True, workers=2, episode_fn=FAKE, progress=False, timing=False)
    assert s.ran + s.resumed_from == 100
    run_benchmark(cfg, tmp_path / "ref", workers=2, episode_fn=FAKE, progress=False, timing=False)
    assert ep.read_bytes() == (tmp_path / "ref" / "episodes.csv").read_bytes()  # nothing lost, nothing doubled


def _alive_group(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
        return True
    except ProcessLookupError:
        return False


# --------------------------------------------------------------------------- Ray
def _ray_installed() -> bool:
    import importlib.util

    return importlib.util.find_spec("ray") is not None


needs_ray = pytest.mark.skipif(not _ray_installed(), reason="ray is not installed in this environment "
                               "(pip install 'barn-eval[ray]' to run the Ray tests)")


@needs_ray
@pytest.mark.slow
def test_ray_runs_a_real_planner_like_the_local_pool(tmp_path):
    """dwa on a real world under Ray, through the real episode loop and its act() budget in a Ray worker."""
    cfg = BenchmarkConfig(world_set="barn300", worlds=(0,), planners=("dwa",), speeds=(1.0,), runs=1)
    run_benchmark(cfg, tmp_path / "local", workers=1, progress=False, timing=False)
    run_benchmark(cfg, tmp_path / "ray", workers=1, executor="ray", progress=False, timing=False)
    local = (tmp_path / "local" / "episodes.csv").read_bytes()
    assert (tmp_path / "ray" / "episodes.csv").read_bytes() == local
    assert b",error," not in local


@needs_ray
@pytest.mark.slow
def test_no_ray_process_outlives_a_killed_runner(tmp_path, tiny):
    from barn_eval.bench.ray_reaper import TAG_VAR

    cfg_py = f"BenchmarkConfig(world_set={str(tiny.root)!r}, worlds=(0, 1, 2, 3), planners=('fake_good',), runs=50)"
    env = dict(os.environ, PYTHONPATH=str(TESTS), FAKE_EPISODE_SLEEP="0.2")
    out = tmp_path / "ray"
    proc = subprocess.Popen([sys.executable, "-c", _script(cfg_py, out, ", executor='ray'")], env=env,
                            start_new_session=True)
    ep = out / "episodes.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (ep.exists() and ep.read_bytes().count(b"\n") > 3):
        assert proc.poll() is None
        time.sleep(0.2)
    prefix = f"{TAG_VAR}={proc.pid}-".encode()
    assert (pids := _ray_processes(prefix)), "no Ray process found while the run was going"
    token = _env_of(pids[0]).get("RAY_AUTH_TOKEN_PATH")  # Ray with token authentication: the cluster's own
    from barn_eval.bench import ray_auth

    assert Path(token).is_file() if ray_auth.supported() else token is None
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 10
    while (left := _ray_processes(prefix)) and time.monotonic() < deadline:
        time.sleep(0.25)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    assert not left, f"Ray processes outlived their runner by 10 s: {left}"
    deadline = time.monotonic() + 5
    while token and Path(token).parent.exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not (token and Path(token).parent.exists()), "the cluster's token outlived it"


def _env_of(pid: int) -> dict:
    try:
        raw = Path(f"/proc/{pid}/environ").read_bytes()
    except OSError:
        return {}
    return dict(kv.split("=", 1) for kv in raw.decode(errors="replace").split("\0") if "=" in kv)


def _ray_processes(prefix: bytes) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if prefix in (d / "environ").read_bytes():
                    out.append(int(d.name))
            except OSError:
                continue
    return out


def test_a_hang_in_the_warm_up_is_bounded_too(monkeypatch):
    from barn_eval.agents import budget
    from barn_eval.episode.loop import EpisodeOptions
    from barn_eval.episode.warmup import warm_up
    from barn_eval.sim.testworlds import corridor_world

    class Hang(fakes.GoodPlanner):
        def reset(self, ctx):
            time.sleep(30)

    monkeypatch.setattr(budget, "WARMUP_WALL_S", 0.5)  # 60 s by default: imports and JIT may be slow
    t0 = time.monotonic()
    with pytest.raises(budget.BudgetExceeded, match=r"reset\(\) \(warm-up\) did not return within 0\.5 s"):
        warm_up(Hang(), corridor_world(), max_speed=1.0, options=EpisodeOptions(act_budget_s=0.05))
    assert time.monotonic() - t0 < 15  # interrupted: the hang is 30 s


def test_a_file_changed_during_the_run_fails_the_planner_in_the_worker(tmp_path, tiny):
    from barn_eval.bench.worker import run_one

    weights = tmp_path / "w.bin"
    weights.write_bytes(b"network two")
    cfg = _cfg(tiny, planners=("fake_file",), planner_overrides=(("fake_file", (("file", str(weights)),)),))
    base = {"config": cfg.to_dict(), "episode_fn": FAKE, "trace_worlds": [], "path_lengths": {},
            "world_root": str(tiny.root), "runtime_planners": {"fake_file": "runner_fakes:FilePlanner"}}
    key = ("fake_file", 0.5, "tiny", 0, 0)
    bad = run_one(dict(base, id="same", planner_files={"fake_file": {str(weights.resolve()): "0" * 64}}), key)[1]
    assert bad["status"] == "error" and f"{weights.resolve()} is not the file the run started with" in bad["error"]
    other = run_one(dict(base, id="other", planner_files={"fake_file": {"/elsewhere/x.pt": "0" * 64}}), key)[1]
    assert other["status"] != "error"


def test_reset_is_cpu_timed_after_the_planners_first_reset(monkeypatch):
    from barn_eval.agents import budget
    from barn_eval.episode.loop import EpisodeOptions, run_episode
    from barn_eval.sim.testworlds import corridor_world

    class SlowReset(fakes.GoodPlanner):
        def reset(self, ctx):
            super().reset(ctx)
            t0 = time.thread_time()
            while time.thread_time() - t0 < 0.3:
                pass

    # the verdict under test is the CPU time's: a wall-clock backstop far beyond what a busy machine makes
    # of 0.3 s of CPU (at 5 x, 0.5 s of wall time, a loaded machine interrupted the spin instead)
    monkeypatch.setattr(budget, "HANG_FACTOR", 600.0)
    p, opt = SlowReset(), EpisodeOptions(act_budget_s=0.1)
    first = run_episode(corridor_world(), p, max_speed=1.0, seed=0, options=opt)  # a first call: untimed
    second = run_episode(corridor_world(), p, max_speed=1.0, seed=0, options=opt)
    assert first.status.value == "success", first.error
    assert second.status.value == "error" and "reset() used 0." in second.error and "budget of 0.1 s" in second.error
