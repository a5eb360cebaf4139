"""Scenario files: a user's own scenario set in TOML (``--worlds my_scenarios.toml``).

::

    name = "my_corner"          # the set's name (the world_set column); default: the file's stem
    protocol = "corner"         # the scenario protocol that runs it: corner | crowd
    base = "corner/env2"        # the static world: "corner/env2", "corner/renv3", "crowd/renv4"
                                # (built-in geometries), or "SET:ID" (a world of a BARN world set)
    region = [1.0, 6.0, 1.5]    # optional (x, y, radius) m: the marked region of the change rate

    [[instance]]                # one per instance (ids 0, 1, ... in file order)
    name = "fast box"
    [[instance.obstacle]]       # its moving obstacles (barn_eval.sim.MovingObstacle fields)
    name = "SRob1"
    path = [[9.5, 7.0], [-5.5, 7.0]]   # at least two (x, y) points
    speed = 1.7                 # m/s, positive and finite (or one per segment)
    shape = "rectangle"         # circle (radius) | rectangle (length, width)
    length = 0.6
    width = 0.4
    start_time = 2.0            # s
    mode = "once"               # once | loop | back_and_forth

Obstacles are fixed in the file (the same at every speed and seed). Every error names the file,
the instance and the obstacle.
"""

from __future__ import annotations

from pathlib import Path

from barn_eval.scenarios import (
    ScenarioError,
    ScenarioInstance,
    ScenarioSet,
    make_obstacle,
    validate,
)

OBSTACLE_KEYS = {"name", "path", "speed", "shape", "radius", "length", "width", "start_time", "mode",
                 "trigger_region"}
TOP_KEYS = {"name", "protocol", "base", "region", "instance"}
FILE_PROTOCOLS = ("corner", "crowd")


def _base_world(base: str, where: str):
    if base in ("corner/env2", "corner/renv3"):
        from barn_eval.scenarios.corner import corner_world

        return corner_world(renv3=base.endswith("renv3"), name=base)
    if base == "crowd/renv4":
        from barn_eval.scenarios.crowd import crowd_instance

        return crowd_instance(base, "renv4", (0.0, 0.0), (10.0, 0.0), 0, 0, 1.0, 0, 0).world
    if ":" in base:
        from barn_eval.worlds.world import parse_world_ref, resolve_world_set

        set_name, ids = parse_world_ref(base)
        if not ids or len(ids) != 1:
            raise ScenarioError(f"{where}: base {base!r} must name one world, SET:ID")
        return resolve_world_set(set_name).load(ids[0])
    raise ScenarioError(f"{where}: unknown base {base!r}; valid: corner/env2, corner/renv3, crowd/renv4, SET:ID")


class FileScenarioSet(ScenarioSet):
    def __init__(self, path: Path, name: str, protocol: str, world, region, instances: list[ScenarioInstance]):
        super().__init__(name, protocol, len(instances), ref=str(path.resolve()))
        self.path = path
        self._instances = instances

    def instance(self, i: int, max_speed: float, seed: int) -> ScenarioInstance:
        return self._instances[self._check_id(i)]


def load_scenario_file(path: Path) -> FileScenarioSet:
    from barn_eval.config import load_toml

    where = str(path)
    data = load_toml(path)
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {unknown}; valid: {', '.join(sorted(TOP_KEYS))}")
    name = str(data.get("name", path.stem))
    protocol = data.get("protocol")
    if protocol not in FILE_PROTOCOLS:
        raise ScenarioError(f"{where}: protocol must be one of {', '.join(FILE_PROTOCOLS)}, got {protocol!r}")
    if "base" not in data:
        raise ScenarioError(f"{where}: no base (the static world), e.g. base = \"corner/env2\"")
    world = _base_world(str(data["base"]), where)
    region = data.get("region")
    if region is not None:
        try:
            region = tuple(float(v) for v in region)
            if len(region) != 3 or region[2] <= 0:
                raise ValueError
        except (TypeError, ValueError):
            raise ScenarioError(f"{where}: region must be [x, y, radius] with radius > 0, got {data['region']!r}") from None
    raw = data.get("instance") or []
    if not isinstance(raw, list) or not raw:
        raise ScenarioError(f"{where}: no [[instance]] tables")
    instances = []
    for i, inst in enumerate(raw):
        iname = f"{name}/{inst.get('name', i)}"
        obs = []
        for j, ob in enumerate(inst.get("obstacle") or []):
            bad = sorted(set(ob) - OBSTACLE_KEYS)
            label = f"{where}: scenario {iname!r}: moving obstacle {ob.get('name') or j!r}"
            if bad:
                raise ScenarioError(f"{label}: unknown key(s) {bad}; valid: {', '.join(sorted(OBSTACLE_KEYS))}")
            if "path" not in ob:
                raise ScenarioError(f"{label}: no path (at least two [x, y] points)")
            kw = {k: v for k, v in ob.items() if k != "path"}
            if isinstance(kw.get("speed"), list):
                kw["speed"] = tuple(kw["speed"])
            if "trigger_region" in kw:
                kw["trigger_region"] = tuple(kw["trigger_region"])
            try:
                obs.append(make_obstacle(f"{where}: {iname}", j, waypoints=tuple(map(tuple, ob["path"])), **kw))
            except TypeError:
                raise ScenarioError(f"{label}: path must be a list of [x, y] points, got {ob['path']!r}") from None
        si = ScenarioInstance(iname, protocol, world, tuple(obs), region)
        validate(si)
        instances.append(si)
    return FileScenarioSet(path, name, protocol, world, region, instances)
