"""What run.json records beside the configuration, and what a resume compares.

Git commit, package versions, and per planner its class attributes, resolved config, whether it
loads, and the sha256 of every weights or config file it loaded (``barn_eval.agents.weights``): a resume
whose files differ is refused naming the file, unless asked to continue (then both are recorded).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path

from barn_eval.bench.config import BenchmarkConfig, BenchmarkError, jsonable
from barn_eval.bench.files import one_line
from barn_eval.versions import ROOT


def display_path(path: str) -> str:
    p = Path(path)
    try:
        return str(p.relative_to(ROOT))
    except ValueError:
        return str(p)


def load_planner(name: str, overrides: dict, *, world, max_speed: float, options,
                 act: bool = True) -> tuple[object, dict]:
    """(planner, {file: sha256}): constructed (a hang bounded by the per-call budget's wall-clock
    limit) and warmed up (barn_eval.episode.warmup.warm_up; without ``act`` only its reset(), which loads the
    weights: what the runner's own process does, so that a planner crashing its process in act()
    cannot take the runner down). Raises what construction raises, BudgetExceeded for a hang,
    WeightsError for unusable weights; other warm-up failures are left to the episode."""
    from barn_eval import registry
    from barn_eval.agents.budget import BudgetExceeded, bounded_call
    from barn_eval.agents.weights import WeightsError, tracking_loads
    from barn_eval.episode.warmup import warm_up

    with tracking_loads() as files:
        planner = bounded_call("constructor", registry.make, name, overrides, budget_s=options.act_budget_s,
                               timed=False)
        try:
            warm_up(planner, world, max_speed=max_speed, options=options, act=act)
        except (WeightsError, BudgetExceeded):
            planner.close()
            raise
        except Exception:  # noqa: BLE001 - the planner's own fault: its episodes will say so
            pass
    return planner, {display_path(p): h for p, h in sorted(files.items())}


def planner_metadata(names: Sequence[str], cfg: BenchmarkConfig, *, world=None, options=None) -> dict[str, dict]:
    """Per planner: its class attributes, full resolved config, the files it loaded and whether it can
    be constructed and warmed up (a planner that fails to import or load, e.g. missing or broken
    weights, is recorded with the error: its episodes become error rows and the run goes on). Bad
    ``--set`` overrides raise ConfigError."""
    from barn_eval import registry
    from barn_eval.config import build

    meta = {}
    for name in names:
        try:
            cls = registry.get(name)
        except Exception as e:
            meta[name] = {"ok": False, "config": None, "error": one_line(f"{type(e).__name__}: {e}")}
            continue
        config = build(cls.Config, cfg.overrides_for(name))
        entry = {
            "ok": True,
            "target": registry.entries()[name].target,
            "learned": bool(cls.learned),
            "uses_global_path": bool(cls.uses_global_path),
            "config": jsonable(dataclasses.asdict(config)),
        }
        try:
            if world is None:
                cls(config).close()
            else:
                planner, files = load_planner(name, cfg.overrides_for(name), world=world,
                                              max_speed=cfg.speeds[0], options=options, act=False)
                planner.close()
                entry["files"] = files
        except Exception as e:
            entry.update(ok=False, error=one_line(f"{type(e).__name__}: {e}"))
        meta[name] = entry
    return meta


def comparable(run_meta: dict, skip: Sequence[str] = ()) -> dict:
    """The parts of run.json that must match for a resume (planners in ``skip`` not compared)."""
    planners = {n: m for n, m in run_meta["planners"].items() if n not in skip}
    config = dict(run_meta["config"])
    config.setdefault("rules", "paper")  # a run.json from before rule sets ran under the paper's rules
    if skip and isinstance(config.get("planner_overrides"), dict):  # a skipped planner's overrides may change too
        config["planner_overrides"] = {n: v for n, v in config["planner_overrides"].items() if n not in skip}
    return {
        "config": config,
        "planner_configs": {n: m.get("config") for n, m in planners.items()},
        "planner_loaded": {n: bool(m.get("ok")) for n, m in planners.items()},
        "world_set_hash": run_meta["world_set"]["hash"],
        "metric_version": run_meta["metric_version"],
    }


def differences(old, new, prefix="") -> list[str]:
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for k in sorted(set(old) | set(new)):
            out += differences(old.get(k, "<absent>"), new.get(k, "<absent>"), f"{prefix}{k}.")
        return out
    if old != new:
        o, n = json.dumps(old), json.dumps(new)
        o = o if len(o) < 80 else o[:77] + "..."
        n = n if len(n) < 80 else n[:77] + "..."
        return [f"{prefix[:-1]}: {o} there, {n} now"]
    return []


def check_files(out: Path, old: dict, meta: dict, *, allow_changed: bool) -> dict:
    """Compare the planners' loaded files with the run being resumed. A change raises BenchmarkError
    naming the file, unless ``allow_changed``: then the earlier hashes are kept beside the new ones
    (``planners.NAME.earlier_files``) and the changes returned for the run's history."""
    changed = {}
    for name, entry in meta["planners"].items():
        before = old.get("planners", {}).get(name, {})
        if "files" not in before or "files" not in entry:
            continue  # not recorded there (an older run.json) or not loaded now
        for path in sorted(set(before["files"]) | set(entry["files"])):
            o, n = before["files"].get(path), entry["files"].get(path)
            if o != n:
                changed[f"{name}:{path}"] = {"there": o, "now": n}
                if not allow_changed:
                    raise BenchmarkError(
                        f"{out}: planner {name!r} loaded {path} with sha256 {str(o)[:12]}... there and "
                        f"{str(n)[:12]}... now; the table would mix two files: restore that file, use "
                        f"another --out, or pass --allow-changed-weights to continue (both are recorded)"
                    )
        earlier = list(before.get("earlier_files", []))
        if before["files"] != entry["files"]:
            earlier.append(before["files"])
        if earlier:
            entry["earlier_files"] = earlier
    return changed
