"""Where a goal is (for "reveal goal"), and the bundled example goal images.

Typed goals are resolved by the shared resolver, `vlmnav_app.scenes.goals.resolve_goal`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vlmnav_app.errors import UserError
from vlmnav_app.scenes.goals import goal_instances
from vlmnav_app.scenes.schema import Scene
from vlmnav_app.types import Goal
from vlmnav_app.web.static_files import static_dir

__all__ = ["ExampleGoal", "example_goals", "goal_boxes", "goal_instances"]

Box = tuple[tuple[float, float, float], tuple[float, float, float], float]  # centre, size, yaw


def goal_boxes(scene: Scene, goal: Goal | None) -> list[Box]:
    boxes = []
    for obj in goal_instances(scene, goal):
        width, depth, height = obj.size
        boxes.append(((obj.position[0], obj.position[1], height / 2), (width, depth, height),
                      math.radians(obj.yaw_deg)))
    return boxes


# -- example goal images (static/goals) ------------------------------------------------------


@dataclass(frozen=True)
class ExampleGoal:
    """A bundled goal image: a view of one instance of one scene, rendered by the simulator."""

    name: str  # shown in the dropdown
    scene: str
    instance_id: str
    category: str
    path: Path

    def load(self) -> Goal:
        import cv2

        image = cv2.imread(str(self.path), cv2.IMREAD_COLOR)
        if image is None:
            raise UserError(f"example goal image {self.path.name} is missing or unreadable")
        return Goal(kind="image", text=self.category, category=self.category,
                    instance_id=self.instance_id, image=np.ascontiguousarray(image[:, :, ::-1]))


def example_goals(scene_name: str | None = None) -> list[ExampleGoal]:
    """Example goal images listed in static/goals/index.json, optionally for one scene."""
    index = static_dir() / "goals" / "index.json"
    if not index.exists():
        return []
    entries = json.loads(index.read_text(encoding="utf-8"))
    examples = [
        ExampleGoal(name=e["name"], scene=e["scene"], instance_id=e["instance_id"], category=e["category"],
                    path=index.parent / e["file"])
        for e in entries
    ]
    return [e for e in examples if scene_name is None or e.scene == scene_name]
