"""The house plan as a test: barn_eval's packages form layers, and no module imports from a layer above its own.

Data flows down: the protocol's constants and the strict config builder at the bottom, then the worlds, the
simulator, the planner API and the navigation stack, the episode, what is built on episodes (the Gymnasium
env, the scenarios, the planner registry, the trainers' harness), the planners themselves, the episode
benchmark, the results and speed benchmarks read from it, and the command line on top. Every import counts,
also those inside functions (a lazy import is still a dependency). The planners (``planners/``) are a layer
of their own: barn_eval's library never imports them (the registry finds them by entry point); only the
command line may.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# bottom to top; a unit may import its own layer and the layers below
LAYERS: list[set[str]] = [
    {"protocol", "names"},
    {"config", "rules", "versions", "worlds"},
    {"sim"},
    {"agents", "nav"},
    {"episode"},
    {"envs", "scenarios", "registry"},
    {"training"},
    {"planners"},
    {"bench"},
    {"results", "perf"},
    {"cli", "__main__"},
]
LAYER_OF = {u: i for i, layer in enumerate(LAYERS) for u in layer}
# modules the house plan removes (issue 19), exempt until they are gone
LEAVING = {"planners.drl_nsuo.corner", "planners.drl_nsuo.evaluate"}


def unit(module: str) -> str | None:
    """The layer unit of a dotted module name: planners, barn_eval's top-level module or package name."""
    parts = module.split(".")
    if parts[0] == "planners":
        return "planners"
    if parts[0] != "barn_eval":
        return None
    return parts[1] if len(parts) > 1 else "barn_eval"


def imports(path: Path, module: str) -> list[tuple[str, int]]:
    """(imported module, line) of every import in ``path`` (relative imports resolved)."""
    pkg = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                head = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join(head + ([base] if base else []))
            if base == "barn_eval":  # from barn_eval import protocol, cli, ...
                out += [(f"barn_eval.{a.name}", node.lineno) for a in node.names]
            else:
                out.append((base, node.lineno))
    return out


def modules() -> dict[str, Path]:
    out = {}
    for top in ("barn_eval", "planners"):
        for p in sorted((ROOT / top).rglob("*.py")):
            parts = p.relative_to(ROOT).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    return out


def test_every_unit_has_a_layer():
    units = {u for m in modules() if (u := unit(m)) not in (None, "barn_eval")}
    missing = sorted(units - set(LAYER_OF))
    assert not missing, f"give these packages a layer in LAYERS: {missing}"


def test_no_module_imports_from_a_layer_above_its_own():
    upward = []
    for m, p in modules().items():
        src = unit(m)
        if src == "barn_eval" or m in LEAVING:  # barn_eval/__init__ registers the env lazily (a string)
            continue
        for name, line in imports(p, m):
            dst = unit(name)
            if dst in (None, "barn_eval") or dst == src:
                continue
            if LAYER_OF[dst] > LAYER_OF[src]:
                upward.append(f"{p.relative_to(ROOT)}:{line} ({src}) imports {name} ({dst})")
    assert not upward, "upward imports:\n" + "\n".join(upward)


def test_the_layering_check_sees_an_upward_import(tmp_path):
    """The check itself: a simulator module importing the episode is caught, a lazy import included."""
    p = tmp_path / "bad.py"
    p.write_text("def f():\n    from barn_eval.episode.loop import run_episode\n")
    (name, line), = imports(p, "barn_eval.sim.bad")
    assert unit(name) == "episode" and line == 2
    assert LAYER_OF[unit(name)] > LAYER_OF["sim"]
