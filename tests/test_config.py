"""Strict config building: unknown keys, wrong types, TOML errors, overrides."""

from dataclasses import dataclass, field

import pytest

from barn_eval.agents.api import PlannerConfig
from barn_eval.config import ConfigError, build, field_docs, load_toml, parse_overrides


@dataclass(frozen=True)
class Cfg(PlannerConfig):
    max_vel_x: float = field(default=0.5, metadata={"help": "m/s"})
    samples: int = 6
    dwa: bool = True
    name: str = "x"
    scales: tuple[float, ...] = (1.0, 2.0)

    def validate(self):
        if self.max_vel_x <= 0:
            raise ValueError(f"max_vel_x must be > 0, got {self.max_vel_x}")
        if self.samples < 1:
            raise ValueError(f"samples must be >= 1, got {self.samples}")


def test_build_coerces_strings_from_the_command_line():
    cfg = build(Cfg, parse_overrides(["max_vel_x=1.0", "samples=12", "dwa=false", "scales=3,4"]))
    assert cfg == Cfg(max_vel_x=1.0, samples=12, dwa=False, scales=(3.0, 4.0))


def test_unknown_key_names_the_key_the_closest_match_and_the_valid_keys():
    with pytest.raises(ConfigError) as e:
        build(Cfg, {"max_vel": 1.0})
    msg = str(e.value)
    assert "'max_vel'" in msg and "did you mean 'max_vel_x'" in msg and "samples" in msg


@pytest.mark.parametrize("values, needle", [
    ({"samples": "six"}, "Cfg.samples: expected int"),
    ({"samples": 1.5}, "Cfg.samples: expected int"),
    ({"dwa": "maybe"}, "Cfg.dwa: expected bool"),
    ({"max_vel_x": -1.0}, "max_vel_x must be > 0"),
    ({"samples": 0}, "samples must be >= 1"),
])
def test_wrong_types_and_values_are_named(values, needle):
    with pytest.raises(ConfigError, match=needle):
        build(Cfg, values)


def test_toml_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("max_vel_x = = 1\n")
    with pytest.raises(ConfigError, match="bad.toml: not valid TOML"):
        load_toml(bad)
    good = tmp_path / "good.toml"
    good.write_text("max_vel_x = 0.8\nsamples = 3\n")
    assert build(Cfg, load_toml(good)) == Cfg(max_vel_x=0.8, samples=3)
    with pytest.raises(ConfigError, match="no such config file"):
        load_toml(tmp_path / "missing.toml")
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        parse_overrides(["novalue"])


def test_field_docs_lists_defaults_and_help():
    docs = {name: (tp, default, h) for name, tp, default, h in field_docs(Cfg)}
    assert docs["max_vel_x"] == ("float", 0.5, "m/s")
    assert docs["samples"][1] == 6
