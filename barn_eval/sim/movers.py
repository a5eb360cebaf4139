"""The moving obstacles of one simulator, stepped together: their states as arrays.

Each obstacle keeps its own motion model (:class:`barn_eval.sim.moving.MovingPath` for the scripted
ones, :class:`barn_eval.sim.keyframes.KeyframePath` for Gazebo's keyframed ones) and its fcl object,
which moves (in place) only when a contact test needs it. Every physics step :meth:`MoverSet.update`
writes every state (x, y, yaw, vx, vy) into one array, the keyframed ones in one compiled call
(:func:`keyframe_states`: KeyframePath's arithmetic, operation for operation, so the same floats), and
the circle and rectangle rows the LiDAR and the clearance kernels read, in the simulator's obstacle
order (static first, then the movers, circles and rectangles apart, in their given order).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from barn_eval.sim.collision import moving_object, set_object_pose
from barn_eval.sim.keyframes import KeyframedObstacle, KeyframePath
from barn_eval.sim.moving import MovingObstacle, MovingPath


class _MovingState:
    """One mover's model, its fcl object and (scripted movers; every mover at reset) its state as Python
    floats: MoverSet.xyv holds every mover's current state."""

    __slots__ = ("ob", "path", "obj", "trigger_t", "x", "y", "yaw", "vx", "vy")

    def __init__(self, ob: MovingObstacle | KeyframedObstacle):
        self.ob = ob
        self.path = KeyframePath(ob) if isinstance(ob, KeyframedObstacle) else MovingPath(ob)
        self.obj = moving_object(ob.shape, ob.size)
        self.reset()

    def reset(self):
        self.trigger_t = None if self.ob.trigger_region is not None else 0.0
        self.update(0.0)

    def update(self, t: float):
        if self.trigger_t is None:
            tau = -1.0
        else:
            tau = t - self.trigger_t - self.ob.start_time
        self.x, self.y, self.yaw, self.vx, self.vy = self.path.state(tau)


@njit(cache=True)
def keyframe_states(t, rows, offset, loop, nkf, times, seg, first, last, out):
    """out[rows[j]] = (x, y, 0, vx, vy) of keyframed mover j at episode sim time ``t``: KeyframePath.state's
    arithmetic in the same order (anim_time's fmod, bisect_right over the keyframe times, the Hermite
    basis and its derivative), for all movers in one call. ``times`` (k, n), ``seg`` (k, n - 1, 9) the
    segments as KeyframePath._seg holds them, ``first`` / ``last`` (k, 2); ``nkf`` the keyframes of each."""
    for j in range(offset.shape[0]):
        r = rows[j]
        out[r, 2] = 0.0  # the animation has no rotation
        a = np.fmod(t + offset[j], loop[j])  # C fmod (exact: any correct one gives the same bits)
        if a < 0:
            a = a + loop[j]
        n = nkf[j]
        lo = 0
        hi = n
        while lo < hi:  # bisect_right
            mid = (lo + hi) // 2
            if a < times[j, mid]:
                hi = mid
            else:
                lo = mid + 1
        i = lo - 1
        if i < 0:
            out[r, 0], out[r, 1], out[r, 3], out[r, 4] = first[j, 0], first[j, 1], 0.0, 0.0
            continue
        if i >= n - 1:
            out[r, 0], out[r, 1], out[r, 3], out[r, 4] = last[j, 0], last[j, 1], 0.0, 0.0
            continue
        dt = seg[j, i, 0]
        p0x, p0y, p1x, p1y = seg[j, i, 1], seg[j, i, 2], seg[j, i, 3], seg[j, i, 4]
        m0x, m0y, m1x, m1y = seg[j, i, 5], seg[j, i, 6], seg[j, i, 7], seg[j, i, 8]
        u = (a - times[j, i]) / dt
        u2 = u * u
        u3 = u * u * u
        h00 = 2 * u3 - 3 * u2 + 1
        h01 = -2 * u3 + 3 * u2
        h10 = u3 - 2 * u2 + u
        h11 = u3 - u2
        out[r, 0] = h00 * p0x + h01 * p1x + h10 * m0x + h11 * m1x
        out[r, 1] = h00 * p0y + h01 * p1y + h10 * m0y + h11 * m1y
        d00 = 6 * u2 - 6 * u
        d01 = -6 * u2 + 6 * u
        d10 = 3 * u2 - 4 * u + 1
        d11 = 3 * u2 - 2 * u
        out[r, 3] = (d00 * p0x + d01 * p1x + d10 * m0x + d11 * m1x) / dt
        out[r, 4] = (d00 * p0y + d01 * p1y + d10 * m0y + d11 * m1y) / dt


