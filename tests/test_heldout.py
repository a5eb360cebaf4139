"""The learned planners' trainers refuse the test sets by content hash, whatever they are called."""

import json
from pathlib import Path

import pytest

from barn_eval.worlds.heldout import (
    TEST_SET_HASHES,
    committed_test_world_hashes,
    refuse_test_worlds,
)
from barn_eval.worlds.world import WorldError, WorldSet, write_world_set

ROOT = Path(__file__).resolve().parent.parent
WORLDS = ROOT / "worlds"


def _copy(tmp_path, src: str, name: str, ids=None) -> Path:
    """A renamed copy of a committed set (all worlds or ``ids``)."""
    ws = WorldSet.open(WORLDS / src)
    ids = ws.ids if ids is None else ids
    meta = {k: v for k, v in ws.index.items() if k not in ("worlds", "name")}
    write_world_set(tmp_path / name, {i: ws.load(i) for i in ids}, {**meta, "name": name})
    return tmp_path / name


def test_pinned_hashes_are_the_committed_sets():
    for name, h in TEST_SET_HASHES.items():
        assert WorldSet.open(WORLDS / name).set_hash == h
    known = committed_test_world_hashes()
    assert len(known) == 600 and set(known.values()) == {"barn300", "barn_real"}


@pytest.mark.parametrize("src", ["barn_real", "barn300"])
def test_renamed_copy_of_a_test_set_is_refused(tmp_path, src):
    ws = WorldSet.open(_copy(tmp_path, src, "my_worlds"))
    with pytest.raises(WorldError, match=f"test set {src!r}"):
        refuse_test_worlds(ws)


def test_subset_or_mix_with_test_worlds_is_refused(tmp_path):
    real = WorldSet.open(WORLDS / "barn_real")
    train = WorldSet.open(WORLDS / "train")
    worlds = {i: train.load(i) for i in range(3)} | {10: real.load(120)}
    ws = write_world_set(tmp_path / "mixed", worlds, {"name": "mixed"})
    with pytest.raises(WorldError, match=r"1 of its 4 worlds are test worlds of barn_real"):
        refuse_test_worlds(ws)
    with pytest.raises(WorldError, match="barn_real"):  # the six fixture worlds are real BARN worlds
        refuse_test_worlds(WorldSet.open(WORLDS / "barn_real_sample"))


def test_train_set_passes():
    ws = WorldSet.open(WORLDS / "train")
    refuse_test_worlds(ws)
    refuse_test_worlds(ws, [ws.load(i) for i in (0, 1)])


def test_loaded_worlds_are_checked_not_the_index(tmp_path):
    # an index whose hashes were edited does not hide test worlds that are loaded
    path = _copy(tmp_path, "barn_real", "edited", ids=[3, 4])
    idx = json.loads((path / "index.json").read_text())
    for e in idx["worlds"]:
        e["hash"] = "0" * 64
    (path / "index.json").write_text(json.dumps(idx))
    ws = WorldSet.open(path)
    refuse_test_worlds(ws)  # the index alone says nothing
    with pytest.raises(WorldError, match="2 of its 2 worlds"):
        refuse_test_worlds(ws, [ws.load(i) for i in ws.ids])


@pytest.mark.parametrize("src", ["barn_real", "barn300"])
def test_trainers_refuse_test_sets_under_another_name(tmp_path, src):
    from barn_eval.training.worlds import load_train_worlds
    from planners.drl_nsuo.train_env import load_barn_worlds

    path = str(_copy(tmp_path, src, "innocent", ids=[0, 6]))
    with pytest.raises(WorldError, match=f"test set {src!r}|test worlds of {src}"):
        load_barn_worlds(path)  # drl_nsuo and ipaprec
    with pytest.raises(WorldError, match=f"test set {src!r}|test worlds of {src}"):
        load_train_worlds(path)  # e2e and drl_vo (the same loader)


def test_trainers_refuse_test_sets_by_name():
    from barn_eval.training.worlds import WorldsConfig
    from planners.drl_nsuo.train_env import EnvConfig

    for name in ("barn_real", "barn300"):
        with pytest.raises(ValueError, match="test set"):
            EnvConfig(barn_set=name)
        with pytest.raises(ValueError, match="test set"):
            WorldsConfig(world_set=name)


def test_drl_vo_trainer_refuses_barn_real_copy(tmp_path):
    from barn_eval.training.worlds import WorldsConfig
    from planners.drl_vo.train import TrainConfig, train

    path = str(_copy(tmp_path, "barn_real", "copy", ids=[0]))
    cfg = TrainConfig(worlds=WorldsConfig(world_set=path))
    with pytest.raises(WorldError, match="barn_real"):
        train(cfg, None, log=lambda *a: None)


def test_trainers_still_load_the_training_set():
    from barn_eval.training.worlds import load_train_worlds

    assert len(load_train_worlds("train", (0, 1))) == 2
