"""The paper's corner experiment (Env2): a closed corner and a fast rectangular robot crossing it.

Geometry (metres, world frame): the robot starts at (0, 0) heading +y in a
vertical corridor x in [-1, 1]; at y = 6 it opens into a horizontal corridor
y in [6, 8] running from x = -6 to x = 10; the goal (6, 7) is down the east arm,
so the robot turns right round the closed corner at (1, 6), whose walls hide
the east arm until the robot is in the junction. SRob1, a 0.6 x 0.4 m rectangle
(the paper's cleaning robot), drives west along the corridor's centre line
y = 7 at a constant 1.7 m/s, through the junction, to the west end.

Timing ("guaranteed to encounter SRob0 at the corner"): each planner first runs
the static corner (no SRob1). Its path there fixes SRob1's lane: the height y*
at which the robot's centre passes x = ``lane_x`` in the east arm (its own
lane after the turn); and its timing: SRob1 crosses the junction centre x = 0
at t* + offset, t* the moment the robot's centre first reached y = ``meet_y``
(entering the junction), for each offset in ``offsets``. So SRob1 sweeps the
corner along the robot's own lane just as the robot turns in: a planner that
drove its static path unchanged meets it at the corner; one that slows down or
keeps a wide view has room to let it pass. The collision rate of a planner is
over those runs. The change-rate trace is the static run's per-control-step
v_c (barn_eval.change_rate, recorded by the episode loop); "through the
corner" = the control steps with the robot centre within ``corner_radius`` of
the corner (1, 6).

    python -m planners.drl_nsuo.corner --planners drl_nsuo ipaprec --speed 0.5 --out DIR
"""

from __future__ import annotations

import csv
import json
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from barn_eval.episode import EpisodeOptions, run_episode
from barn_eval.sim import MovingObstacle
from barn_eval.world import World

WALL = 0.1  # m, wall thickness
CORNER = (1.0, 6.0)  # the closed corner the robot turns round


@dataclass(frozen=True)
class CornerConfig:
    srob_speed: float = 1.7  # m/s, SRob1's constant speed (the paper's)
    srob_length: float = 0.6  # m, SRob1 along its travel
    srob_width: float = 0.4  # m
    lane_margin: float = 0.05  # m, SRob1's lane keeps this far from the corridor walls
    srob_x_start_max: float = 9.5  # m, SRob1 waits at most this far east
    srob_x_end: float = -5.5  # m, SRob1's last waypoint
    meet_y: float = 6.0  # m, t* is when the static run's robot centre first reaches this y
    lane_x: float = 1.5  # m, SRob1's lane is the static run's y where the robot passes this x
    meet_x: float = 0.0  # m, SRob1's centre crosses this x (the junction centre) at t* + offset
    offsets: tuple = tuple(np.round(np.arange(-1.0, 1.51, 0.25), 2).tolist())  # s, 11 timings
    corner_radius: float = 1.5  # m, "through the corner": robot centre within this of CORNER
    seed: int = 0  # episode seed
    # extra static runs for the change-rate statistic: start (x, y) in the vertical corridor
    rate_starts: tuple = ((-0.5, 0.0), (0.5, 0.0), (0.0, 2.0), (-0.5, 2.0), (0.5, 2.0))


def _wall(x0, y0, x1, y1):
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    ln = math.hypot(x1 - x0, y1 - y0)
    return (cx, cy, ln + WALL, WALL, math.atan2(y1 - y0, x1 - x0))


def corner_world(start: tuple = (0.0, 0.0)) -> World:
    """The closed T-junction corner (box walls only), the robot at ``start`` heading +y."""
    boxes = [
        _wall(-1.0, -1.0, 1.0, -1.0),  # back
        _wall(-1.0, -1.0, -1.0, 6.0),  # vertical corridor, left
        _wall(1.0, -1.0, 1.0, 6.0),  # vertical corridor, right (the closed corner's wall)
        _wall(-6.0, 6.0, -1.0, 6.0),  # horizontal corridor, bottom-left
        _wall(1.0, 6.0, 10.0, 6.0),  # horizontal corridor, bottom-right (hides the east arm)
        _wall(-6.0, 8.0, 10.0, 8.0),  # top
        _wall(-6.0, 6.0, -6.0, 8.0),  # west end
        _wall(10.0, 6.0, 10.0, 8.0),  # east end
    ]
    return World(name="corner/env2", cylinders=np.zeros((0, 3)), boxes=np.array(boxes),
                 start=(float(start[0]), float(start[1]), math.pi / 2), goal=(6.0, 7.0),
                 params={"kind": "corner", "corner": list(CORNER)})


def srob1(cfg: CornerConfig, arrive_t: float, meet_x: float, lane_y: float) -> MovingObstacle:
    """SRob1 driving west along y = lane_y, its centre at (meet_x, lane_y) at ``arrive_t`` s."""
    half = 0.5 * cfg.srob_width + WALL / 2 + cfg.lane_margin
    lane_y = min(max(lane_y, 6.0 + half), 8.0 - half)
    arrive_t = max(arrive_t, 0.0)
    x0 = min(cfg.srob_x_start_max, meet_x + cfg.srob_speed * arrive_t)
    start_time = arrive_t - (x0 - meet_x) / cfg.srob_speed
    return MovingObstacle(
        waypoints=((x0, lane_y), (cfg.srob_x_end, lane_y)),
        speed=cfg.srob_speed, shape="rectangle", length=cfg.srob_length, width=cfg.srob_width,
        mode="once", start_time=max(0.0, start_time), name="SRob1")


