"""``barn-eval worlds generate|import|export|show|stats|compare``."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from barn_eval.worlds.world import (
    WorldError,
    check_set_target,
    parse_world_ref,
    resolve_world_set,
    write_world_set,
)


def add_commands(subparsers) -> None:
    p = subparsers.add_parser(
        "worlds",
        help="generate, import, export, draw and summarise BARN world sets",
        description="BARN world sets: generate (cellular automaton), import real BARN worlds, "
        "export to Gazebo .world / mesh, draw to PNG, print difficulty metrics.",
    )
    sub = p.add_subparsers(dest="worlds_command", metavar="ACTION")
    sub.required = True

    g = sub.add_parser(
        "generate",
        help="generate a BARN-style world set (12 parameter sets x 25 = 300 worlds)",
        description="Generate worlds 0..COUNT-1 with the BARN cellular-automaton rules, "
        "deterministically from --seed (world i uses SeedSequence([seed, i])).",
    )
    g.add_argument(
        "--seed", type=int, default=0, help="generator seed (default 0; 0 is a real seed)"
    )
    g.add_argument(
        "--count",
        type=int,
        default=None,
        help="number of worlds (default 300; world i uses parameter set (i // 25) mod 12)",
    )
    g.add_argument("--out", required=True, help="output folder of the set, e.g. worlds/barn300")
    g.add_argument("--force", action="store_true",
                   help="replace --out if it is a world set holding only its own files (index.json, world_N.npz, "
                   "LICENSE, PROVENANCE.md); a folder holding anything else is refused, nothing changed")
    g.set_defaults(func=_cmd_generate)

    i = sub.add_parser(
        "import",
        help="import real BARN worlds (world_N.world + path_files/path_N.npy)",
        description="Import a directory of real BARN worlds: DIR/world_N.world (or DIR/worlds/, or the "
        "challenge layout DIR/jackal_helper/worlds/BARN/) and path_files/path_N.npy. Nothing is written "
        "until every world is read (then one rename). A source or --out folder whose name is not UTF-8 is "
        "refused (PROVENANCE.md records it); so is a file name that is not UTF-8 and looks like a world or "
        "path file (has 'world', 'path' or '.npy' in it); any other such file is skipped with a warning line. "
        "A DIR holding trajectories.json is DynaBARN (the challenge's 60 dynamic worlds, e.g. ../shared/dynabarn): "
        "its worlds/world_K.world are read with their walls and movers, each mover joined to its keyframes by "
        "plugin name (barn_eval.worlds.dynabarn_io).",
    )
    i.add_argument("dir", help="directory holding the BARN worlds (or DynaBARN's trajectories.json and worlds/)")
    i.add_argument("--out", required=True, help="output folder of the set, e.g. worlds/barn_real")
    i.add_argument("--force", action="store_true",
                   help="replace --out if it is a world set holding only its own files (index.json, world_N.npz, "
                   "LICENSE, PROVENANCE.md); a folder holding anything else is refused, nothing changed")
    i.add_argument("--full", action="store_true",
                   help="require the whole BARN dataset (world_0..world_299 and their path files)")
    i.set_defaults(func=_cmd_import)

    e = sub.add_parser(
        "export",
        help="export a world to a Gazebo .world (BARN layout) or a mesh (STL/GLB)",
        description="Export worlds of a set. REF is SET, SET:ID or SET:A-B,C (SET = a folder or a "
        "set name under worlds/). Writes world_N.world (+ path_files/path_N.npy) or world_N.stl/.glb.",
    )
    _add_ref(e, "world reference, e.g. barn300:17")
    e.add_argument("--out", required=True, help="output folder")
    e.add_argument(
        "--format", choices=("world", "stl", "glb"), default="world",
        help="output format: a Gazebo .world (BARN layout), or a mesh (default: world)"
    )
    e.add_argument("--force", action="store_true", help="overwrite existing files")
    e.set_defaults(func=_cmd_export)

    s = sub.add_parser(
        "show",
        help="draw a world with its path, start and goal to PNG",
        description="Draw worlds to PNG files (obstacles, reference path, start, goal).",
    )
    _add_ref(s, "world reference, e.g. barn300:17 or barn300:0-5")
    s.add_argument("--out", required=True, help="PNG file (one world) or folder (several)")
    s.add_argument("--force", action="store_true", help="overwrite existing PNG files")
    s.set_defaults(func=_cmd_show)

    t = sub.add_parser(
        "stats",
        help="print the difficulty metrics of a set as a table",
        description="Print per-world difficulty metrics (raw; --normalised for z-scores over the set), "
        "a summary and a legend of the columns with their units (definitions: barn_eval/worlds/metrics.py).",
    )
    t.add_argument("ref", help="set or world reference, e.g. barn300 or barn300:0-24")
    t.add_argument("--normalised", action="store_true", help="print the normalised metrics")
    t.add_argument("--csv", action="store_true", help="CSV instead of an aligned table")
    t.set_defaults(func=_cmd_stats)

    # worlds compare A B: its parser and command live in barn_eval/worlds/compare.py
    from barn_eval.worlds import compare

    compare.add_command(sub)


def _add_ref(parser, help_: str) -> None:
    """The world reference, positional (REF) or as --world REF, as `barn-eval run --world` takes it."""
    parser.add_argument("ref", nargs="?", default=None, metavar="REF", help=help_ + " (or --world REF)")
    parser.add_argument("--world", default=None, metavar="REF", help="the same reference as an option, "
                        "e.g. --world barn300:17 (as in 'barn-eval run')")


def _ref(args) -> str:
    if args.ref and args.world and args.ref != args.world:
        raise WorldError(f"two world references ({args.ref!r} and --world {args.world!r}); give one")
    ref = args.ref or args.world
    if not ref:
        raise WorldError(f"worlds {args.worlds_command}: name the world(s), as REF or --world REF (e.g. barn300:17)")
    return ref


# ----------------------------------------------------------------------------
def _set_name(out: Path) -> str:
    """The set's name: its folder's name (also for --out . or a path ending in ..)."""
    return Path(os.path.abspath(out)).name


def _cmd_generate(args) -> int:
    from barn_eval.worlds import generator as G

    count = G.DEFAULT_COUNT if args.count is None else args.count
    if args.seed < 0:
        raise WorldError(f"--seed must be >= 0, got {args.seed}")
    out = Path(args.out)
    _check_out(out, args.force)
    t0 = time.perf_counter()
    name = _set_name(out)
    worlds = G.generate_set(args.seed, count, set_name=name)
    meta = {
        "name": name,
        "source": "generated",
        "generator": G.GENERATOR_VERSION,
        "seed": int(args.seed),
        "count": int(count),
    }
    ws = write_world_set(out, worlds, meta, overwrite=args.force)
    dt = time.perf_counter() - t0
    print(
        f"wrote {len(ws)} worlds to {out} in {dt:.1f} s (seed {args.seed}, set hash {ws.set_hash[:16]})"
    )
    return 0


def _cmd_import(args) -> int:
    from barn_eval.worlds import barn_io
    from barn_eval.worlds.world import WorldSet

    out = Path(args.out)
    barn_io.check_utf8_path(args.dir, "the source folder")
    barn_io.check_utf8_path(out, "--out")
    _check_out(out, args.force)
    src = Path(os.path.abspath(args.dir))
    from barn_eval.worlds import dynabarn_io

    if dynabarn_io.is_dynabarn_dir(src):
        return _import_dynabarn(args, src, out)
    if args.full:
        barn_io.check_full_dataset(args.dir)
    notes: list[str] = []
    worlds = barn_io.import_barn_dir(args.dir, set_name=_set_name(out), notes=notes)
    meta = {"name": _set_name(out), "source": "barn", "imported_from": str(Path(args.dir).resolve().name)}
    command = " ".join(["barn-eval worlds import", args.dir, "--out", args.out]
                       + ["--full"] * args.full)  # --force changes nothing in the set
    # LICENSE and PROVENANCE.md are made before anything is written, and go in with the worlds in one swap
    set_hash = WorldSet(out, {"worlds": [{"id": n, "hash": w.content_hash} for n, w in worlds.items()]}).set_hash
    files = barn_io.source_notes(src, command, set_hash)
    ws = write_world_set(out, worlds, meta, overwrite=args.force, files=files)
    for note in notes:
        print(note if note.startswith("warning: ") else f"note: {note}", file=sys.stderr)
    print(f"imported {len(ws)} worlds from {args.dir} to {out} (set hash {ws.set_hash[:16]})")
    return 0


def _import_dynabarn(args, src: Path, out: Path) -> int:
    """DynaBARN (trajectories.json beside the world files): the 60 dynamic worlds with their movers."""
    from barn_eval.worlds import dynabarn_io
    from barn_eval.worlds.world import WorldSet

    worlds = dynabarn_io.import_dynabarn_dir(src, set_name=_set_name(out))
    meta = {"name": _set_name(out), "source": "dynabarn", "imported_from": src.name}
    command = " ".join(["barn-eval worlds import", args.dir, "--out", args.out])
    set_hash = WorldSet(out, {"worlds": [{"id": n, "hash": w.content_hash} for n, w in worlds.items()]}).set_hash
    ws = write_world_set(out, worlds, meta, overwrite=args.force,
                         files=dynabarn_io.source_notes(src, command, set_hash))
    n_movers = sum(len(dynabarn_io.movers_of(w)) for w in worlds.values())
    print(f"imported {len(ws)} DynaBARN worlds ({n_movers} movers) from {args.dir} to {out} "
          f"(set hash {ws.set_hash[:16]})")
    return 0


def _check_out(out: Path, force: bool) -> None:
    """Before any work: --out must be free, or (--force) a world set holding only its own files."""
    if out.exists() and not force:
        raise WorldError(f"{out}: output directory exists; use --force to replace it or choose another --out")
    check_set_target(out, force)


def _load_ref(ref: str):
    """(set, [ids]) for a reference; all ids when none given; unknown ids raise WorldError."""
    name, ids = parse_world_ref(ref)
    ws = resolve_world_set(name)
    if ids is None:
        ids = ws.ids
    known = set(ws.ids)
    for i in ids:
        if i not in known:
            ws.load(i)  # raises the WorldError naming the set and its ids
    return ws, ids


def _cmd_export(args) -> int:
    from barn_eval.worlds import barn_io

    ws, ids = _load_ref(_ref(args))
    out = Path(args.out)
    if not args.force:  # check every target first: nothing is written if one exists
        for i in ids:
            if args.format == "world":
                targets = [out / f"world_{i}.world", out / "path_files" / f"path_{i}.npy"]
            else:
                targets = [out / f"world_{i}.{args.format}"]
            for t in targets:
                if t.exists():
                    raise WorldError(
                        f"{t}: file exists; use --force to overwrite or choose another --out"
                    )
    written = []
    for i in ids:
        w = ws.load(i)
        if args.format == "world":
            written += barn_io.export_world(w, out, i, overwrite=args.force)
        else:
            written.append(
                barn_io.export_mesh(w, out / f"world_{i}.{args.format}", overwrite=args.force)
            )
    print(f"wrote {len(written)} files to {out}")
    return 0


def _cmd_show(args) -> int:
    from barn_eval.results.figures import render

    ws, ids = _load_ref(_ref(args))
    out = Path(args.out)
    if len(ids) == 1 and out.suffix.lower() == ".png":
        files = [out]
    else:
        if out.suffix.lower() == ".png":
            raise WorldError(f"{out}: {len(ids)} worlds need an output folder, not a .png file")
        files = [out / f"{ws.name}_{i:03d}.png" for i in ids]
    if not args.force:  # check every target first: nothing is written if one exists
        for f in files:
            if f.exists():
                raise WorldError(f"{f}: file exists; use --force to overwrite or choose another --out")
    for i, f in zip(ids, files):
        render.save_world_png(ws.load(i), f)
    print(f"wrote {len(files)} PNG file(s): {files[0]}" + (" ..." if len(files) > 1 else ""))
    return 0


def _cmd_stats(args) -> int:
    import csv

    from barn_eval.worlds import metrics as M

    ws, ids = _load_ref(args.ref)
    keys = [M.NORM_PREFIX + k for k in M.METRIC_NAMES] if args.normalised else list(M.METRIC_NAMES)
    short = ["dist", "vis", "disp", "chardim", "tort"]
    header = ["id", "fill", "smooth", "cyl", "path_m"] + [
        ("n_" if args.normalised else "") + s for s in short
    ]
    rows = []
    for i in ids:
        w = ws.load(i)
        rows.append(
            [
                i,
                w.params.get("fill", ""),
                w.params.get("smooth", ""),
                len(w.cylinders),
                round(w.path_length, 3),
            ]
            + [_fmt(w.metrics.get(k)) for k in keys]
        )
    if args.csv:
        wr = csv.writer(sys.stdout, lineterminator="\n")
        wr.writerow(header)
        wr.writerows(rows)
        return 0
    widths = [max(len(str(h)), *(len(str(r[j])) for r in rows)) for j, h in enumerate(header)]
    print("  ".join(str(h).rjust(wd) for h, wd in zip(header, widths)))
    for r in rows:
        print("  ".join(str(v).rjust(wd) for v, wd in zip(r, widths)))
    import numpy as np

    print(f"\n{ws.name}: {len(rows)} worlds, set hash {ws.set_hash[:16]}")
    for j, h in enumerate(header[4:], start=4):
        vals = np.array([float(r[j]) for r in rows if r[j] != ""], dtype=float)
        if len(vals):
            print(
                f"  {h:>9}: min {vals.min():8.3f}  mean {vals.mean():8.3f}  max {vals.max():8.3f}"
            )
    print("\n" + stats_legend(args.normalised))
    return 0


def stats_legend(normalised: bool = False) -> str:
    """What each column of `worlds stats` is, with its unit (barn_eval/worlds/metrics.py has the definitions)."""
    from barn_eval.protocol import CELL_SIZE

    cells = f"grid cells of {CELL_SIZE:g} m, on the C-space"
    lines = [
        "columns:",
        "  fill     generated world: the generator's initial fill parameter; imported: the measured share "
        "of filled cells (0-1)",
        "  smooth   generated world: the generator's smoothing iterations (imported: none)",
        "  cyl      obstacle cylinders (count)",
        "  path_m   reference path length, m",
        f"  dist     mean distance to the closest obstacle along the path, {cells}",
        f"  vis      mean visibility: free run over 8 directions, {cells}",
        "  disp     mean dispersion: obstacle/free changes around 16 rays of 3 cells (count, 0-16)",
        f"  chardim  mean characteristic dimension: narrowest free length through a cell, {cells}",
        "  tort     tortuosity: path length / straight-line distance (ratio, >= 1)",
    ]
    if normalised:
        lines.append("  n_*      the metric as a z-score over the set (unitless; (x - mean) / std)")
    return "\n".join(lines)


def _fmt(v):
    if v is None:
        return ""
    return f"{float(v):.3f}"
