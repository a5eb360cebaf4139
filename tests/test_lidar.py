"""The fast LiDAR against a slow, obviously correct per-beam reference (pure Python)."""

import math

import numpy as np
import pytest

from barn_eval.sim import MovingObstacle, Simulator
from barn_eval.sim.lidar import Lidar
from barn_eval.sim.specs import LidarSpec, lidar_preset
from barn_eval.worlds.world import World


# ----------------------------------------------------------------------------- reference
def ref_circle(ox, oy, ux, uy, cx, cy, r):
    """Smallest t >= 0 with |o + t u - c| <= r, or None."""
    fx, fy = ox - cx, oy - cy
    c = fx * fx + fy * fy - r * r
    if c <= 0:
        return 0.0
    b = ux * fx + uy * fy
    disc = b * b - c
    if disc < 0:
        return None
    t = -b - math.sqrt(disc)
    return t if t >= 0 else None


def ref_segment(ox, oy, ux, uy, ax, ay, bx, by):
    """t >= 0 where the ray meets segment a-b (Cramer's rule), or None."""
    ex, ey = bx - ax, by - ay
    den = ux * (-ey) - uy * (-ex)
    if den == 0:
        return None
    rx, ry = ax - ox, ay - oy
    t = (rx * (-ey) - ry * (-ex)) / den
    s = (ux * ry - uy * rx) / den
    if t >= 0 and 0 <= s <= 1:
        return t
    return None


def ref_box(ox, oy, ux, uy, cx, cy, ln, wd, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    lx, ly = c * (ox - cx) + s * (oy - cy), -s * (ox - cx) + c * (oy - cy)
    if abs(lx) <= ln / 2 and abs(ly) <= wd / 2:
        return 0.0
    corners = []
    for px, py in ((ln / 2, wd / 2), (-ln / 2, wd / 2), (-ln / 2, -wd / 2), (ln / 2, -wd / 2)):
        corners.append((cx + c * px - s * py, cy + s * px + c * py))
    best = None
    for k in range(4):
        (ax, ay), (bx, by) = corners[k], corners[(k + 1) % 4]
        t = ref_segment(ox, oy, ux, uy, ax, ay, bx, by)
        if t is not None and (best is None or t < best):
            best = t
    return best


def ref_scan(spec, pose, cyls, boxes):
    """(ranges, hit) per beam, by brute force over every obstacle."""
    x, y, yaw = pose
    ox = x + math.cos(yaw) * spec.offset_x - math.sin(yaw) * spec.offset_y
    oy = y + math.sin(yaw) * spec.offset_x + math.cos(yaw) * spec.offset_y
    ranges, hits = [], []
    for a in spec.angles:
        ux, uy = math.cos(yaw + a), math.sin(yaw + a)
        best = None
        for cx, cy, r in cyls:
            t = ref_circle(ox, oy, ux, uy, cx, cy, r)
            if t is not None and (best is None or t < best):
                best = t
        for b in boxes:
            t = ref_box(ox, oy, ux, uy, *b)
            if t is not None and (best is None or t < best):
                best = t
        hit = best is not None and best <= spec.range_max
        hits.append(hit)
        ranges.append(best if hit else spec.range_max)
    return np.array(ranges), np.array(hits)


# ----------------------------------------------------------------------------- tests
def random_scene(rng, n_cyl=60, n_box=8):
    cyl = np.column_stack([rng.uniform(-6, 6, n_cyl), rng.uniform(-6, 6, n_cyl),
                           rng.choice([0.075, 0.075, 0.2, 0.5], n_cyl)])
    boxes = np.column_stack([rng.uniform(-6, 6, n_box), rng.uniform(-6, 6, n_box),
                             rng.uniform(0.05, 2.0, n_box), rng.uniform(0.05, 1.0, n_box),
                             rng.uniform(-math.pi, math.pi, n_box)])
    return cyl, boxes


SPECS = {
    "paper": lidar_preset("paper"),
    "short_360": LidarSpec(fov=2 * math.pi, n_beams=361, range_max=4.0),
    "offset_narrow": LidarSpec(fov=math.radians(90), n_beams=200, range_max=8.0, offset_x=-0.065, offset_y=0.03),
}


@pytest.mark.parametrize("name", sorted(SPECS))
def test_fast_scan_matches_slow_reference(name):
    spec = SPECS[name]
    lidar = Lidar(spec)
    rng = np.random.default_rng(np.random.SeedSequence([20260, len(name)]))
    n_poses = 6 if name == "paper" else 10
    worst = 0.0
    n_hits = 0
    for _ in range(n_poses):
        cyl, boxes = random_scene(rng)
        pose = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi))
        fast = lidar.exact(*pose, cyl, boxes)
        ref, hit = ref_scan(spec, pose, cyl, boxes)
        fast_hit = fast < spec.range_max
        assert np.array_equal(fast_hit, hit), "hit/miss differs on some beam"
        worst = max(worst, float(np.max(np.abs(fast - ref))))
        n_hits += int(hit.sum())
    assert worst <= 1e-9
    assert n_hits > 0.2 * n_poses * spec.n_beams  # the scenes really are hit


