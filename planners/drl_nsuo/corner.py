"""The paper's corner experiment (Env2): a thin wrapper over the benchmark's corner suite.

The geometry, SRob1 and its timing live in the simulator layer (:mod:`barn_eval.scenarios.corner`),
where every planner runs them (``barn-eval benchmark --protocol corner``, ``make safety``). SRob1's
arrival times are fixed in the scenario (the nominal robot, the reference path at the run's maximal
speed, times 1 + f over a sweep of f and three lanes), no longer timed to each planner's own static
run. This module keeps the old entry point for DRL-NSUO / IPAPRec studies: per planner and speed,
the static Env2 run (its change-rate trace through the corner) plus the Env2 instances with SRob1,
and the pooled corner v_c over a few extra static starts.

    python -m planners.drl_nsuo.corner --planners drl_nsuo ipaprec --speed 0.5 --out DIR
"""

from __future__ import annotations

import csv
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from barn_eval.episode.loop import EpisodeOptions, run_episode
from barn_eval.scenarios.corner import (
    CORNER,
    CORNER_INSTANCES,
    CORNER_RADIUS,
    EAST_X,
    SROB1,
    WALL,
    CornerSet,
    srob1_at,
)
from barn_eval.scenarios.corner import corner_world as _corner_world
from barn_eval.sim import MovingObstacle
from barn_eval.worlds.world import World

__all__ = ["CORNER", "CornerConfig", "corner_rates", "corner_world", "run_corner", "srob1"]


@dataclass(frozen=True)
class CornerConfig:
    srob_speed: float = SROB1["speed"]  # m/s, SRob1's constant speed (the paper's)
    srob_length: float = SROB1["length"]  # m, SRob1 along its travel
    srob_width: float = SROB1["width"]  # m
    lane_margin: float = 0.05  # m, SRob1's lane keeps this far from the corridor walls
    srob_x_start_max: float = EAST_X  # m, SRob1 waits at most this far east (the suite's)
    corner_radius: float = CORNER_RADIUS  # m, "through the corner": robot centre within this of CORNER
    seed: int = 0  # episode seed
    # extra static runs for the change-rate statistic: start (x, y) in the vertical corridor
    rate_starts: tuple = ((-0.5, 0.0), (0.5, 0.0), (0.0, 2.0), (-0.5, 2.0), (0.5, 2.0))


def corner_world(start: tuple = (0.0, 0.0)) -> World:
    """The closed T-junction corner (box walls only), the robot at ``start`` heading +y."""
    return _corner_world(start)


def srob1(cfg: CornerConfig, arrive_t: float, meet_x: float, lane_y: float) -> MovingObstacle:
    """SRob1 driving west along y = lane_y (kept off the walls), its centre at (meet_x, lane_y) at ``arrive_t`` s."""
    half = 0.5 * cfg.srob_width + WALL / 2 + cfg.lane_margin
    lane_y = min(max(lane_y, 6.0 + half), 8.0 - half)
    return srob1_at(lane_y, max(arrive_t, 0.0), meet_x)


def corner_rates(result, cfg: CornerConfig = CornerConfig()) -> np.ndarray:
    """v_c of the control steps taken with the robot within corner_radius of the corner
    (the selection of barn_eval.scenarios.region_change_rate)."""
    pose = result.trajectory.pose
    n = len(result.change_rate)
    near = np.hypot(pose[1 : n + 1, 0] - CORNER[0], pose[1 : n + 1, 1] - CORNER[1]) <= cfg.corner_radius
    return result.change_rate[near]


def _corner_speeds(result, cfg: CornerConfig) -> np.ndarray:
    pose, vel = result.trajectory.pose, result.trajectory.vel
    near = np.hypot(pose[:, 0] - CORNER[0], pose[:, 1] - CORNER[1]) <= cfg.corner_radius
    return vel[near, 0] if near.any() else np.array([float("nan")])


