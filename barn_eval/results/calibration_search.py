"""The search of ``barn-eval calibrate``: fit the few global values of a simulator profile that no
source gives, on the Gazebo DWA log (``make calibrate``: the committed search, results/calibration).

The data folder (default ../shared/gazebo_dwa_calibration: 25 real BARN worlds and the challenge's
250 Gazebo runs of move_base DWA on them) is split into fixed fit and check halves (alternate
worlds). A coordinate search over the --param values (each parameter in turn, the others held at
their best so far; ``lag_s`` sets both lag_v_s and lag_w_s) minimises barn_eval.results.calibration.loss on
the fit half only; the chosen values are then run on all worlds and scored on the fit half, the
check half and both. Every value is global: nothing is chosen per world.

Episodes are those of the benchmark: DWA at --speed under the rule set challenge2022 (the log's: start
(-2, 3, 1.57), success within 0.5 m, the clock from 0.1 m of motion), --runs per
world, seeds from the episode identity with the world set named --set-name (barn_real: the same
seeds as `barn-eval benchmark --worlds barn_real:...`).

Writes to --out: sweep.csv (every evaluated candidate), chosen.json (values, scores, targets),
episodes.csv (the chosen profile's --runs runs per world), scores.md, scatter.png (per-world success fraction,
ours against Gazebo's, with the diagonal).
"""

from __future__ import annotations

import csv
import json
import math
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from barn_eval.episode.loop import EpisodeOptions, run_episode
from barn_eval.protocol import Status
from barn_eval.results import calibration as C
from barn_eval.rules import rule_set
from barn_eval.sim.specs import KINEMATIC_DRIVE_OFF, profile_preset
from barn_eval.worlds import barn_io
from barn_eval.worlds.world import write_world_set

ROOT = Path(__file__).resolve().parent.parent.parent
DEFAULT_DATA = ROOT.parent / "shared" / "gazebo_dwa_calibration"
CALIBRATION_RULES = "challenge2022"  # the log was written under the March 2022 run.py (barn_eval.rules)


def parse_param(text: str) -> tuple[str, list[float]]:
    name, _, vals = text.partition("=")
    if not vals:
        raise C.CalibrationDataError(f"--param must be NAME=V1,V2,..., got {text!r}")
    try:
        return name.strip(), [float(v) for v in vals.split(",")]
    except ValueError:
        raise C.CalibrationDataError(f"--param {text!r}: values must be numbers") from None


# what a searched wheel_mu switches off and records in chosen.json: the kinematic fits' searched fields (the
# preset's other kinematic fields, wheel_slip and drive_noise, are off already)
_RESPONSE_OFF = {k: KINEMATIC_DRIVE_OFF[k] for k in ("lag_v_s", "lag_w_s", "turn_slip", "icr_offset_m")}


def expand(values: dict[str, float]) -> dict[str, float]:
    """Profile fields of searched names: ``lag_s`` sets both lags; ``wheel_mu`` (the rigid drive) switches
    the kinematic response off, and a kinematic field named without ``wheel_mu`` switches the rigid drive off
    (the preset's), so either drive can be searched; naming both is left to the profile, which refuses it."""
    out = dict(values)
    if "lag_s" in out:
        lag = out.pop("lag_s")
        out["lag_v_s"] = out["lag_w_s"] = lag
    if out.get("wheel_mu") is not None:
        out = {**_RESPONSE_OFF, **out}
    elif "wheel_mu" not in out and any(k in KINEMATIC_DRIVE_OFF for k in out):
        out["wheel_mu"] = None
    return out


# ------------------------------------------------------------------ workers
_W: dict = {}


def _init(world_dir: str, set_name: str):
    from barn_eval.worlds.world import resolve_world_set

    _W["set"] = resolve_world_set(world_dir)
    _W["name"] = set_name
    _W["worlds"] = {}


