"""``benchmark --resume --rerun PLANNER``: one planner's episodes run again after its change, every
other row kept byte for byte; the run records the planner's new config."""

import json

import pytest
import runner_fakes as fakes

from barn_eval.bench.config import BenchmarkConfig, BenchmarkError
from barn_eval.bench.files import read_episode_file
from barn_eval.bench.run import run_benchmark

FAKE = "runner_fakes:fake_episode"


@pytest.fixture(autouse=True)
def _fakes():
    fakes.register_fakes()
    yield
    fakes.unregister_fakes()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return fakes.tiny_world_set(tmp_path_factory.mktemp("worlds") / "tiny")


def _cfg(tiny, **kw):
    base = dict(world_set=str(tiny.root), worlds=(0, 1, 2, 3), planners=("fake_good", "fake_bad"), runs=2)
    base.update(kw)
    return BenchmarkConfig(**base)


def _lines(path, planner):
    return [ln for ln in path.read_text().splitlines()[1:] if ln.startswith(planner + ",")]


def test_rerun_replaces_one_planners_rows_and_keeps_the_others(tmp_path, tiny):
    out = tmp_path / "a"
    run_benchmark(_cfg(tiny), out, workers=1, episode_fn=FAKE, progress=False, timing=False)
    ep = out / "episodes.csv"
    bad_before, good_before = _lines(ep, "fake_bad"), _lines(ep, "fake_good")
    changed = _cfg(tiny, planner_overrides=(("fake_good", (("skill", "0.95"),)),))
    with pytest.raises(BenchmarkError, match=r"planner_configs\.fake_good\.skill"):  # without --rerun: refused
        run_benchmark(changed, out, resume=True, workers=1, episode_fn=FAKE, progress=False, timing=False)
    s = run_benchmark(changed, out, resume=True, workers=1, episode_fn=FAKE, progress=False, timing=False,
                      rerun=("fake_good",))
    assert s.ran == len(good_before) == 16 and s.resumed_from == 16
    assert _lines(ep, "fake_bad") == bad_before  # untouched, byte for byte
    good_after = _lines(ep, "fake_good")
    assert len(good_after) == 16 and good_after != good_before  # the new skill changed its episodes
    fresh = tmp_path / "fresh"  # and they are what a fresh run of the new config writes
    run_benchmark(changed, fresh, workers=1, episode_fn=FAKE, progress=False, timing=False)
    assert ep.read_bytes() == (fresh / "episodes.csv").read_bytes()
    meta = json.loads((out / "run.json").read_text())
    assert meta["planners"]["fake_good"]["config"]["skill"] == 0.95
    assert len(read_episode_file(ep)) == 32


def test_rerun_names_an_unknown_planner_and_needs_resume(tmp_path, tiny):
    run_benchmark(_cfg(tiny), tmp_path / "a", workers=1, episode_fn=FAKE, progress=False)
    with pytest.raises(BenchmarkError, match="--rerun fake_seeker: not a planner of this run"):
        run_benchmark(_cfg(tiny), tmp_path / "a", resume=True, episode_fn=FAKE, progress=False,
                      rerun=("fake_seeker",))
    with pytest.raises(BenchmarkError, match="pass --resume"):
        run_benchmark(_cfg(tiny), tmp_path / "b", episode_fn=FAKE, progress=False, rerun=("fake_good",))
