"""The E2E observation (the BARN challenge's end-to-end TD3 baseline), numpy only.

One frame = the scan min-pooled to ``n_sectors`` values (the challenge uses all
720 beams; here 1080 beams pool to 36 sectors of 7.5 deg so that two CPU cores
can train it; another beam count over the same 270 deg pools into the same
angular sectors, planners._sectors: 720 beams in windows of 20), each clipped
at ``range_clip`` (5 m) and scaled to [-1, 1] (``2 r / 5 - 1``); the goal in the robot frame (x forward, y left), clipped to
``goal_clip`` m of norm and divided by it; the previous action in [-1, 1]^2.
``n_frames`` (4) consecutive frames are stacked, oldest first; at the start of
an episode the first frame fills the stack.

Action a in [-1, 1]^2 (tanh): v = vmax (0.75 a0 + 0.25), i.e. the challenge's
1.5 a0 + 0.5 in [-1, 2] m/s scaled to the run's maximal speed vmax (range
[-vmax / 2, vmax]); w = 3.14 a1 rad/s (clipped to the robot's limit).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from planners._sectors import sector_edges


@dataclass(frozen=True)
class E2EObsSpec:
    n_sectors: int = 36  # min-pooled range sectors per frame
    range_clip: float = 5.0  # m, ranges clipped here before scaling to [-1, 1]
    goal_clip: float = 5.0  # m, the goal vector is clipped to this norm and divided by it
    n_frames: int = 4  # frames stacked
    w_scale: float = 3.14  # rad/s for a1 = 1

    def __post_init__(self):
        if self.n_sectors < 1 or self.n_frames < 1:
            raise ValueError(f"E2EObsSpec: n_sectors and n_frames must be >= 1, got {self}")
        if not (self.range_clip > 0 and self.goal_clip > 0 and self.w_scale > 0):
            raise ValueError(f"E2EObsSpec: range_clip, goal_clip and w_scale must be positive, got {self}")

    @property
    def frame_dim(self) -> int:
        return self.n_sectors + 4

    @property
    def dim(self) -> int:
        return self.n_frames * self.frame_dim

    def to_dict(self) -> dict:
        return asdict(self)


def pool_min(ranges: np.ndarray, n: int) -> np.ndarray:
    """Minimum of each of ``n`` equal angular sectors (first beam first): contiguous beam windows by
    the angle rule of planners._sectors (equal windows when n divides the beam count)."""
    r = np.asarray(ranges, dtype=np.float64)
    if r.ndim != 1 or len(r) < n:
        raise ValueError(f"scan must be 1-D with at least {n} beams, got shape {r.shape}")
    edges = sector_edges(len(r), n)
    return np.minimum.reduceat(r, edges[:-1])


def frame(spec: E2EObsSpec, ranges: np.ndarray, goal_robot: np.ndarray, prev_action: np.ndarray) -> np.ndarray:
    """One observation frame (float32, ``spec.frame_dim``)."""
    r = np.nan_to_num(pool_min(ranges, spec.n_sectors), nan=0.0, posinf=spec.range_clip)
    r = 2.0 * np.clip(r, 0.0, spec.range_clip) / spec.range_clip - 1.0
    g = np.asarray(goal_robot, dtype=np.float64)[:2]
    if not np.all(np.isfinite(g)):
        raise ValueError(f"goal_robot must be finite, got {g}")
    norm = float(np.hypot(g[0], g[1]))
    if norm > spec.goal_clip:
        g = g * (spec.goal_clip / norm)
    g = g / spec.goal_clip
    a = np.clip(np.asarray(prev_action, dtype=np.float64)[:2], -1.0, 1.0)
    return np.concatenate([r, g, a]).astype(np.float32)


class FrameStack:
    """The last ``n_frames`` frames, oldest first."""

    def __init__(self, spec: E2EObsSpec):
        self.spec = spec
        self.buf = np.zeros((spec.n_frames, spec.frame_dim), dtype=np.float32)

    def reset(self, first: np.ndarray) -> np.ndarray:
        self.buf[:] = first
        return self.buf.reshape(-1).copy()

    def push(self, f: np.ndarray) -> np.ndarray:
        self.buf[:-1] = self.buf[1:]
        self.buf[-1] = f
        return self.buf.reshape(-1).copy()


def action_to_command(a: np.ndarray, vmax: float, w_scale: float, w_limit: float) -> tuple[float, float]:
    """tanh action -> (v m/s, w rad/s)."""
    a0 = float(np.clip(a[0], -1.0, 1.0))
    a1 = float(np.clip(a[1], -1.0, 1.0))
    v = vmax * (0.75 * a0 + 0.25)
    w = float(np.clip(w_scale * a1, -w_limit, w_limit))
    return v, w


# ---------------------------------------------------------------------------
# The training env's hooks (barn_eval.training.vec_env.VecTrainEnv)
# ---------------------------------------------------------------------------
class E2ECommand:
    """The action as the training robot's command: :func:`action_to_command`, v clipped to +-vmax."""

    def __init__(self, spec: E2EObsSpec, w_limit: float):
        self.spec, self.w_limit = spec, w_limit

    def __call__(self, rb, action: np.ndarray) -> tuple[float, float]:
        v, w = action_to_command(action, rb.vmax, self.spec.w_scale, self.w_limit)
        return float(np.clip(v, -rb.vmax, rb.vmax)), float(w)


class FrameObserver:
    """A training robot's observation: its :class:`FrameStack` of frames (scan, goal in the believed frame,
    the previous action: zeros at the start of an episode)."""

    def __init__(self, spec: E2EObsSpec):
        self.spec, self.stack = spec, FrameStack(spec)

    def reset(self, rb) -> np.ndarray:
        return self.stack.reset(frame(self.spec, rb.scan, rb.goal_robot(), np.zeros(2)))

    def step(self, rb, action: np.ndarray) -> np.ndarray:
        return self.stack.push(frame(self.spec, rb.scan, rb.goal_robot(), action))
