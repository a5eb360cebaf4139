"""Angular sectors of a LiDAR scan, shared by the learned planners (DRL-NSUO / IPAPRec, E2E, DRL-VO).

The learned planners read a scan as ``n_sectors`` equal angular sectors of the field of view they
were trained with (the ``paper`` LiDAR: 1080 beams over 270 deg). A LiDAR with another beam count
over the same field of view (the Gazebo Jackal's UST-10: 720 beams) gives the same sectors.

Rule (by the angle of each beam's centre, exact integer arithmetic): beam i of n spread over the
field of view ``fov`` has angle ``-fov/2 + i fov / (n - 1)`` (LidarSpec, ROS angle_min..angle_max
inclusive); sector k of N covers ``[-fov/2 + k fov / N, -fov/2 + (k + 1) fov / N)``, the last sector
also holding the beam at ``+fov/2``. So beam i is in sector ``min(N - 1, floor(i N / (n - 1)))`` and
sector k starts at beam ``ceil(k (n - 1) / N)``; a beam exactly on a boundary belongs to the sector
on its left (larger angle, CCW). The sectors are contiguous runs of beams; with n >= N none is
empty. When N divides n this is exactly the consecutive windows of n / N beams (720 / 30 = 24,
1080 / 30 = 36), so the trained 1080-beam case is unchanged bit for bit.

The trained LiDAR is the preset the weights file's training config names (:func:`trained_lidar`;
the ``paper`` preset when it names none). A LiDAR whose field of view differs from the trained one
(by more than FOV_TOL), or with fewer beams than sectors, is refused (:func:`check_lidar`, a
PlannerError naming both sensors). Both live in barn_eval.agents.learned (the learned-planner base runs
the check at every reset) and are re-exported here. The sensor's mounting offset and range limits are not adapted.
"""

from __future__ import annotations

import numpy as np

from barn_eval.agents.learned import FOV_TOL, check_lidar, describe, trained_lidar

__all__ = ["FOV_TOL", "check_lidar", "describe", "sector_edges", "sector_min", "trained_lidar"]


def sector_edges(n_beams: int, n_sectors: int) -> np.ndarray:
    """(n_sectors + 1,) int64: sector k holds beams ``edges[k]:edges[k + 1]`` (edges[-1] = n_beams)."""
    n, m = int(n_beams), int(n_sectors)
    if m < 1 or n < m or n < 2:
        raise ValueError(f"{n} beams cannot be split into {m} angular sectors (needs at least {m} beams)")
    k = np.arange(m, dtype=np.int64)
    starts = (k * (n - 1) + m - 1) // m  # ceil(k (n - 1) / m)
    return np.append(starts, np.int64(n))


def sector_min(ranges: np.ndarray, n_sectors: int) -> np.ndarray:
    """(n,) ranges -> (n_sectors,) minimum of each angular sector (see the module rule).

    A beam count that is a multiple of n_sectors takes the reshape path (equal windows)."""
    r = np.asarray(ranges, dtype=np.float64)
    if r.ndim != 1:
        raise ValueError(f"scan must be 1-D, got shape {r.shape}")
    n = len(r)
    if n_sectors >= 1 and n >= n_sectors and n % n_sectors == 0:
        return r.reshape(n_sectors, n // n_sectors).min(axis=-1)
    return np.minimum.reduceat(r, sector_edges(n, n_sectors)[:-1])
