"""Render the console's example goal images (static/goals/) with the simulator.

    python -m vlmnav_app.console.examples            # rewrites static/goals/*.jpg + index.json

For a few ObjectNav objects per bundled scene: stand `distance` metres in front of the object
(its front faces local +y), facing it, at a free pose; render from the agent's camera with a
smaller pitch so the object fills the view (GOAT image goals are views from 0.5-2 m with the
object well covered). The agent's own camera settings are untouched.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vlmnav_app.scenes.catalog import list_scenes, load_named
from vlmnav_app.sim import CameraConfig, NavEnv
from vlmnav_app.types import Pose2D
from vlmnav_app.vlm.images import jpeg_bytes
from vlmnav_app.web.static_files import static_dir


@dataclass(frozen=True)
class ExampleSettings:
    categories: tuple[str, ...] = ("sofa", "bed", "tv", "toilet", "plant", "chair")
    per_scene: int = 3
    distances_m: tuple[float, ...] = (1.6, 1.3, 2.0, 1.0)
    side_angles_deg: tuple[float, ...] = (0.0, 25.0, -25.0, 45.0, -45.0)
    width: int = 320
    height: int = 240
    hfov_deg: float = 90.0
    pitch_deg: float = 20.0
    jpeg_quality: int = 82


def viewpoint(obj, body, settings: ExampleSettings) -> Pose2D | None:
    """A free pose in front of the object, facing its centre."""
    yaw = math.radians(obj.yaw_deg)
    front = yaw + math.pi / 2  # local +y in world
    for distance in settings.distances_m:
        for side in settings.side_angles_deg:
            direction = front + math.radians(side)
            reach = distance + obj.size[1] / 2
            x = obj.position[0] + reach * math.cos(direction)
            y = obj.position[1] + reach * math.sin(direction)
            if body.is_free(x, y):
                return Pose2D(x, y, math.atan2(obj.position[1] - y, obj.position[0] - x))
    return None


def render_examples(scenes, out_dir: Path, settings: ExampleSettings = ExampleSettings()) -> list[dict]:
    camera = CameraConfig(width=settings.width, height=settings.height, hfov_deg=settings.hfov_deg,
                          pitch_deg=settings.pitch_deg)
    out_dir.mkdir(parents=True, exist_ok=True)
    entries: list[dict] = []
    for scene in scenes:
        env = NavEnv(scene, camera=camera)
        try:
            chosen = 0
            for obj in scene.objects:
                if obj.category not in settings.categories or chosen >= settings.per_scene:
                    continue
                pose = viewpoint(obj, env.body, settings)
                if pose is None:
                    continue
                rgb = env.world.render(pose, camera).rgb
                if _mostly_blank(rgb):
                    continue
                file_name = f"{scene.name}__{obj.id}.jpg"
                (out_dir / file_name).write_bytes(jpeg_bytes(rgb, settings.jpeg_quality))
                entries.append({"name": example_name(scene.name, obj.category, entries), "scene": scene.name,
                                "instance_id": obj.id, "category": obj.category, "file": file_name})
                chosen += 1
        finally:
            env.close()
    (out_dir / "index.json").write_text(json.dumps(entries, indent=2) + "\n", encoding="utf-8")
    return entries


def example_name(scene: str, category: str, earlier: list[dict]) -> str:
    """"compact_flat: sofa" (a second view of the same category gets "view 2"): never the
    instance id, which is ground truth a user must not see."""
    name = f"{scene}: {category.replace('_', ' ')}"
    same = sum(1 for e in earlier if e["scene"] == scene and e["category"] == category)
    return f"{name}, view {same + 1}" if same else name


def _mostly_blank(rgb: np.ndarray) -> bool:
    return float(rgb.std()) < 8.0


def main() -> None:
    entries = render_examples([load_named(name) for name in list_scenes()], static_dir() / "goals")
    print(f"wrote {len(entries)} example goal images to {static_dir() / 'goals'}")


if __name__ == "__main__":
    main()