def test_simulator_scan_includes_moving_obstacles_and_matches_reference():
    rng = np.random.default_rng(99)
    cyl, boxes = random_scene(rng, 30, 4)
    # keep the start clear
    keep = np.hypot(cyl[:, 0], cyl[:, 1]) > 1.5
    cyl = cyl[keep]
    keepb = np.hypot(boxes[:, 0], boxes[:, 1]) > 3.0
    boxes = boxes[keepb]
    w = World(name="scan", cylinders=cyl, boxes=boxes, start=(0, 0, 0.3), goal=(5, 5))
    mov = (MovingObstacle(waypoints=((1.0, 1.0),), radius=0.3),
           MovingObstacle(waypoints=((-1.0, 0.5), (-1.0, -3.0)), shape="rectangle", length=0.8, width=0.4))
    sim = Simulator(w, moving=mov)
    r = sim.scan()
    states = sim.moving_states()
    cyl2 = np.vstack([cyl, [[1.0, 1.0, 0.3]]])
    box2 = np.vstack([boxes, [[states[1, 0], states[1, 1], 0.8, 0.4, states[1, 2]]]])
    ref, _ = ref_scan(sim.lidar_spec, (0, 0, 0.3), cyl2, box2)
    assert np.max(np.abs(r - ref)) <= 1e-9


def test_known_ranges_and_inside():
    spec = LidarSpec(fov=math.pi, n_beams=3, range_max=10.0)  # beams at -90, 0, +90 deg
    lidar = Lidar(spec)
    cyl = np.array([[3.0, 0.0, 0.5], [0.0, 2.0, 0.25]])
    r = lidar.exact(0.0, 0.0, 0.0, cyl)
    assert r.tolist() == pytest.approx([10.0, 2.5, 1.75], abs=1e-12)
    assert lidar.exact(3.0, 0.1, 0.0, cyl).tolist() == [0.0, 0.0, 0.0]  # sensor inside a cylinder
    box = np.array([[0.0, -4.0, 2.0, 1.0, math.pi / 2]])  # long side along y
    assert lidar.exact(0.0, 0.0, 0.0, boxes=box)[0] == pytest.approx(3.0, abs=1e-12)


def test_noise_and_range_min_clipping_are_seeded():
    spec = lidar_preset("ust10")
    w = World(name="noise", cylinders=[(1.0, 0.0, 0.2)], start=(0, 0, 0), goal=(5, 0))
    a, b, c = Simulator(w, lidar=spec, seed=0), Simulator(w, lidar=spec, seed=0), Simulator(w, lidar=spec, seed=1)
    ra, rb, rc = a.scan(), b.scan(), c.scan()
    assert np.array_equal(ra, rb) and not np.array_equal(ra, rc)
    exact = a.lidar.exact(0.0, 0.0, 0.0, w.cylinders)
    assert 0.0005 < np.std(ra - exact) < 0.002
    assert ra.min() >= spec.range_min and ra.max() <= spec.range_max
    a.reset()
    assert np.array_equal(a.scan(), ra)  # reset restores the noise stream


def test_matches_reference_on_a_real_barn_world():
    from barn_eval.worlds.world import resolve_world_set

    try:
        ws = resolve_world_set("barn_real_sample")
    except Exception as e:  # noqa: BLE001
        pytest.skip(f"no barn_real_sample world set: {e}")
    world = ws.load(ws.ids[0])
    sim = Simulator(world)
    rng = np.random.default_rng(4)
    path = world.path if len(world.path) >= 2 else np.array([world.start[:2], world.goal])
    for k in rng.choice(len(path), 3, replace=False):
        pose = (path[k, 0], path[k, 1], rng.uniform(-math.pi, math.pi))
        fast = sim.lidar.exact(*pose, world.cylinders, world.boxes)
        ref, hit = ref_scan(sim.lidar_spec, pose, world.cylinders, world.boxes)
        assert np.array_equal(fast < sim.lidar_spec.range_max, hit)
        assert np.max(np.abs(fast - ref)) <= 1e-9


