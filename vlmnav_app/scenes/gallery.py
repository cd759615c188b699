"""The gallery in docs/gallery/: one first-person render per category and a plan per scene.

Each category is rendered alone in a plain 5 x 5 m room, standing against the far wall, by the
simulator's camera (`vlmnav_app.sim`) from about 1.5-2.5 m in front and a little to one side,
pitched so that the object sits in the middle of the picture. Plans come from `plan.py`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from vlmnav_app.types import Pose2D

from .categories import CATEGORIES
from .layout import build_walls
from .loader import load_scene
from .parts import scene_parts
from .plan import save_plan

ROOM_SIDE_M = 5.0
STUDIO_FLOOR = (176, 150, 118)
STUDIO_WALL = (214, 220, 226)


@dataclass(frozen=True)
class GallerySettings:
    width: int = 320
    height: int = 240
    hfov_deg: float = 70.0  # narrower than the agent's 131 deg so that the object fills the view
    side_angle_deg: float = 25.0  # the camera stands this far off the object's front axis
    fill: float = 0.75  # fraction of the image width the object should cover
    min_distance_m: float = 1.5
    max_distance_m: float = 4.0


def studio_scene(category: str) -> dict:
    """A one-room scene holding one default-sized instance of `category` against the far wall."""
    spec = CATEGORIES[category]
    w, d, h = spec.size
    room = {"id": "studio", "type": spec.rooms[0], "bounds": [0, 0, ROOM_SIDE_M, ROOM_SIDE_M],
            "floor": {"color": list(STUDIO_FLOOR), "texture": "wood", "texture_scale": 1.5}}
    walls = build_walls([room], [], material={"color": list(STUDIO_WALL)})
    obj = {
        "id": f"{category}_1", "category": category, "room": "studio",
        "position": [ROOM_SIDE_M / 2, round(ROOM_SIDE_M - 0.07 - d / 2, 3)], "yaw_deg": 180,
        "size": list(spec.size), "color": list(spec.color), "description": f"A {spec.noun}.",
    }
    return {"version": 1, "name": f"studio_{category}", "rooms": [room], "walls": walls, "objects": [obj]}


def render_category(category: str, settings: GallerySettings = GallerySettings()):
    """(H, W, 3) uint8: the simulator camera's view of one `category` instance."""
    return render_category_observation(category, settings).rgb


def render_category_observation(category: str, settings: GallerySettings = GallerySettings()):
    """The simulator's full `Observation` (RGB, depth, instance mask) of the studio render."""
    from vlmnav_app.sim import CameraConfig, PybulletWorld

    scene = load_scene(studio_scene(category))
    obj = scene.objects[0]
    w, d, h = obj.size
    half_h = math.tan(math.radians(settings.hfov_deg) / 2)
    half_v = half_h * settings.height / settings.width
    # Far enough that both the width and the height fit the requested fraction of the view.
    distance = max((w / settings.fill) / (2 * half_h), (h / settings.fill) / (2 * half_v)) + d
    distance = min(settings.max_distance_m, max(settings.min_distance_m, distance))
    angle = math.radians(settings.side_angle_deg)
    ox, oy = obj.position
    # The object faces -y (yaw 180); stand in front of it, a little to the side.
    cx, cy = ox + distance * math.sin(angle), oy - distance * math.cos(angle)
    yaw = math.atan2(oy - cy, ox - cx)
    camera_height = max(1.0, min(1.5, h + 0.4))
    pitch = math.degrees(math.atan2(camera_height - h / 2, distance))
    camera = CameraConfig(width=settings.width, height=settings.height, hfov_deg=settings.hfov_deg,
                          height_m=camera_height, pitch_deg=pitch)
    world = PybulletWorld(scene_parts(scene), camera=camera)
    try:
        return world.render(Pose2D(cx, cy, yaw))
    finally:
        world.close()


def scene_view_pose(scene):
    """A pose in the first room, on reachable floor nearest its centre, facing its first object."""
    import numpy as np

    from .reachability import free_space

    room = scene.rooms[0]
    space = free_space(scene)
    rows, cols = np.nonzero(space.reachable)
    xs = space.grid.x0 + (cols + 0.5) * space.grid.cell
    ys = space.grid.y0 + (rows + 0.5) * space.grid.cell
    cx, cy = room.center
    best = int(np.argmin((xs - cx) ** 2 + (ys - cy) ** 2))
    x, y = float(xs[best]), float(ys[best])
    target = next((o.position for o in scene.objects if o.room == room.id), (x + 1.0, y))
    return Pose2D(x, y, math.atan2(target[1] - y, target[0] - x))


def render_scene_view(scene, width: int = 480, height: int = 270):
    """What the agent's camera (131 deg, 1.5 m, 25 deg down) sees from `scene_view_pose`."""
    from vlmnav_app.sim import CameraConfig, PybulletWorld

    world = PybulletWorld(scene_parts(scene), camera=CameraConfig(width=width, height=height))
    try:
        return world.render(scene_view_pose(scene)).rgb
    finally:
        world.close()


def write_gallery(out: str | Path, scene_paths: list[Path], categories: list[str] | None = None,
                  plans_only: bool = False) -> list[Path]:
    """Write category renders (`<category>.png`), scene plans (`plan_<scene>.png`) and the
    agent's first view in each scene (`view_<scene>.png`) to `out`."""
    from PIL import Image

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for path in scene_paths:
        scene = load_scene(path)
        written.append(save_plan(scene, out / f"plan_{scene.name}.png", dpi=80))
        if not plans_only:
            target = out / f"view_{scene.name}.png"
            Image.fromarray(render_scene_view(scene)).save(target, optimize=True)
            written.append(target)
    if not plans_only:
        for name in categories or list(CATEGORIES):
            target = out / f"{name}.png"
            Image.fromarray(render_category(name)).save(target, optimize=True)
            written.append(target)
        if categories is None:
            _write_index(out, [load_scene(p).name for p in scene_paths])
    return written


def _write_index(out: Path, scene_names: list[str]) -> None:
    """docs/gallery/README.md: every image with a caption (regenerated with the images)."""
    lines = [
        "# Gallery",
        "",
        "Written by `vlmnav-app scenes gallery --out docs/gallery`; do not edit by hand.",
        "",
        "## Categories",
        "",
        "Each category alone in a plain room, default size and colour, seen by the simulator's camera",
        f"({GallerySettings.width}x{GallerySettings.height}, {GallerySettings.hfov_deg:g} deg horizontal field of view).",
        "",
        "| | | | |",
        "|---|---|---|---|",
    ]
    cells = [f"![{name}]({name}.png)<br>{CATEGORIES[name].noun}" for name in CATEGORIES]
    for i in range(0, len(cells), 4):
        row = cells[i:i + 4] + [""] * (4 - len(cells[i:i + 4]))
        lines.append("| " + " | ".join(row) + " |")
    lines += ["", "## Bundled scenes", "",
              "The agent's first view (its own camera: 131 deg, 1.5 m high, 25 deg down) and the plan.", ""]
    for name in scene_names:
        lines += [f"### {name}", "", f"![{name} view](view_{name}.png)", "", f"![{name} plan](plan_{name}.png)", ""]
    (out / "README.md").write_text("\n".join(lines), encoding="utf-8")
