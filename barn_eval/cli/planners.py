"""``barn-eval planners [--json]``: every planner, its rate, global path, learned, config fields."""

from __future__ import annotations

import json

from barn_eval import registry


def _fmt_default(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    return repr(v) if isinstance(v, str) else str(v)


def cmd_planners(args) -> int:
    rows = registry.describe()
    if args.json:
        out = []
        for r in rows:
            r = dict(r)
            if "fields" in r:
                r["fields"] = [{"name": n, "type": t, "default": d, "help": h} for n, t, d, h in r["fields"]]
            out.append(r)
        print(json.dumps(out, indent=1, default=str))
        return 0
    for r in rows:
        if not r["ok"]:
            print(f"{r['name']}  BROKEN ({r['source']}, {r['target']}): {r['error']}")
            print()
            continue
        print(f"{r['name']}  control {r['control_rate_hz']:g} Hz, global path: "
              f"{'yes' if r['uses_global_path'] else 'no'}, learned: {'yes' if r['learned'] else 'no'}"
              f"  [{r['source']}, {r['target']}]")
        for name, tp, default, help_ in r["fields"]:
            text = f"    {name} ({tp}) = {_fmt_default(default)}"
            print(f"{text:<52s} {help_}" if help_ else text)
        print()
    return 0


def add_commands(subparsers) -> None:
    p = subparsers.add_parser(
        "planners", help="list every planner: rate, global path, learned, config fields",
        description="List every registered planner (the built-in ones and installed plugins): its control "
        "rate, whether it uses the global path, whether it is learned, where it comes from, and each config "
        "field with its type, default and meaning (set them with 'barn-eval run --set KEY=VALUE' or "
        "'--planner-config FILE.toml'). A planner that cannot be loaded is listed as BROKEN with the reason.")
    p.add_argument("--json", action="store_true", help="print a JSON list instead of text")
    p.set_defaults(func=cmd_planners)
