"""Simulator timings: render (RGB + depth + mask) and step (move + render), median of repeats.

`vlmnav-app perf sim` prints them; docs/BENCHMARKS.md records them. Timings are measured on
seeded navigable poses of one scene, so two runs on the same machine are comparable.
"""

from __future__ import annotations

import math
import platform
import statistics
import time
from dataclasses import dataclass

import numpy as np

from vlmnav_app.scenes.schema import Scene
from vlmnav_app.types import PolarAction

from .camera import CameraConfig
from .env import NavEnv

RESOLUTIONS = ((320, 240), (512, 288), (640, 360), (640, 480), (960, 540), (1280, 720), (1920, 1080))


@dataclass(frozen=True)
class Timing:
    width: int
    height: int
    render_ms: float
    step_ms: float
    move_ms: float
    render_cpu_ms: float  # process CPU time: less distorted than wall time on a loaded machine
    step_cpu_ms: float


def time_resolution(env: NavEnv, width: int, height: int, repeats: int, seed: int = 0) -> Timing:
    camera = CameraConfig(width=width, height=height, hfov_deg=env.camera.hfov_deg)
    env.camera = camera
    rng = np.random.default_rng(seed)
    poses = [env.occupancy.sample_pose(rng) for _ in range(repeats)]
    env.world.render(poses[0], camera)  # warm-up
    render, step, move, render_cpu, step_cpu = [], [], [], [], []
    for pose in poses:
        t0, c0 = time.perf_counter(), time.process_time()
        env.world.render(pose, camera)
        render.append(time.perf_counter() - t0)
        render_cpu.append(time.process_time() - c0)
        env.reset(start=pose)
        action = PolarAction(theta=float(rng.uniform(-math.pi / 2, math.pi / 2)), r=1.0)
        t0 = time.perf_counter()
        env.body.move(env.pose, action.theta, action.r, allow_slide=True)
        move.append(time.perf_counter() - t0)
        t0, c0 = time.perf_counter(), time.process_time()
        env.step(action)
        step.append(time.perf_counter() - t0)
        step_cpu.append(time.process_time() - c0)
    ms = lambda values: 1000.0 * statistics.median(values)  # noqa: E731
    return Timing(width, height, ms(render), ms(step), ms(move), ms(render_cpu), ms(step_cpu))


def run(scene: Scene, repeats: int, resolutions=RESOLUTIONS, renderer: str = "tiny") -> list[Timing]:
    env = NavEnv(scene, renderer=renderer)
    try:
        return [time_resolution(env, w, h, repeats) for w, h in resolutions]
    finally:
        env.close()


def machine_line() -> str:
    import os

    return f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"
