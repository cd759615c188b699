"""Benchmark: a mesh home's load time (cold, then cached in a fresh process) and render time at
512x288, GL beside TinyRenderer in the same run (docs/BENCHMARKS.md, "Mesh homes").

    .venv/bin/python -m tests.scenes.bench_mesh_home --subdivide 5 --out /tmp/bench_home   # ~235k triangles
    .venv/bin/python -m tests.scenes.bench_mesh_home --subdivide 6 --out /tmp/bench_home   # ~940k

The home is the test fixture (mesh_home_fixtures.py) with every triangle split in four
`--subdivide` times, in the HM3D-Semantics layout; each phase runs in its own interpreter so the
cached run starts with nothing in memory but the disk cache (VLMNAV_CACHE_DIR).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from tests.scenes.mesh_home_fixtures import write_hm3d_home


def write_big_home(folder: Path, subdivide: int) -> Path:
    path = write_hm3d_home(folder, name="big", semantic="vertex")
    for file in (path, path.with_name("big.semantic.glb")):
        scene = trimesh.load(str(file), force="scene", process=False)
        for name, mesh in list(scene.geometry.items()):
            for _ in range(subdivide):
                mesh = _subdivided(mesh)
            scene.geometry[name] = mesh
        file.write_bytes(scene.export(file_type="glb"))
    return path


def _subdivided(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Each triangle into four, every attribute (colours, uvs) carried by the midpoints."""
    visual = mesh.visual
    if getattr(visual, "kind", None) == "vertex":
        colours = np.asarray(visual.vertex_colors, float)
        vertices, faces = trimesh.remesh.subdivide(mesh.vertices, mesh.faces)
        _, _, colours = _with_attribute(mesh, colours)
        out = trimesh.Trimesh(vertices, faces, process=False)
        out.visual = trimesh.visual.ColorVisuals(out, vertex_colors=np.rint(colours).astype(np.uint8))
        return out
    uv = np.asarray(visual.uv, float)
    vertices, faces, uv = _with_attribute(mesh, uv)
    out = trimesh.Trimesh(vertices, faces, process=False)
    out.visual = trimesh.visual.TextureVisuals(uv=uv, material=visual.material)
    return out


def _with_attribute(mesh, attribute):
    stacked = np.hstack([mesh.vertices, attribute])
    vertices, faces = trimesh.remesh.subdivide(stacked, mesh.faces)
    return vertices[:, :3], faces, vertices[:, 3:]


def phase(path: str) -> dict:
    from vlmnav_app.scenes.mesh_home import load_mesh_home
    from vlmnav_app.sim.camera import CameraConfig
    from vlmnav_app.sim.env import NavEnv
    from vlmnav_app.sim.scene_maps import save_all
    from vlmnav_app.sim.world import PybulletWorld
    from vlmnav_app.types import Pose2D

    start = time.perf_counter()
    scene = load_mesh_home(path)
    loaded = time.perf_counter()
    camera = CameraConfig(width=512, height=288)
    env = NavEnv(scene, camera=camera)
    env.reset(seed=0, start=Pose2D(2.0, 2.5, math.pi / 2))
    ready = time.perf_counter()
    save_all()
    poses = [Pose2D(2.0 + 0.3 * k, 2.5, k * 0.7) for k in range(10)]
    times = {}
    for renderer in ("gl", "tiny"):
        world = env.world if env.world.renderer == renderer else PybulletWorld(env.parts, camera=camera, renderer=renderer)
        world.render(poses[0])
        samples = []
        for pose in poses:
            t = time.perf_counter()
            world.render(pose)
            samples.append((time.perf_counter() - t) * 1000)
        times[renderer] = {"renderer": world.renderer, "median_ms": statistics.median(samples)}
    times["bundled_gl"] = _bundled_gl_ms(camera, poses)  # the machine's load, for comparison
    return {"triangles": scene.mesh.triangles, "load_s": loaded - start, "ready_s": ready - start, "render": times}


def _bundled_gl_ms(camera, poses) -> float:
    """A bundled JSON apartment's GL render at the same size, the same run (the yardstick of
    docs/BENCHMARKS.md's other render figures)."""
    from vlmnav_app.scenes.catalog import list_scenes, load_named
    from vlmnav_app.scenes.parts import scene_parts
    from vlmnav_app.sim.world import PybulletWorld

    with PybulletWorld(scene_parts(load_named(list_scenes()[0])), camera=camera, renderer="gl") as world:
        world.render(poses[0])
        samples = []
        for pose in poses:
            t = time.perf_counter()
            world.render(pose)
            samples.append((time.perf_counter() - t) * 1000)
    return statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--subdivide", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path(tempfile.mkdtemp(prefix="bench_home_")))
    parser.add_argument("--phase", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.phase:
        print(json.dumps(phase(args.phase)))
        return
    path = write_big_home(args.out / f"sub{args.subdivide}", args.subdivide)
    env = {**os.environ, "VLMNAV_CACHE_DIR": str(args.out / "cache")}
    for label in ("cold", "cached"):
        run = subprocess.run([sys.executable, "-m", "tests.scenes.bench_mesh_home", "--phase", str(path)],
                             capture_output=True, text=True, env=env, check=True)
        print(label, run.stdout.strip().splitlines()[-1])


if __name__ == "__main__":
    main()
