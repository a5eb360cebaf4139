"""`barn-eval bench sim` on a tiny sample: the record's shape, and the dense caster agreeing with the kernel."""

import json

import numpy as np
import pytest

from barn_eval.cli import main
from barn_eval.perf.sim import bench_sim, dense_scan
from barn_eval.sim.lidar import Lidar
from barn_eval.sim.specs import LidarSpec


def test_dense_comparator_agrees_with_the_kernel():
    rng = np.random.default_rng(8)
    spec = LidarSpec(fov=2 * np.pi, n_beams=720, range_max=6.0, offset_x=-0.065)
    lidar = Lidar(spec)
    for _ in range(20):
        cyl = np.column_stack([rng.uniform(-5, 5, 40), rng.uniform(-5, 5, 40), rng.uniform(0.05, 0.4, 40)])
        box = np.column_stack([rng.uniform(-5, 5, 5), rng.uniform(-5, 5, 5), rng.uniform(0.1, 2, 5),
                               rng.uniform(0.1, 1, 5), rng.uniform(-3, 3, 5)])
        pose = rng.uniform(-4, 4), rng.uniform(-4, 4), rng.uniform(-3, 3)
        assert np.max(np.abs(dense_scan(spec, *pose, cyl, box) - lidar.exact(*pose, cyl, box))) <= 1e-9


def test_bench_sim_record(capsys):
    try:
        out = bench_sim("barn300", n_worlds=1, poses_per_world=3, repeats=2)
    except Exception as e:  # noqa: BLE001
        if type(e).__name__ == "WorldError":
            pytest.skip(f"no barn300 set: {e}")
        raise
    m = out["median_us"]
    assert set(m) == {"step", "kinematics", "collision", "scan", "dense_numpy_scan", "dense_numpy_step"}
    assert all(v > 0 for v in m.values())
    assert out["dense_max_abs_diff_m"] <= 1e-9
    assert out["samples_per_part"] == 6 and out["lidar_beams"] == 1080
    assert main(["bench", "sim", "--json", "--n-worlds", "1", "--poses", "2", "--repeats", "1"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["world_ids"] == [0] and rec["samples_per_part"] == 2
