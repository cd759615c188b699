"""What a habitat episode file says about its goals, checked against the home it runs in.

A file gives each goal's object `position` (habitat frame, converted to the simulator's): a
description or image goal is matched to the home's object by it, and goal positions no object
of their category stands near are said (the file and the home disagree: another version of the
home, or another axis convention). `start_notes` puts each start in the simulator, as
`episodes validate --deep` does for the product's own sets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..core.build import build_env
from ..core.settings import EpisodeSettings

GOAL_MATCH_M = 0.5  # a file's goal position this near an object's footprint is that object


@dataclass(frozen=True)
class FileGoal:
    """A goal position as the file gives it, in the simulator's frame (x, y on the floor, z up)."""

    category: str  # ours
    position: tuple[float, float, float]
    object_id: str = ""


def matching_instance(scene, category: str, goal: FileGoal):
    """The scene object a file goal is: by id (`CATEGORY_OBJECTID`), else the nearest of the
    category within GOAL_MATCH_M of its footprint."""
    candidates = [o for o in scene.objects if o.category == category]
    for obj in candidates:
        if goal.object_id and obj.id == f"{category}_{goal.object_id}":
            return obj
    near = [(footprint_distance(o, goal.position[:2]), o) for o in candidates]
    near = [(d, o) for d, o in near if d <= GOAL_MATCH_M]
    return min(near, key=lambda pair: pair[0])[1] if near else None


def footprint_distance(obj, point) -> float:
    """Metres from a floor point to an object's footprint rectangle (0 inside it)."""
    dx, dy = point[0] - obj.position[0], point[1] - obj.position[1]
    yaw = math.radians(obj.yaw_deg)
    local_x = dx * math.cos(yaw) + dy * math.sin(yaw)
    local_y = -dx * math.sin(yaw) + dy * math.cos(yaw)
    return math.hypot(max(abs(local_x) - obj.size[0] / 2, 0.0), max(abs(local_y) - obj.size[1] / 2, 0.0))


def goal_position_notes(episodes, file_goals, scenes: dict[str, Any]) -> list[str]:
    """Goal positions of the file that no object of their category is near: the file and the
    home disagree (another version of the home, or another axis convention)."""
    checked: set[tuple] = set()
    far = []
    for episode, subtasks in zip(episodes, file_goals):
        scene = scenes[episode.scene]
        for goal in (g for goals in subtasks for g in goals):
            key = (episode.scene, goal.category, goal.position)
            if key in checked:
                continue
            checked.add(key)
            objects = [o for o in scene.objects if o.category == goal.category]
            if not any(footprint_distance(o, goal.position[:2]) <= GOAL_MATCH_M for o in objects):
                far.append((episode.scene, goal))
    if not far:
        return []
    scene, goal = far[0]
    return [f"{len(far)} of {len(checked)} goal positions in the file are not within {GOAL_MATCH_M} m of an object "
            f"of their category (first: a {goal.category} at ({goal.position[0]:.2f}, {goal.position[1]:.2f}) in "
            f"{Path(scene).name}); the file and the home disagree"]


def start_notes(episodes, scenes: dict[str, Any]) -> list[str]:
    """`episodes validate --deep`: per episode, a start the agent cannot stand on (eval fails
    that episode, never moves it) or whose first goal it cannot reach, in the simulator."""
    envs: dict[str, Any] = {}
    notes = []
    try:
        for episode in episodes:
            if episode.scene not in envs:
                envs[episode.scene] = build_env(scenes[episode.scene], EpisodeSettings())
            env, (x, y) = envs[episode.scene], (episode.start.x, episode.start.y)
            if not env.body.is_free(x, y):
                notes.append(f"{episode.id}: start ({x:.2f}, {y:.2f}) is inside an obstacle or off the floor "
                             "(eval records the episode as failed; it is not moved)")
            elif not math.isfinite(env.goal_field(episode.goals[0].to_goal()).distance(x, y)):
                notes.append(f"{episode.id}: the first goal cannot be reached from the start")
    finally:
        for env in envs.values():
            env.close()
    return notes
