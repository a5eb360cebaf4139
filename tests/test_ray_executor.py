"""Issue 17: the Ray executor under Ray's token authentication (on by default in Ray 2.61): a private
cluster with a token of its own, made for it and removed with it; ``--ray-address`` with the user's
token, and a one-line error naming the variables when it has none; and a run that fails before its
first episode leaving no folder behind (or one that a plain rerun accepts)."""

import importlib.util
import json
import os
from pathlib import Path

import pytest
import runner_fakes as fakes
from runner_fakes import registered_fakes  # noqa: F401 - autouse: the fakes registered per test

from barn_eval.bench.config import BenchmarkConfig, BenchmarkError
from barn_eval.bench.files import (
    EPISODES_NAME,
    RUN_JSON_NAME,
    read_episode_file,
    write_episode_file,
)
from barn_eval.bench.run import run_benchmark

FAKE = "runner_fakes:fake_episode"
AUTH_VARS = ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")
needs_ray = pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray is not installed in this "
                               "environment (pip install 'barn-eval[ray]' to run the Ray tests)")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return fakes.tiny_world_set(tmp_path_factory.mktemp("worlds") / "tiny", n=2)


@pytest.fixture
def no_token(tmp_path, monkeypatch):
    """An environment with no Ray token anywhere: no RAY_AUTH_* variable, an empty home."""
    for var in (*AUTH_VARS, "RAY_ADDRESS"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    return tmp_path / "home"


def _cfg(tiny):
    return BenchmarkConfig(world_set=str(tiny.root), worlds=(0, 1), planners=("fake_good",), runs=1, speeds=(0.5,))


def _run(tiny, out, **kw):
    return run_benchmark(_cfg(tiny), out, episode_fn=FAKE, progress=False, timing=False, **kw)


def _token_auth() -> bool:
    from barn_eval.bench import ray_auth

    return ray_auth.supported()


# --------------------------------------------------------------------------- a run that never starts
def test_a_run_that_fails_before_its_first_episode_leaves_no_folder(tmp_path, tiny, monkeypatch):
    from barn_eval.bench import local_pool

    def broken(*a, **k):
        raise BenchmarkError("the workers did not start")
        yield

    with monkeypatch.context() as m:
        m.setattr(local_pool, "run_local", broken)
        with pytest.raises(BenchmarkError, match="did not start"):
            _run(tiny, tmp_path / "new", workers=1)
        assert not (tmp_path / "new").exists()
        (tmp_path / "mine").mkdir()  # a folder the user made stays, empty as it was
        with pytest.raises(BenchmarkError, match="did not start"):
            _run(tiny, tmp_path / "mine", workers=1)
        assert list((tmp_path / "mine").iterdir()) == []
    s = _run(tiny, tmp_path / "new", workers=1)  # a plain rerun
    assert s.ran == 2 and len(read_episode_file(tmp_path / "new" / EPISODES_NAME)) == 2


def test_a_plain_rerun_accepts_a_folder_left_without_episodes(tmp_path, tiny):
    """A run killed (kill -9) in its start-up leaves run.json and an empty episode file: nothing to lose."""
    out = tmp_path / "killed"
    _run(tiny, out, workers=1)
    ref = (out / EPISODES_NAME).read_bytes()
    write_episode_file(out / EPISODES_NAME, [])  # as if killed before its first episode
    assert (out / RUN_JSON_NAME).exists()
    s = _run(tiny, out, workers=1)
    assert s.ran == 2 and s.resumed_from == 0
    assert (out / EPISODES_NAME).read_bytes() == ref
    with pytest.raises(BenchmarkError, match=r"already holds a benchmark \(2 episodes\); pass --resume"):
        _run(tiny, out, workers=1)  # one with episodes is still refused


# --------------------------------------------------------------------------- Ray
@needs_ray
@pytest.mark.slow
def test_the_private_cluster_runs_with_a_token_of_its_own(tmp_path, tiny, no_token, monkeypatch):
    if not _token_auth():
        pytest.skip("this Ray has no token authentication")
    from barn_eval.bench import ray_auth

    # what Ray 2.61 did to barn-eval before: no token made for the cluster, and it does not start
    with monkeypatch.context() as m:
        m.setattr(ray_auth, "supported", lambda: False)
        with pytest.raises(BenchmarkError, match="the private Ray cluster did not start .*[Tt]oken authentication"):
            _run(tiny, tmp_path / "ray", workers=1, executor="ray")
    assert not (tmp_path / "ray").exists()  # and leaves no folder behind

    probes = tmp_path / "probes"
    probes.mkdir()
    monkeypatch.setenv("FAKE_AUTH_PROBE", str(probes))
    _run(tiny, tmp_path / "ray", workers=1, executor="ray")  # the plain rerun
    monkeypatch.delenv("FAKE_AUTH_PROBE")
    _run(tiny, tmp_path / "local", workers=1)
    assert (tmp_path / "ray" / EPISODES_NAME).read_bytes() == (tmp_path / "local" / EPISODES_NAME).read_bytes()

    seen = [json.loads(p.read_text()) for p in probes.glob("probe-*.json")]
    assert seen, "no Ray worker ran an episode"
    for info in seen:  # every Ray worker: authentication on, the cluster's own token in a private file
        assert info["RAY_AUTH_MODE"] == "token" and info["mode_in_worker"] == "token"
        assert info["RAY_AUTH_TOKEN"] is None
        token = Path(info["RAY_AUTH_TOKEN_PATH"])
        assert token.parent.name.startswith("barn-eval-ray-") and not token.is_relative_to(no_token)
        assert info["token_file_mode"] == 0o600 and info["token_folder_mode"] == 0o700
        assert len(info["token_sha256"]) == 64
        assert not token.exists() and not token.parent.exists()  # removed with the cluster
    assert len({info["token_sha256"] for info in seen}) == 1
    assert not (no_token / ".ray").exists()  # no token written to the user's home
    assert all(os.environ.get(v) is None for v in AUTH_VARS)  # this process's environment as it was


@needs_ray
@pytest.mark.slow
def test_ray_address_uses_the_users_token_and_names_the_variables_without_it(tmp_path, tiny, no_token,
                                                                            monkeypatch, capsys):
    if not _token_auth():
        pytest.skip("this Ray has no token authentication")
    from barn_eval.bench.ray_tasks import start_head
    from barn_eval.cli import main

    with start_head(1) as head:  # a cluster of someone else's, with its token in head.token_file
        with pytest.raises(BenchmarkError) as e:
            _run(tiny, tmp_path / "none", executor="ray", ray_address=head.address)
        msg = str(e.value)
        assert "token authentication" in msg and "RAY_AUTH_TOKEN" in msg and "RAY_AUTH_TOKEN_PATH" in msg
        assert "\n" not in msg and not (tmp_path / "none").exists()
        monkeypatch.setenv("RAY_AUTH_TOKEN", "not-the-token")
        capsys.readouterr()
        assert main(["benchmark", "--worlds", "barn300:0", "--planners", "fake_good", "--speeds", "1.0", "--quiet",
                     "--executor", "ray", "--ray-address", head.address, "--out", str(tmp_path / "wrong")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "RAY_AUTH_TOKEN_PATH" in err[0], err
        monkeypatch.delenv("RAY_AUTH_TOKEN")
        monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", str(head.token_file))  # the user's token, from their environment
        s = _run(tiny, tmp_path / "theirs", executor="ray", ray_address=head.address)
        assert s.ran == 2
    assert not head.token_file.exists()


def test_workers_that_cannot_start_stop_the_run_and_leave_no_folder(tmp_path, tiny, monkeypatch):
    """A worker process that dies before it is ready (here: importing the episode function kills it)."""
    (tmp_path / "mods").mkdir()
    (tmp_path / "mods" / "dies_on_import.py").write_text("import os\nos._exit(5)\n")
    monkeypatch.syspath_prepend(str(tmp_path / "mods"))
    with pytest.raises(BenchmarkError, match=r"a worker process exited \(exit code 5\) before it was ready"):
        run_benchmark(_cfg(tiny), tmp_path / "out", workers=2, episode_fn="dies_on_import:episode", progress=False)
    assert not (tmp_path / "out").exists()
