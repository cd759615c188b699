"""Simulator timings: render (RGB + depth + mask) and step (move + render), median of repeats,
for several renderers side by side.

`vlmnav-app perf sim` prints them; docs/BENCHMARKS.md records them. Timings are measured on
seeded navigable poses of one scene, so two runs on the same machine are comparable. The
renderers take turns on every pose (not one after the other), so a change of load on a shared
machine hits all of them alike and their ratio stays meaningful.
"""

from __future__ import annotations

import math
import os
import platform
import statistics
import time
from dataclasses import dataclass
from typing import Callable, Iterator, Sequence

import numpy as np

from vlmnav_app.scenes.schema import Scene
from vlmnav_app.sim.camera import CameraConfig
from vlmnav_app.sim.env import NavEnv
from vlmnav_app.types import PolarAction


RESOLUTIONS = ((512, 288), (1920, 1080))
ALL_RESOLUTIONS = ((320, 240), (512, 288), (640, 360), (640, 480), (960, 540), (1280, 720), (1920, 1080))
RENDERERS = ("gl", "tiny")


@dataclass(frozen=True)
class Timing:
    renderer: str  # the one that ran (a "gl" without EGL falls back to "tiny")
    width: int
    height: int
    render_ms: float
    step_ms: float
    move_ms: float
    render_cpu_ms: float  # process CPU time: less distorted than wall time on a loaded machine
    step_cpu_ms: float


class _Samples:
    def __init__(self):
        self.render, self.step, self.move, self.render_cpu, self.step_cpu = [], [], [], [], []

    def timing(self, renderer: str, width: int, height: int) -> Timing:
        ms = lambda values: 1000.0 * statistics.median(values)  # noqa: E731
        return Timing(renderer, width, height, ms(self.render), ms(self.step), ms(self.move),
                      ms(self.render_cpu), ms(self.step_cpu))


def _measure(env: NavEnv, camera: CameraConfig, pose, action: PolarAction, samples: _Samples) -> None:
    t0, c0 = time.perf_counter(), time.process_time()
    env.world.render(pose, camera)
    samples.render.append(time.perf_counter() - t0)
    samples.render_cpu.append(time.process_time() - c0)
    env.reset(start=pose)
    t0 = time.perf_counter()
    env.body.move(pose, action.theta, action.r, allow_slide=True)  # env.pose: reset put the agent at pose
    samples.move.append(time.perf_counter() - t0)
    t0, c0 = time.perf_counter(), time.process_time()
    env.step(action)  # collision-checked move + RGB, depth and mask
    samples.step.append(time.perf_counter() - t0)
    samples.step_cpu.append(time.process_time() - c0)


def time_resolution(envs: dict[str, NavEnv], width: int, height: int, repeats: int, seed: int = 0,
                    on_pose: Callable[[], None] | None = None) -> list[Timing]:
    """`on_pose` is called after each pose (every renderer has rendered it): progress."""
    first = next(iter(envs.values()))
    rng = np.random.default_rng(seed)
    poses = [first.occupancy.sample_pose(rng) for _ in range(repeats)]
    actions = [PolarAction(theta=float(rng.uniform(-math.pi / 2, math.pi / 2)), r=1.0) for _ in poses]
    samples = {name: _Samples() for name in envs}
    for env in envs.values():
        env.camera = CameraConfig(width=width, height=height, hfov_deg=env.camera.hfov_deg)
        env.world.render(poses[0], env.camera)  # warm-up: buffers of this size
    for pose, action in zip(poses, actions):
        for name, env in envs.items():
            _measure(env, env.camera, pose, action, samples[name])
        if on_pose is not None:
            on_pose()
    return [samples[name].timing(env.world.renderer, width, height) for name, env in envs.items()]


def run(
    scene: Scene, repeats: int, resolutions=RESOLUTIONS, renderers: Sequence[str] = RENDERERS
) -> list[Timing]:
    return [t for timings in run_by_resolution(scene, repeats, resolutions, renderers) for t in timings]


def run_by_resolution(
    scene: Scene, repeats: int, resolutions=RESOLUTIONS, renderers: Sequence[str] = RENDERERS,
    on_pose: Callable[[int, int], None] | None = None,
) -> Iterator[list[Timing]]:
    """Each resolution's timings as soon as they are measured (a 1080p run takes minutes):
    `on_pose(index of the resolution, poses done)` after every pose."""
    envs = {name: NavEnv(scene, renderer=name) for name in renderers}
    try:
        for index, (w, h) in enumerate(resolutions):
            done = [0]

            def tick(index=index, done=done) -> None:
                done[0] += 1
                if on_pose is not None:
                    on_pose(index, done[0])

            if on_pose is not None:
                on_pose(index, 0)  # the resolution starts (its warm-up render may take seconds)
            yield time_resolution(envs, w, h, repeats, on_pose=tick)
    finally:
        for env in envs.values():
            env.close()


def machine_line() -> str:
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    return f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, load average {load}"
