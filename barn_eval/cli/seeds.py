"""``barn-eval seeds ROOT --out OUT``: DRL-NSUO against IPAPRec over training seeds (barn_eval.results.seeds)."""

from __future__ import annotations

from pathlib import Path


def _cmd_seeds(args) -> int:
    from barn_eval.results.seeds import load, table_md
    from barn_eval.worlds.world import atomic_write_text

    text = table_md(load(args.root))  # SeedsError (exit 2) names a folder that is not <agent>/seed<N>/<protocol>
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "table.md", text)
    print(f"wrote {out / 'table.md'}")
    return 0


def add_commands(subparsers) -> None:
    p = subparsers.add_parser(
        "seeds", help="DRL-NSUO against IPAPRec over training seeds: OUT/table.md",
        description="Score benchmark folders ROOT/<agent>/seed<N>/<protocol>/ (make seeds writes them) and "
        "write OUT/table.md: each network's corner-suite collisions and change rate and its paper-protocol "
        "rates, and the paired comparison of DRL-NSUO against IPAPRec over seeds (McNemar, bootstrap).")
    p.add_argument("root", help="folder of <agent>/seed<N>/<protocol>/ benchmark folders")
    p.add_argument("--out", required=True, help="folder for table.md")
    p.set_defaults(func=_cmd_seeds)