def _episode(task):
    from barn_eval.bench.config import episode_seed
    from barn_eval.registry import make

    planner_name, speed, world_id, run, profile_fields = task[:5]
    planner_overrides = task[5] if len(task) > 5 else None
    ws = _W["set"]
    rules = rule_set(CALIBRATION_RULES)
    if world_id not in _W["worlds"]:
        _W["worlds"][world_id] = rules.apply(ws.load(world_id))
    world = _W["worlds"][world_id]
    profile = profile_preset("gazebo").replace(**profile_fields) if profile_fields else profile_preset("gazebo")
    seed = episode_seed(0, _W["name"], world_id, run, speed)
    opt = EpisodeOptions(profile=profile, clock_start=rules.clock, timeout_s=rules.timeout_s,
                         success_radius=rules.success_radius, record_trajectory=False, act_budget_s=30.0)
    res = run_episode(world, make(planner_name, planner_overrides), max_speed=speed, seed=seed, options=opt)
    return (world_id, run, seed, res.status.value, res.time_s, res.min_clearance_m, res.error)


def evaluate(pool, planner, speed, worlds, runs, fields, planner_overrides=None) -> list[tuple]:
    tasks = [(planner, speed, w, r, fields, planner_overrides) for w in worlds for r in range(runs)]
    return list(pool.map(_episode, tasks, chunksize=1))


def to_runs(rows) -> list[C.Run]:
    out = []
    for w, _r, _s, status, t, _c, _e in rows:
        out.append(C.Run(w, status == Status.SUCCESS.value, status == Status.COLLISION.value,
                         status not in (Status.SUCCESS.value, Status.COLLISION.value), t))
    return out


def fmt(c: dict) -> str:
    return (f"MAD {c['mad']:.3f} (constant guess {c['mad_constant_guess']:.3f}), r {c['pearson_r']:.2f}, "
            f"SR {100 * c['sr']:.1f} % (Gazebo {100 * c['gazebo_sr']:.1f}), CR {100 * c['cr']:.1f} % "
            f"(Gazebo {100 * c['gazebo_cr']:.1f}), TO {100 * c['to']:.1f} %, mean success time "
            f"{c['mean_success_time_s']:.1f} s (Gazebo {c['gazebo_mean_success_time_s']:.1f})")