def test_fast_bearing_is_within_its_error_bound():
    """_atan2_fast, which only picks candidate beams, is within half the margin the window adds."""
    from barn_eval.sim.lidar import _ATAN_ERR, _atan2_fast

    rng = np.random.default_rng(0)
    ang = np.concatenate([rng.uniform(-math.pi, math.pi, 200_000),
                          np.linspace(-math.pi, math.pi, 20_001)])
    rad = np.concatenate([rng.uniform(1e-3, 40.0, 200_000), np.full(20_001, 3.0)])
    worst = 0.0
    for a, r in zip(ang.tolist(), rad.tolist()):
        y, x = r * math.sin(a), r * math.cos(a)
        err = abs(math.remainder(_atan2_fast(y, x) - math.atan2(y, x), 2 * math.pi))
        worst = max(worst, err)
    for y, x in ((0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0), (1.0, 1.0), (-1.0, -1.0), (0.0, 0.0)):
        worst = max(worst, abs(math.remainder(_atan2_fast(y, x) - math.atan2(y, x), 2 * math.pi)))
    assert worst < 1.5e-5 and 2 * worst <= _ATAN_ERR


@pytest.mark.parametrize("preset", ["paper", "ust10"])
def test_scan_kernel_equals_the_frozen_reference_bit_for_bit(preset):
    """The kernel (fast bearings, wider candidate windows) against the kernel it replaced
    (tests/legacy_lidar.py): the same ranges to the last bit on BARN worlds, near and inside obstacles,
    with boxes, on random poses."""
    from legacy_lidar import scan_kernel_reference

    from barn_eval.sim.lidar import scan_kernel
    from barn_eval.worlds.world import resolve_world_set

    lid = Lidar(lidar_preset(preset))
    rng = np.random.default_rng(3)
    ws = resolve_world_set("barn_real_sample")
    boxes = np.array([[-2.0, 7.0, 1.0, 0.2, 0.5], [-3.5, 5.5, 0.3, 0.6, -1.0]])
    n_near = 0
    for wid in ws.ids:
        cyl = np.ascontiguousarray(ws.load(wid).cylinders, dtype=np.float64)
        for k in range(150):
            if k % 3 == 0:  # a sensor within 0-3 cm of a cylinder's surface (or just inside it)
                c = cyl[rng.integers(len(cyl))]
                a = rng.uniform(-math.pi, math.pi)
                rr = c[2] + rng.uniform(-0.005, 0.03)
                x, y = c[0] + rr * math.cos(a), c[1] + rr * math.sin(a)
                n_near += 1
            else:
                x, y = rng.uniform(-5.0, 0.5), rng.uniform(-1.0, 14.0)
            yaw = rng.uniform(-math.pi, math.pi)
            bx = boxes if k % 2 else boxes[:0]
            rmax = lid.spec.range_max if k % 5 else 2.5
            a = np.full(lid.spec.n_beams, rmax)
            b = a.copy()
            scan_kernel(x, y, yaw, cyl, bx, lid._ca, lid._sa, lid._a0, lid._da, rmax, a)
            scan_kernel_reference(x, y, yaw, cyl, bx, lid._ca, lid._sa, lid._a0, lid._da, rmax, b)
            assert np.array_equal(a, b), (wid, x, y, yaw)
    assert n_near >= 100


def test_noise_drawn_in_blocks_equals_one_draw_a_scan():
    """The simulator's LiDAR noise (NoiseBlocks: 64 scans' normals a draw, added and clipped in one
    kernel; a first draw of one scan, then twice the last, up to 64) equals, scan after scan, Lidar.scan with rng.normal(0, std, n) from the same generator,
    across a block boundary (150 scans), through scan() and observe() alike."""
    from barn_eval.sim.specs import profile_preset

    w = World(name="noisy", cylinders=[(1.0, 0.0, 0.3), (-0.5, 0.8, 0.2), (0.6, -0.4, 0.075)],
              start=(0, 0, 0.3), goal=(5, 0))
    sim = Simulator(w, lidar=lidar_preset("ust10"), seed=11)
    sim.reset()
    ref_rng = np.random.default_rng(np.random.SeedSequence([11, 0x11DA4]))  # the simulator's LiDAR stream
    lid = Lidar(lidar_preset("ust10"))
    for k in range(150):
        pose = sim.pose
        want = lid.scan(pose[0], pose[1], pose[2], w.cylinders, w.boxes, ref_rng)
        got = sim.scan() if k % 2 else sim.observe()[0]
        assert np.array_equal(got, want), k
        sim.command(0.2, 0.3)
        sim.step()
    gz = Simulator(w, seed=11, profile=profile_preset("gazebo"))  # its delayed scans take the same stream
    gz.reset()
    ref_rng = np.random.default_rng(np.random.SeedSequence([11, 0x11DA4]))
    for k in range(70):
        st = gz._scan_state
        want = lid.scan(st[0], st[1], st[2], w.cylinders, w.boxes, ref_rng)
        assert np.array_equal(gz.observe()[0], want), k
        gz.command(0.2, 0.3)
        gz.step()
