"""Real BARN worlds out: Gazebo SDF in the BARN layout (``world_N.world`` + ``path_N.npy``) and meshes.

The SDF prints coordinates like the real files, so a re-import with barn_eval.worlds.barn_io is exact.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from barn_eval import protocol as P
from barn_eval.worlds.world import World, WorldError, _atomic_write_bytes, atomic_write_text

# ----------------------------------------------------------------------------
# Export
# ----------------------------------------------------------------------------
_SDF_HEAD = """<?xml version="1.0" ?>
<sdf version='1.6'>
  <world name='default'>
    <!-- {comment} -->
    <light name='sun' type='directional'>
      <cast_shadows>1</cast_shadows>
      <pose frame=''>0 0 10 0 -0 0</pose>
      <diffuse>0.8 0.8 0.8 1</diffuse>
      <specular>0.1 0.1 0.1 1</specular>
      <direction>-0.5 0.5 -1</direction>
    </light>
    <model name='ground_plane'>
      <static>1</static>
      <link name='link'>
        <collision name='collision'>
          <geometry><plane><normal>0 0 1</normal><size>100 100</size></plane></geometry>
        </collision>
        <visual name='visual'>
          <cast_shadows>0</cast_shadows>
          <geometry><plane><normal>0 0 1</normal><size>100 100</size></plane></geometry>
        </visual>
      </link>
    </model>
    <gravity>0 0 -9.8</gravity>
    <physics name='default_physics' default='0' type='ode'>
      <max_step_size>0.001</max_step_size>
      <real_time_factor>1</real_time_factor>
      <real_time_update_rate>1000</real_time_update_rate>
    </physics>
"""

_SDF_CYL = """    <model name='unit_cylinder_{k}'>
      <static>1</static>
      <pose frame=''>{x:f} {y:f} 0.000000 0.000000 0.000000 0.000000</pose>
      <link name='link'>
        <collision name='collision'>
          <geometry><cylinder><radius>{r:f}</radius><length>{h:g}</length></cylinder></geometry>
        </collision>
        <visual name='visual'>
          <geometry><cylinder><radius>{r:f}</radius><length>{h:g}</length></cylinder></geometry>
          <material><ambient>{rgb} 1</ambient><diffuse>{rgb} 1</diffuse></material>
        </visual>
      </link>
    </model>
"""

_SDF_BOX = """    <model name='unit_box_{k}'>
      <static>1</static>
      <pose frame=''>{x:f} {y:f} {z:f} 0.000000 0.000000 {yaw:f}</pose>
      <link name='link'>
        <collision name='collision'>
          <geometry><box><size>{lx:f} {ly:f} {h:g}</size></box></geometry>
        </collision>
        <visual name='visual'>
          <geometry><box><size>{lx:f} {ly:f} {h:g}</size></box></geometry>
        </visual>
      </link>
    </model>
"""

_WALL_RGB = "0.152 0.379 0.720"
_OBS_RGB = "0.648 0.192 0.192"


def world_sdf(world: World) -> str:
    """The Gazebo SDF text of ``world`` in the BARN layout."""
    parts = [_SDF_HEAD.format(comment=f"barn-eval export of {world.name}".replace("--", "-"))]
    h = P.CYLINDER_HEIGHT
    for k, (x, y, r) in enumerate(world.cylinders):
        rgb = _WALL_RGB if y < P.FIELD_Y0 - P.CELL_SIZE / 2 else _OBS_RGB
        parts.append(_SDF_CYL.format(k=k, x=x + 0.0, y=y + 0.0, r=r, h=h, rgb=rgb))
    for k, (x, y, lx, ly, yaw) in enumerate(world.boxes):
        parts.append(_SDF_BOX.format(k=k, x=x, y=y, z=h / 2, yaw=yaw, lx=lx, ly=ly, h=h))
    parts.append("  </world>\n</sdf>\n")
    return "".join(parts)


def export_world(
    world: World, out_dir: str | os.PathLike, n: int, overwrite: bool = False
) -> list[Path]:
    """Write ``out_dir/world_N.world`` and (if the world has grid cells) ``out_dir/path_files/path_N.npy``."""
    out_dir = Path(out_dir)
    wfile = out_dir / f"world_{n}.world"
    pfile = out_dir / "path_files" / f"path_{n}.npy"
    targets = [wfile] + ([pfile] if len(world.path_cells) else [])
    for t in targets:
        if t.exists() and not overwrite:
            raise WorldError(f"{t}: file exists; use --force to overwrite or choose another --out")
    atomic_write_text(wfile, world_sdf(world))
    if len(world.path_cells):
        buf = io.BytesIO()
        np.save(buf, np.asarray(world.path_cells, dtype=np.int64), allow_pickle=False)
        _atomic_write_bytes(pfile, buf.getvalue())
    return targets


def obstacle_mesh(world: World, sections: int = 24):
    """One trimesh.Trimesh of all obstacles (cylinders and boxes, height CYLINDER_HEIGHT, on z = 0)."""
    import trimesh

    h = P.CYLINDER_HEIGHT
    meshes = []
    for x, y, r in world.cylinders:
        m = trimesh.creation.cylinder(radius=r, height=h, sections=sections)
        m.apply_translation([x, y, h / 2])
        meshes.append(m)
    for x, y, lx, ly, yaw in world.boxes:
        tf = trimesh.transformations.rotation_matrix(yaw, [0, 0, 1])
        tf[:3, 3] = [x, y, h / 2]
        meshes.append(trimesh.creation.box(extents=[lx, ly, h], transform=tf))
    if not meshes:
        raise WorldError(f"{world.name}: no obstacles to export as a mesh")
    return trimesh.util.concatenate(meshes)


def export_mesh(world: World, path: str | os.PathLike, overwrite: bool = False) -> Path:
    """Write the obstacle mesh to ``path`` (.stl or .glb)."""
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in ("stl", "glb"):
        raise WorldError(f"{path}: mesh format {fmt!r} not supported; use .stl or .glb")
    if path.exists() and not overwrite:
        raise WorldError(f"{path}: file exists; use --force to overwrite or choose another --out")
    data = obstacle_mesh(world).export(file_type=fmt)
    _atomic_write_bytes(path, data if isinstance(data, bytes) else data.encode())
    return path