def scatter(path: Path, sim_runs, ref_runs, fit, check):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fs, fr = C.success_fractions(sim_runs), C.success_fractions(ref_runs)
    fig, ax = plt.subplots(figsize=(4.6, 4.4), dpi=150)
    ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--", label="agreement")
    for ws, mk, lab in ((fit, "o", "fit half"), (check, "s", "check half")):
        ax.scatter([fr[w] for w in ws], [fs[w] for w in ws], marker=mk, s=28, alpha=0.75, label=lab)
        for w in ws:
            if abs(fr[w] - fs[w]) >= 0.3:
                ax.annotate(str(w), (fr[w], fs[w]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.set_xlabel("Gazebo success fraction (10 runs)")
    ax.set_ylabel("barn-eval gazebo-profile success fraction")
    ax.set_xlim(-0.05, 1.05)
    ax.set_ylim(-0.05, 1.05)
    ax.set_title("DWA at 0.5 m/s, per real BARN world", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def calibrate(args) -> int:
    """The search and the final evaluation of ``barn-eval calibrate`` (its options: barn_eval/cli/calibrate.py);
    writes the files of --out. Bad input raises CalibrationDataError (exit 2)."""
    out = Path(args.out)
    if out.exists() and not args.force:
        raise C.CalibrationDataError(f"{out} exists; pass --force to replace it")
    if min(args.workers, args.runs, args.search_runs, args.passes) < 1:
        raise C.CalibrationDataError("--workers, --runs, --search-runs and --passes must be >= 1")
    try:
        worlds_map = barn_io.import_barn_dir(args.data, set_name=args.set_name)
        ref = C.read_log(args.data, worlds_map.keys())
        params = [parse_param(p) for p in (args.param or C.DEFAULT_PARAMS)]
        fixed = {}
        for p in args.fixed:
            name, vals = parse_param(p)
            fixed[name] = vals[0]
        for name, vals in params:  # validate every candidate value before running anything
            for v in vals:
                profile_preset("gazebo").replace(**expand({**fixed, name: v}))
    except (ValueError, OSError) as e:
        raise C.CalibrationDataError(str(e)) from None
    logged = sorted({r.world for r in ref})
    if args.worlds:
        keep = {int(w) for w in args.worlds.split(",")}
        logged = [w for w in logged if w in keep]
        ref = [r for r in ref if r.world in keep]
    fit, check = C.split_worlds(logged)
    tmp = tempfile.mkdtemp(prefix="barn_calib_")
    world_dir = Path(tmp) / args.set_name
    write_world_set(world_dir, worlds_map, {"source": str(args.data)})
    out.mkdir(parents=True, exist_ok=True)
    sweep_rows = []
    t_start = time.time()
    with ProcessPoolExecutor(args.workers, initializer=_init, initargs=(str(world_dir), args.set_name)) as pool:
        best = {name: vals[0] for name, vals in params}
        best.update(fixed)
        cache: dict[tuple, tuple[float, dict]] = {}

        def score(values: dict) -> tuple[float, dict]:
            key = tuple(sorted(values.items()))
            if key not in cache:
                t0 = time.time()
                rows = evaluate(pool, args.planner, args.speed, fit, args.search_runs, expand(values))
                c = C.compare(to_runs(rows), ref, fit)
                cache[key] = (C.loss(c), c)
                sweep_rows.append({**values, "loss": cache[key][0], **c, "wall_s": time.time() - t0})
                print(f"[{time.time() - t_start:6.0f} s] {values}: loss {cache[key][0]:.2f}; {fmt(c)}", flush=True)
            return cache[key]

        for _ in range(args.passes):
            for name, vals in params:
                trials = [(score({**best, name: v})[0], v) for v in vals]
                best[name] = min(trials)[1]
        rows = evaluate(pool, args.planner, args.speed, logged, args.runs, expand(best))
    sim = to_runs(rows)
    result = {"values": expand(best), "search": [p[0] + "=" + ",".join(f"{v:g}" for v in p[1]) for p in params],
              "fixed": fixed, "fit_worlds": fit, "check_worlds": check, "planner": args.planner,
              "speed": args.speed, "runs": args.runs, "search_runs": args.search_runs, "rules": CALIBRATION_RULES, "set_name": args.set_name,
              "wall_s": round(time.time() - t_start, 1)}
    for label, ws in (("fit", fit), ("check", check), ("all", logged)):
        c = C.compare(sim, ref, ws)
        result[label] = {**c, "targets": C.meets_targets(c)}
    _write(out, result, rows, sweep_rows)
    scatter(out / "scatter.png", sim, ref, fit, check)
    for label in ("fit", "check", "all"):
        print(f"{label}: {fmt(result[label])}")
    return 0


def _nan_to_none(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _nan_to_none(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_nan_to_none(v) for v in x]
    return x


def _write(out: Path, result: dict, rows, sweep_rows) -> None:
    (out / "chosen.json").write_text(json.dumps(_nan_to_none(result), indent=2, sort_keys=True,
                                                allow_nan=False) + "\n")
    with open(out / "episodes.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["world", "run", "seed", "status", "time_s", "min_clearance_m", "error"])
        for r in sorted(rows):
            w.writerow([r[0], r[1], r[2], r[3], repr(float(r[4])), repr(float(r[5])), r[6]])
    if sweep_rows:
        keys = list(dict.fromkeys(k for r in sweep_rows for k in r))
        with open(out / "sweep.csv", "w", newline="") as f:
            w = csv.DictWriter(f, keys, lineterminator="\n")
            w.writeheader()
            for r in sweep_rows:
                w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    lines = ["# Gazebo-profile calibration", "",
             f"Values: {json.dumps(result['values'], sort_keys=True)} (searched: {'; '.join(result['search'])}).", "",
             "| worlds | n | MAD | constant guess | Pearson r | SR % | CR % | TO % | mean success time s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for label in ("fit", "check", "all"):
        c = result[label]
        lines.append(f"| {label} ({c['worlds']}) | {c['runs']} | {c['mad']:.3f} | {c['mad_constant_guess']:.3f} | "
                     f"{c['pearson_r']:.2f} | {100 * c['sr']:.1f} ({100 * c['gazebo_sr']:.1f}) | "
                     f"{100 * c['cr']:.1f} ({100 * c['gazebo_cr']:.1f}) | {100 * c['to']:.1f} "
                     f"({100 * c['gazebo_to']:.1f}) | {c['mean_success_time_s']:.1f} "
                     f"({c['gazebo_mean_success_time_s']:.1f}) |")
    lines += ["", "Gazebo's figures in brackets. Targets (issue 9) on all worlds: " +
              ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in result["all"]["targets"].items()), ""]
    (out / "scores.md").write_text("\n".join(lines))