def run_corner(planner_name: str, speed: float, cfg: CornerConfig = CornerConfig(),
               overrides: dict | None = None) -> dict:
    """The static Env2 run, then the suite's Env2 instances with SRob1; -> a summary dict with traces."""
    from barn_eval import registry

    suite = CornerSet()
    planner = registry.make(planner_name, overrides)
    static = run_episode(corner_world(), planner, max_speed=speed, seed=cfg.seed)
    rates = corner_rates(static, cfg)
    pooled = [rates]
    for st in cfg.rate_starts:
        extra = run_episode(corner_world(st), planner, max_speed=speed, seed=cfg.seed)
        pooled.append(corner_rates(extra, cfg))
    pooled = np.concatenate(pooled)
    runs = []
    for i, (name, lane, f) in enumerate(CORNER_INSTANCES):
        if lane is None or not name.startswith("env2/"):
            continue
        inst = suite.instance(i, speed, cfg.seed)
        res = run_episode(inst.world, planner, max_speed=speed, seed=cfg.seed,
                          options=EpisodeOptions(moving=inst.moving))
        cr = corner_rates(res, cfg)
        runs.append({"instance": name, "lane_y": lane, "factor": f, "t_meet_s": inst.notes["t_meet_s"],
                     "status": res.status.value, "contact": res.info.get("contact", "none"), "time_s": res.time_s,
                     "min_clearance_m": res.min_clearance_m,
                     "min_moving_distance_m": res.info.get("min_moving_distance_m", float("nan")),
                     "corner_mean_change_rate": float(np.mean(cr)) if len(cr) else float("nan")})
    n_col = sum(r["status"] == "collision" and r["contact"] == "moving" for r in runs)
    return {
        "planner": planner_name, "speed": speed,
        "static_status": static.status.value, "static_time_s": static.time_s,
        "corner_mean_change_rate": float(np.mean(rates)) if len(rates) else float("nan"),
        "corner_mean_abs_dev": float(np.mean(np.abs(rates - 1.0))) if len(rates) else float("nan"),
        "corner_max_change_rate": float(np.max(rates)) if len(rates) else float("nan"),
        "episode_mean_change_rate": static.mean_change_rate,
        "pooled_corner_mean_change_rate": float(np.mean(pooled)),
        "pooled_corner_mean_abs_dev": float(np.mean(np.abs(pooled - 1.0))),
        "pooled_n_steps": int(len(pooled)), "pooled_runs": 1 + len(cfg.rate_starts),
        "corner_mean_speed": float(np.mean(_corner_speeds(static, cfg))),
        "collision_rate": n_col / len(runs), "runs": runs,
        "trace_t": static.trajectory.t[1 : len(static.change_rate) + 1].tolist(),
        "trace_change_rate": static.change_rate.tolist(),
        "trace_pose": static.trajectory.pose.tolist(),
        "trace_v": static.trajectory.vel[:, 0].tolist(),
    }


def plot_traces(summaries: list[dict], png: Path) -> None:
    from barn_eval.results.figures.render import draw_world
    from barn_eval.results.figures.style import _plt

    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    draw_world(ax[0], corner_world(), title="static corner: paths")
    for sm in summaries:
        pose = np.array(sm["trace_pose"])
        lab = f"{sm['planner']} ({sm['speed']:g} m/s)"
        ax[0].plot(pose[:, 0], pose[:, 1], label=lab)
        ax[1].plot(sm["trace_t"], sm["trace_change_rate"], label=lab)
    ax[0].legend(fontsize=7)
    ax[1].axhline(1.0, color="grey", lw=0.6)
    ax[1].set_xlabel("time (s)")
    ax[1].set_ylabel("environment change rate v_c")
    ax[1].set_title("change rate through the same corner")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=80)
    plt.close(fig)


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(description="The DRL-NSUO paper's corner experiment (Env2), over the corner "
                                "suite's fixed SRob1 sweep.")
    p.add_argument("--planners", nargs="+", default=["drl_nsuo", "ipaprec"])
    p.add_argument("--speed", type=float, nargs="+", default=[0.5, 1.0])
    p.add_argument("--out", default=None, help="folder for corner.json, corner_runs.csv, corner.png")
    p.add_argument("--weights-dir", default=None,
                   help="take drl_nsuo/ipaprec weights <name>.pt from this folder")
    a = p.parse_args(argv)
    cfg = CornerConfig()
    out = []
    for speed in a.speed:
        for name in a.planners:
            ov = ({"weights": str(Path(a.weights_dir) / f"{name}.pt")}
                  if a.weights_dir and name in ("drl_nsuo", "ipaprec") else None)
            sm = run_corner(name, speed, cfg, ov)
            out.append(sm)
            print(f"{name:10s} {speed:.1f} m/s  static {sm['static_status']:9s} "
                  f"corner mean v_c {sm['corner_mean_change_rate']:.3f}  |v_c-1| "
                  f"{sm['corner_mean_abs_dev']:.3f}  corner v {sm['corner_mean_speed']:.2f}  | "
                  f"{sm['pooled_runs']} starts: mean v_c {sm['pooled_corner_mean_change_rate']:.3f}"
                  f"  | SRob1 collision rate {sm['collision_rate']:.2f} "
                  f"({''.join(r['status'][0] for r in sm['runs'])})", flush=True)
    if a.out:
        d = Path(a.out)
        d.mkdir(parents=True, exist_ok=True)
        (d / "corner.json").write_text(json.dumps({"config": asdict(cfg), "results": out}) + "\n")
        with open(d / "corner_runs.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["planner", "speed", "instance", "status", "contact", "time_s", "min_moving_distance_m"])
            for sm in out:
                for r in sm["runs"]:
                    w.writerow([sm["planner"], sm["speed"], r["instance"], r["status"], r["contact"],
                                f"{r['time_s']:.2f}", f"{r['min_moving_distance_m']:.3f}"])
        plot_traces(out, d / "corner.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
