"""The protocols run on the real BARN worlds by default; barn300 stays a named set."""

from barn_eval import protocol as P
from barn_eval.bench.config import (
    DEFAULT_WORLD_SET,
    BenchmarkConfig,
    default_world_set,
    paper_world_ids,
    protocol_defaults,
)
from barn_eval.cli import build_parser
from barn_eval.results.paper_table import PAPER_NOTE, paper_note
from barn_eval.worlds.world import resolve_world_set


def test_default_world_set_is_barn_real():
    assert DEFAULT_WORLD_SET == "barn_real"
    assert BenchmarkConfig(planners=("dwa",)).world_set == "barn_real"
    args = build_parser().parse_args(["benchmark", "--out", "x"])
    # no --worlds: the protocol's set, which for the static protocols (and dynamic) is the runner's
    assert args.worlds is None
    for protocol in ("paper", "challenge", "all300", "dynamic"):
        assert default_world_set(protocol) == DEFAULT_WORLD_SET
    assert default_world_set("corner") == "corner" and default_world_set("crowd") == "crowd"


def test_protocols_draw_from_the_real_set():
    ws = resolve_world_set(DEFAULT_WORLD_SET)
    assert ws.ids == list(range(300))
    ids, runs = protocol_defaults("paper", ws.ids)
    assert runs == 1 and len(ids) == P.PAPER_SET_SIZE == 100 and set(ids) <= set(ws.ids)
    # the same seed-2025 draw as on any set with ids 0..299 (barn300's ids too)
    assert ids == paper_world_ids(resolve_world_set("barn300").ids)
    ids, runs = protocol_defaults("challenge", ws.ids)
    assert ids == tuple(range(0, 300, 6)) and runs == 10
    ws.load(207)  # the trace world of the paper's figure exists


def test_barn300_stays_a_named_set():
    ws = resolve_world_set("barn300")
    assert len(ws) == 300 and ws.index["source"] == "generated"
    assert BenchmarkConfig(world_set="barn300", planners=("dwa",)).world_set == "barn300"


def test_table_note_follows_the_test_set():
    assert paper_note(["barn300"]) == PAPER_NOTE  # committed generated-set tables unchanged
    real = paper_note(["barn_real", "barn_real"])
    assert "worlds/barn_real is the real BARN dataset" in real and "barn300" not in real
    assert "mine" in paper_note(["mine", "barn_real"])
