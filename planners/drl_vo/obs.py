"""The DRL-VO-style observation, numpy only (the 2D substitute of Xie and Dames' inputs).

Per control step (5 Hz here; 20 Hz in DRL-VO):

- lidar: the last ``n_scans`` (4, i.e. 0.8 s; DRL-VO: 10 scans, 0.5 s) scans,
  each cut into ``n_sectors`` (40; DRL-VO: 80) equal angular sectors (the
  trained 1080 beams: windows of 27; another beam count over the same 270 deg
  by the angle rule of planners._sectors, 720 beams: 18), per sector the
  minimum and the mean range, clipped at ``range_clip`` (10 m, as its BARN
  deployment) and divided by it; oldest scan first, at the start of an episode
  the first scan fills the history. Layout (n_scans, 2, n_sectors).
- velocity maps: two ``map_cells`` x ``map_cells`` grids (vx, vy in the robot
  frame, divided by ``vel_scale``) of the tracked moving obstacles over a square
  of ``map_cells * map_cell`` m (10 m, 0.5 m cells; DRL-VO: 20 m, 0.25 m cells,
  80 x 80) ahead of the robot, centred on its heading line: every cell whose
  centre is within an obstacle's radius (or the obstacle's own cell) gets its
  velocity. Zeros when no moving obstacle is tracked (every BARN world).
- sub-goal: the point ``lookahead`` (2 m) ahead along the global path by pure
  pursuit (the first path point at least that far from the robot after the path
  point nearest to it; the path end if none), robot frame, divided by lookahead.
- velocity: measured (v / vmax, w / w_max).

The flat vector is [lidar | sub-goal | velocity | maps]; :class:`DRLVOObsSpec`
gives the sizes so the network can split it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from barn_eval.agents.api import to_robot_frame
from planners._sectors import sector_edges


@dataclass(frozen=True)
class DRLVOObsSpec:
    n_scans: int = 4  # scans in the history
    n_sectors: int = 40  # sectors per scan (min and mean each)
    range_clip: float = 10.0  # m, ranges clipped here, then divided by it
    map_cells: int = 20  # cells per side of each velocity map
    map_cell: float = 0.5  # m, cell size of the velocity maps
    vel_scale: float = 2.0  # m/s, velocities in the maps are divided by this
    lookahead: float = 2.0  # m, pure-pursuit distance of the sub-goal
    w_max: float = 2.0  # rad/s, |w| for a1 = 1 (DRL-VO's range)

    def __post_init__(self):
        for f in ("n_scans", "n_sectors", "map_cells"):
            if getattr(self, f) < 1:
                raise ValueError(f"DRLVOObsSpec.{f} must be >= 1, got {getattr(self, f)}")
        for f in ("range_clip", "map_cell", "vel_scale", "lookahead", "w_max"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"DRLVOObsSpec.{f} must be positive, got {v!r}")

    @property
    def lidar_dim(self) -> int:
        return self.n_scans * 2 * self.n_sectors

    @property
    def map_dim(self) -> int:
        return 2 * self.map_cells * self.map_cells

    @property
    def dim(self) -> int:
        return self.lidar_dim + 4 + self.map_dim

    def to_dict(self) -> dict:
        return asdict(self)


def sector_features(spec: DRLVOObsSpec, ranges: np.ndarray) -> np.ndarray:
    """(2, n_sectors): per sector min and mean of the clipped ranges, divided by range_clip."""
    r = np.asarray(ranges, dtype=np.float64)
    n = spec.n_sectors
    if r.ndim != 1 or len(r) < n:
        raise ValueError(f"scan must be 1-D with at least {n} beams, got shape {r.shape}")
    r = np.clip(np.nan_to_num(r, nan=0.0, posinf=spec.range_clip), 0.0, spec.range_clip)
    edges = sector_edges(len(r), n)  # by angle; equal windows when n divides the beam count
    mins = np.minimum.reduceat(r, edges[:-1])
    means = np.add.reduceat(r, edges[:-1]) / np.diff(edges)
    return np.stack([mins, means]) / spec.range_clip


def velocity_maps(spec: DRLVOObsSpec, tracks, pose: np.ndarray) -> np.ndarray:
    """(2, H, W) robot-frame (vx, vy) / vel_scale of the tracks; row i = distance ahead
    (i + 0.5) cell, column j = lateral offset (j + 0.5) cell - half the width (left positive)."""
    n, cell = spec.map_cells, spec.map_cell
    out = np.zeros((2, n, n), dtype=np.float64)
    if not tracks:
        return out
    x, y, yaw = float(pose[0]), float(pose[1]), float(pose[2])
    c, s = math.cos(yaw), math.sin(yaw)
    centres = (np.arange(n) + 0.5) * cell
    ahead, lateral = centres, centres - n * cell / 2
    for t in tracks:
        dx, dy = float(t.position[0]) - x, float(t.position[1]) - y
        px, py = c * dx + s * dy, -s * dx + c * dy
        vx, vy = float(t.velocity[0]), float(t.velocity[1])
        rvx, rvy = c * vx + s * vy, -s * vx + c * vy
        near = (ahead[:, None] - px) ** 2 + (lateral[None, :] - py) ** 2 <= float(t.radius) ** 2
        i, j = int(math.floor(px / cell)), int(math.floor((py + n * cell / 2) / cell))
        if 0 <= i < n and 0 <= j < n:
            near[i, j] = True
        out[0][near] = rvx / spec.vel_scale
        out[1][near] = rvy / spec.vel_scale
    return out


def pure_pursuit(path: np.ndarray, pose: np.ndarray, lookahead: float) -> np.ndarray:
    """The sub-goal in the robot frame: first path point at least ``lookahead`` from the robot
    after the path point nearest to it (the path end if none)."""
    p = np.asarray(path, dtype=np.float64)
    x, y, yaw = float(pose[0]), float(pose[1]), float(pose[2])
    d = np.hypot(p[:, 0] - x, p[:, 1] - y)
    k = int(np.argmin(d))
    far = np.nonzero(d[k:] >= lookahead)[0]
    return to_robot_frame(p[k + int(far[0])] if len(far) else p[-1], (x, y, yaw))


class ScanHistory:
    """The last ``n_scans`` sector features, oldest first."""

    def __init__(self, spec: DRLVOObsSpec):
        self.spec = spec
        self.buf = np.zeros((spec.n_scans, 2, spec.n_sectors))
        self.started = False

    def push(self, feats: np.ndarray) -> np.ndarray:
        if not self.started:
            self.buf[:] = feats
            self.started = True
        else:
            self.buf[:-1] = self.buf[1:]
            self.buf[-1] = feats
        return self.buf.reshape(-1).copy()


def assemble(spec: DRLVOObsSpec, lidar_flat: np.ndarray, subgoal_robot: np.ndarray,
             velocity: np.ndarray, vmax: float, maps: np.ndarray) -> np.ndarray:
    """The flat float32 observation [lidar | sub-goal / lookahead | v / vmax, w / w_max | maps]."""
    sg = np.asarray(subgoal_robot, dtype=np.float64) / spec.lookahead
    vel = np.array([float(velocity[0]) / vmax, float(velocity[1]) / spec.w_max])
    return np.concatenate([lidar_flat, np.clip(sg, -2.0, 2.0), np.clip(vel, -2.0, 2.0),
                           maps.reshape(-1)]).astype(np.float32)


def best_free_heading(goal_angle: float, tracks_rel: list[tuple[np.ndarray, np.ndarray, float]],
                      v_pref: float, n_headings: int = 60, horizon: float = 7.0,
                      radius: float = 0.9) -> float:
    """The velocity-obstacle free heading (robot frame, rad) closest to ``goal_angle``.

    tracks_rel: (position, velocity, obstacle radius) of each moving obstacle in the robot frame.
    A heading h is free when, for every obstacle within ``horizon`` m, the relative velocity
    v_pref (cos h, sin h) - v_obs lies outside its collision cone (half-angle asin(R / |p|),
    R = radius + the obstacle's radius). With no obstacle in range the goal direction itself is
    free. Returns nan when no sampled heading is free."""
    cones = []
    for p, v, r in tracks_rel:
        dist = float(np.hypot(p[0], p[1]))
        if dist > horizon:
            continue
        if dist <= radius + r:
            cones.append((p, v, math.pi))
        else:
            cones.append((p, v, math.asin(min(1.0, (radius + r) / dist))))
    if not cones:
        return float(goal_angle)

    def free(h: float) -> bool:
        ux, uy = v_pref * math.cos(h), v_pref * math.sin(h)
        for p, v, half in cones:
            rx, ry = ux - v[0], uy - v[1]
            ang = abs(math.remainder(math.atan2(ry, rx) - math.atan2(p[1], p[0]), 2 * math.pi))
            if ang < half:
                return False
        return True

    if free(goal_angle):
        return float(goal_angle)
    hs = -math.pi + 2 * math.pi * np.arange(n_headings) / n_headings
    ok = [h for h in hs if free(float(h))]
    if not ok:
        return float("nan")
    return float(min(ok, key=lambda h: abs(math.remainder(h - goal_angle, 2 * math.pi))))


def tracks_in_robot_frame(tracks, pose: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
    x, y, yaw = float(pose[0]), float(pose[1]), float(pose[2])
    c, s = math.cos(yaw), math.sin(yaw)
    out = []
    for t in tracks or ():
        dx, dy = float(t.position[0]) - x, float(t.position[1]) - y
        vx, vy = float(t.velocity[0]), float(t.velocity[1])
        out.append((np.array([c * dx + s * dy, -s * dx + c * dy]),
                    np.array([c * vx + s * vy, -s * vx + c * vy]), float(t.radius)))
    return out


def action_to_command(a: np.ndarray, vmax: float, w_max: float) -> tuple[float, float]:
    """[-1, 1]^2 -> v in [0, vmax], w in [-w_max, w_max]."""
    a0 = float(np.clip(a[0], -1.0, 1.0))
    a1 = float(np.clip(a[1], -1.0, 1.0))
    return vmax * (a0 + 1.0) / 2.0, w_max * a1
