"""Goals typed or picked in the console -> `Goal`, and where a goal is (for "reveal goal").

Typed text is a category when it names one present in the scene ("sofa", "TV"); otherwise it is
a description, matched to the instance whose scene description it resembles most (so that
distance, success and the oracle work). Text that matches nothing stays an unlocated
description goal: a VLM can still look for it, but no distance or success can be measured.
"""

from __future__ import annotations

import difflib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vlmnav_app.errors import UserError
from vlmnav_app.scenes.schema import ObjectInstance, Scene
from vlmnav_app.types import Goal

MAX_GOAL_TEXT = 300
DESCRIPTION_MATCH_MIN = 0.45  # difflib ratio below which a description matches no instance

Box = tuple[tuple[float, float, float], tuple[float, float, float], float]  # centre, size, yaw


def _category_names(scene: Scene) -> dict[str, str]:
    """Spoken forms -> category name for the categories present in the scene."""
    names: dict[str, str] = {}
    for obj in scene.objects:
        names[obj.category.lower()] = obj.category
        names[obj.category.replace("_", " ").lower()] = obj.category
        try:
            from vlmnav_app.scenes.categories import category

            names[category(obj.category).noun.lower()] = obj.category
        except (ImportError, KeyError):
            pass
    return names


def resolve_goal_text(scene: Scene, text: str) -> Goal:
    """A typed goal -> an object goal (a category in the scene) or a description goal."""
    text = " ".join(text.split())
    if not text:
        raise UserError("type a goal first: a category such as 'sofa', or a description of one object")
    if len(text) > MAX_GOAL_TEXT:
        raise UserError(f"the goal is {len(text)} characters long; keep it under {MAX_GOAL_TEXT}")
    lowered = text.lower().removeprefix("a ").removeprefix("an ").removeprefix("the ")
    names = _category_names(scene)
    for candidate in (lowered, lowered.rstrip("s")):
        if candidate in names:
            category = names[candidate]
            return Goal(kind="object", text=category, category=category)
    match = best_description_match(scene, text)
    if match is None:
        return Goal(kind="description", text=text)
    return Goal(kind="description", text=text, category=match.category, instance_id=match.id)


def best_description_match(scene: Scene, text: str) -> ObjectInstance | None:
    lowered = text.lower()
    scored = [
        (difflib.SequenceMatcher(None, lowered, obj.description.lower()).ratio(), obj)
        for obj in scene.objects
        if obj.description
    ]
    if not scored:
        return None
    score, obj = max(scored, key=lambda pair: pair[0])
    return obj if score >= DESCRIPTION_MATCH_MIN else None


def goal_instances(scene: Scene, goal: Goal | None) -> list[ObjectInstance]:
    """The scene objects that satisfy the goal (every instance of a category goal)."""
    if goal is None:
        return []
    if goal.instance_id:
        return [obj for obj in scene.objects if obj.id == goal.instance_id]
    if goal.category:
        return [obj for obj in scene.objects if obj.category == goal.category]
    return []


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


def static_dir() -> Path:
    """The product's static files: the repository's static/ or the installed copy."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parents[1] / "static", here.parent / "_bundled" / "static"):
        if candidate.is_dir():
            return candidate
    return here.parents[1] / "static"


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