def first_pose(result, axis: int, value: float):
    """(t, pose) of the first recorded pose with pose[axis] >= value (None if never)."""
    tr = result.trajectory
    idx = np.nonzero(tr.pose[:, axis] >= value)[0]
    return (float(tr.t[idx[0]]), tr.pose[idx[0]]) if len(idx) else None


def corner_rates(result, cfg: CornerConfig) -> np.ndarray:
    """v_c of the control steps taken with the robot within corner_radius of the corner."""
    pose = result.trajectory.pose
    n = len(result.change_rate)
    # change_rate[i] is between the scans of control steps i and i + 1 (poses i and i + 1)
    near = np.hypot(pose[1 : n + 1, 0] - CORNER[0], pose[1 : n + 1, 1] - CORNER[1]) <= cfg.corner_radius
    return result.change_rate[near]


def run_corner(planner_name: str, speed: float, cfg: CornerConfig = CornerConfig(),
               overrides: dict | None = None) -> dict:
    """Static calibration run, then one run per offset with SRob1; -> a summary dict with traces."""
    from barn_eval import registry

    world = corner_world()
    planner = registry.make(planner_name, overrides)
    static = run_episode(world, planner, max_speed=speed, seed=cfg.seed)
    entered = first_pose(static, 1, cfg.meet_y)
    turned = first_pose(static, 0, cfg.lane_x)
    t_star = entered[0] if entered else static.time_s  # never entered: time it to the episode's end
    y_star = float(turned[1][1]) if turned else 7.0  # never turned: the corridor's centre line
    rates = corner_rates(static, cfg)
    pooled = [rates]
    for st in cfg.rate_starts:
        extra = run_episode(corner_world(st), planner, max_speed=speed, seed=cfg.seed)
        pooled.append(corner_rates(extra, cfg))
    pooled = np.concatenate(pooled)
    runs = []
    for off in cfg.offsets:
        mob = srob1(cfg, t_star + off, cfg.meet_x, y_star)
        res = run_episode(world, planner, max_speed=speed, seed=cfg.seed,
                          options=EpisodeOptions(moving=(mob,)))
        runs.append({"offset_s": off, "status": res.status.value, "time_s": res.time_s,
                     "min_clearance_m": res.min_clearance_m,
                     "corner_mean_change_rate": float(np.mean(corner_rates(res, cfg)))
                     if len(corner_rates(res, cfg)) else float("nan")})
    n_col = sum(r["status"] == "collision" for r in runs)
    return {
        "planner": planner_name, "speed": speed,
        "static_status": static.status.value, "static_time_s": static.time_s, "t_star_s": t_star, "y_star_m": y_star,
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


def _corner_speeds(result, cfg: CornerConfig) -> np.ndarray:
    pose, vel = result.trajectory.pose, result.trajectory.vel
    near = np.hypot(pose[:, 0] - CORNER[0], pose[:, 1] - CORNER[1]) <= cfg.corner_radius
    return vel[near, 0] if near.any() else np.array([float("nan")])


def plot_traces(summaries: list[dict], png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    world = corner_world()
    for b in world.boxes:
        cx, cy, ln, wd, yaw = b
        c, s = math.cos(yaw), math.sin(yaw)
        pts = np.array([[-ln / 2, -wd / 2], [ln / 2, -wd / 2], [ln / 2, wd / 2], [-ln / 2, wd / 2],
                        [-ln / 2, -wd / 2]])
        ax[0].plot(cx + c * pts[:, 0] - s * pts[:, 1], cy + s * pts[:, 0] + c * pts[:, 1], "k-", lw=1)
    for sm in summaries:
        pose = np.array(sm["trace_pose"])
        lab = f"{sm['planner']} ({sm['speed']:g} m/s)"
        ax[0].plot(pose[:, 0], pose[:, 1], label=lab)
        ax[1].plot(sm["trace_t"], sm["trace_change_rate"], label=lab)
    ax[0].set_aspect("equal")
    ax[0].set_title("static corner: paths")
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

    p = argparse.ArgumentParser(description="The DRL-NSUO paper's corner experiment (Env2).")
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
                  f"{sm['corner_mean_abs_dev']:.3f}  max {sm['corner_max_change_rate']:.2f}  "
                  f"corner v {sm['corner_mean_speed']:.2f}  | {sm['pooled_runs']} starts: mean v_c "
                  f"{sm['pooled_corner_mean_change_rate']:.3f} |v_c-1| {sm['pooled_corner_mean_abs_dev']:.3f}"
                  f"  | collision rate {sm['collision_rate']:.2f} "
                  f"({[r['status'][0] for r in sm['runs']]})", flush=True)
    if a.out:
        d = Path(a.out)
        d.mkdir(parents=True, exist_ok=True)
        (d / "corner.json").write_text(json.dumps({"config": asdict(cfg), "results": out}) + "\n")
        with open(d / "corner_runs.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["planner", "speed", "offset_s", "status", "time_s", "min_clearance_m"])
            for sm in out:
                for r in sm["runs"]:
                    w.writerow([sm["planner"], sm["speed"], r["offset_s"], r["status"],
                                f"{r['time_s']:.2f}", f"{r['min_clearance_m']:.3f}"])
        plot_traces(out, d / "corner.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
