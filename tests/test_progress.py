"""Benchmark progress (issue 12): the time left weights the remaining episodes by each planner's
measured cost; Ctrl-C ends with one line saying how many episodes are saved and that --resume continues."""

import io
import json

import pytest
import runner_fakes as fakes

from barn_eval.bench.progress import Progress
from barn_eval.cli import main


@pytest.fixture(autouse=True)
def _fakes():
    fakes.register_fakes()
    yield
    fakes.unregister_fakes()


def test_time_left_weights_remaining_episodes_by_each_planners_cost():
    # 2 planners, 10 episodes each; one worker; "slow" costs 9 s an episode, "fast" 1 s
    bar = Progress(20, 0, stream=io.StringIO(), remaining={"slow": 10, "fast": 10})
    bar.t0 = 0.0
    for _ in range(2):
        bar.update("success", planner="fast", cost_s=1.0)
        bar.update("success", planner="slow", cost_s=9.0)
    # 20 s elapsed for 20 worker-s: 8 slow x 9 + 8 fast x 1 = 80 s left (a uniform rate says 16 / 0.2 = 80 too)
    assert bar.seconds_left(now=20.0) == pytest.approx(80.0)
    for _ in range(8):  # the fast planner is done: what is left is all slow
        bar.update("success", planner="fast", cost_s=1.0)
    assert bar.seconds_left(now=28.0) == pytest.approx(8 * 9.0)  # a uniform rate says 8 / (12/28) = 18.7 s
    # two workers (twice the worker-seconds per wall second) halve it
    assert bar.seconds_left(now=14.0) == pytest.approx(8 * 9.0 / 2)
    # a planner not measured yet counts at the mean of those measured
    new = Progress(4, 0, stream=io.StringIO(), remaining={"a": 2, "b": 2})
    new.t0 = 0.0
    new.update("success", planner="a", cost_s=2.0)
    assert new.seconds_left(now=2.0) == pytest.approx(3 * 2.0)
    # without measured costs: the plain episode rate
    plain = Progress(10, 0, stream=io.StringIO())
    plain.t0 = 0.0
    plain.update("success")
    assert plain.seconds_left(now=5.0) == pytest.approx(45.0)


@pytest.mark.slow
def test_ctrl_c_says_how_many_episodes_are_saved_and_that_resume_continues(tmp_path, monkeypatch, capsys):
    import barn_eval.bench.local_pool as pool

    real = pool.run_local

    def interrupted(*a, **k):
        gen = real(*a, **k)
        try:
            yield next(gen)
            raise KeyboardInterrupt
        finally:
            gen.close()

    monkeypatch.setattr(pool, "run_local", interrupted)
    out = tmp_path / "b"
    argv = ["benchmark", "--worlds", "barn300:0,1", "--planners", "fake_seeker", "--speeds", "1.0", "--out",
            str(out), "--workers", "1", "--quiet"]
    assert main(argv) == 130
    err = capsys.readouterr().err.strip()
    assert err == (f"barn-eval: interrupted: 1 of 2 episodes are saved in {out}; the same command with --resume "
                   "continues from there")
    monkeypatch.setattr(pool, "run_local", real)
    assert main(argv + ["--resume"]) == 0
    assert "2 episodes" in capsys.readouterr().out and json.loads((out / "sessions.json").read_text())["history"][-1]["resumed_from"] == 1