class MoverSet:
    """Every moving obstacle of one simulator. ``states`` (their _MovingState, in the given order: ``.ob``
    and the fcl objects), ``xyv`` (n, 5) x, y, yaw, vx, vy now, ``cyl`` (circles: x, y, r) and ``box``
    (rectangles: x, y, length, width, yaw): views of the movers' rows of ``all_cyl`` / ``all_box``, which
    hold the static obstacles first."""

    def __init__(self, moving, static_cyl: np.ndarray, static_box: np.ndarray):
        self.states = [_MovingState(m) for m in moving]
        st = self.states
        self._circles = [i for i, s in enumerate(st) if s.ob.shape == "circle"]
        self._rects = [i for i, s in enumerate(st) if s.ob.shape == "rectangle"]
        ns, nb = len(static_cyl), len(static_box)
        self.all_cyl = np.zeros((ns + len(self._circles), 3))
        self.all_cyl[:ns] = static_cyl
        self.all_box = np.zeros((nb + len(self._rects), 5))
        self.all_box[:nb] = static_box
        self.cyl = self.all_cyl[ns:]
        self.box = self.all_box[nb:]
        for r, i in enumerate(self._circles):
            self.cyl[r, 2] = st[i].ob.radius
        for r, i in enumerate(self._rects):
            self.box[r, 2], self.box[r, 3] = st[i].ob.length, st[i].ob.width
        self.xyv = np.zeros((len(st), 5))
        self._kf = np.array([i for i, s in enumerate(st) if isinstance(s.path, KeyframePath)], dtype=np.int64)
        self._scripted = [i for i, s in enumerate(st) if not isinstance(s.path, KeyframePath)]
        paths = [st[i].path for i in self._kf]
        n = max((len(p.times) for p in paths), default=1)
        k = len(paths)
        self._offset = np.array([p.offset for p in paths], dtype=np.float64)
        self._loop = np.array([p.loop for p in paths], dtype=np.float64)
        self._nkf = np.array([len(p.times) for p in paths], dtype=np.int64)
        self._times = np.full((k, n), np.inf)
        self._seg = np.zeros((k, max(n - 1, 1), 9))
        self._first = np.array([p._first for p in paths], dtype=np.float64).reshape(k, 2)
        self._last = np.array([p._last for p in paths], dtype=np.float64).reshape(k, 2)
        for j, p in enumerate(paths):
            self._times[j, :len(p.times)] = p.times
            if p._seg:
                self._seg[j, :len(p._seg)] = np.array(p._seg, dtype=np.float64)
        self._moves = 0  # updates so far; _synced[i]: the update whose pose mover i's fcl object has
        self._synced = np.full(len(st), -1, dtype=np.int64)
        self._refresh()

    def __len__(self) -> int:
        return len(self.states)

    def _refresh(self) -> None:
        """Every mover's state from its Python attributes (after a reset) into the arrays."""
        for i, s in enumerate(self.states):
            self.xyv[i] = (s.x, s.y, s.yaw, s.vx, s.vy)
        self.moved()

    def moved(self) -> None:
        """``xyv`` changed: the LiDAR's and the kernels' rows follow, and every fcl object is due a sync."""
        self._moves += 1
        xyv = self.xyv
        if self._circles:
            self.cyl[:, :2] = xyv[self._circles, :2]
        if self._rects:
            self.box[:, :2] = xyv[self._rects, :2]
            self.box[:, 4] = xyv[self._rects, 2]

    def reset(self) -> None:
        for s in self.states:
            s.reset()
        self._refresh()

    def update(self, t: float, robot_x: float, robot_y: float) -> None:
        """Every mover's state at sim time ``t`` (a scripted one's trigger region tested against the
        robot's centre first, as before its update)."""
        st = self.states
        for i in self._scripted:
            m = st[i]
            if m.trigger_t is None:
                r = m.ob.trigger_region
                if r[0] <= robot_x <= r[2] and r[1] <= robot_y <= r[3]:
                    m.trigger_t = t
            m.update(t)
            self.xyv[i] = (m.x, m.y, m.yaw, m.vx, m.vy)
        if len(self._kf):
            keyframe_states(t, self._kf, self._offset, self._loop, self._nkf, self._times, self._seg, self._first,
                            self._last, self.xyv)
        self.moved()

    def pose(self, i: int) -> tuple[float, float, float]:
        return float(self.xyv[i, 0]), float(self.xyv[i, 1]), float(self.xyv[i, 2])

    def sync(self, i: int) -> None:
        """Mover i's fcl object to its current pose (if it moved since the last sync)."""
        if self._synced[i] != self._moves:
            set_object_pose(self.states[i].obj, *self.pose(i))
            self._synced[i] = self._moves
