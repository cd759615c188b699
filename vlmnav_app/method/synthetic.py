"""Synthetic observations without a simulator: a tiny pure-numpy ray caster for an infinite (or
bounded) floor at z = 0 and axis-aligned boxes (walls, furniture). Used by the method's tests
and by `bench/method_perf.py`, so both run without pybullet.

Depth is along the optical axis (z in the OpenCV camera frame), `inf` where nothing is hit, as
`vlmnav_app.types.Observation` requires. The instance mask holds 0 for the floor, 1.. for boxes
and -1 for background.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vlmnav_app.method.geometry import camera_to_world
from vlmnav_app.types import CameraIntrinsics, Observation, Pose2D


@dataclass(frozen=True)
class Box:
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    category: str = "wall"


@dataclass
class Scene:
    boxes: list[Box] = field(default_factory=list)
    floor_bounds: tuple[float, float, float, float] | None = None  # x0, y0, x1, y1; None = infinite


def intrinsics(width: int = 640, height: int = 360, hfov_deg: float = 131.0) -> CameraIntrinsics:
    focal = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    return CameraIntrinsics(width, height, focal, focal, width / 2.0, height / 2.0 - 1.0)


def render(
    scene: Scene,
    pose: Pose2D,
    k: CameraIntrinsics | None = None,
    height_m: float = 1.5,
    pitch_deg: float = 25.0,
) -> Observation:
    k = k or intrinsics()
    c2w = camera_to_world(pose, height_m, math.radians(pitch_deg))
    u, v = np.meshgrid(np.arange(k.width, dtype=float), np.arange(k.height, dtype=float))
    rays_cam = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)], axis=-1)
    d = rays_cam @ c2w[:3, :3].T  # world directions with camera z = 1, so t == depth
    o = c2w[:3, 3]
    best = np.full(u.shape, np.inf)
    ids = np.full(u.shape, -1, np.int32)

    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = np.where(d[..., 2] < -1e-9, -o[2] / d[..., 2], np.inf)
        if scene.floor_bounds is not None:
            x = o[0] + t_floor * d[..., 0]
            y = o[1] + t_floor * d[..., 1]
            x0, y0, x1, y1 = scene.floor_bounds
            t_floor = np.where((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1), t_floor, np.inf)
        hit = t_floor < best
        best[hit], ids[hit] = t_floor[hit], 0

        for index, box in enumerate(scene.boxes, start=1):
            lo, hi = np.array(box.lo), np.array(box.hi)
            t0 = (lo - o) / d
            t1 = (hi - o) / d
            t_near = np.nanmax(np.minimum(t0, t1), axis=-1)
            t_far = np.nanmin(np.maximum(t0, t1), axis=-1)
            t_box = np.where((t_far >= t_near) & (t_near > 1e-6), t_near, np.inf)
            hit = t_box < best
            best[hit], ids[hit] = t_box[hit], index

    categories = {0: "floor", **{i: b.category for i, b in enumerate(scene.boxes, start=1)}}
    palette = np.array([[180, 150, 110]] + [[90 + 30 * (i % 5), 120, 200 - 20 * (i % 5)] for i in range(len(scene.boxes))], np.uint8)
    rgb = np.where(ids[..., None] >= 0, palette[np.maximum(ids, 0)], np.uint8(30)).astype(np.uint8)
    return Observation(
        rgb=rgb,
        depth=best.astype(np.float32),
        instance_mask=ids,
        instance_categories=categories,
        instance_names={i: f"{name}_{i}" for i, name in categories.items()},
        pose=pose,
        intrinsics=k,
        cam_to_world=c2w,
    )


def wall_x(x: float, y0: float, y1: float, thickness: float = 0.1, height: float = 2.5) -> Box:
    """A wall across x = const (its near face at x), spanning y0..y1."""
    return Box((x, min(y0, y1), 0.0), (x + thickness, max(y0, y1), height))


def wall_y(y: float, x0: float, x1: float, thickness: float = 0.1, height: float = 2.5) -> Box:
    """A wall along y = const, spanning x0..x1 (thickness grows away from the origin)."""
    lo_y, hi_y = (y, y + thickness) if y >= 0 else (y - thickness, y)
    return Box((min(x0, x1), lo_y, 0.0), (max(x0, x1), hi_y, height))


def corridor(half_width: float = 0.6, length: float = 8.0) -> Scene:
    """Walls at y = +-half_width from x = -1 to `length`; open ahead."""
    return Scene([wall_y(half_width, -1.0, length), wall_y(-half_width, -1.0, length)])


def room_corner(front: float = 2.0, left: float = 1.5) -> Scene:
    """A wall ahead at x = front and one to the left at y = left (agent at the origin facing +x)."""
    return Scene([wall_x(front, -6.0, left + 0.1), wall_y(left, -1.0, front + 0.1)])


def open_floor() -> Scene:
    return Scene()


def demo_room() -> Scene:
    """A 6 x 5 m room with a door gap and three pieces of furniture (the benchmark's scene)."""
    return Scene(
        [
            wall_x(4.0, -2.5, 2.5),
            wall_x(-2.1, -2.5, 2.5),
            wall_y(2.5, -2.0, 4.0),
            wall_y(-2.5, -2.0, 1.0),
            wall_y(-2.5, 2.0, 4.0),  # the gap between x = 1 and 2 is a door
            Box((2.0, 0.8, 0.0), (2.8, 1.6, 0.75), "table"),
            Box((-1.0, -2.4, 0.0), (0.6, -1.6, 0.9), "sofa"),
            Box((3.0, -1.2, 0.0), (3.6, -0.6, 1.8), "wardrobe"),
        ]
    )
