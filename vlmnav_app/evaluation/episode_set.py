"""Episode sets: what an evaluation runs. The JSON format is documented in docs/EVALUATION.md.

An episode is one scene, one start pose and an ordered list of goals (subtasks). ObjectNav
episodes have exactly one goal of kind "object"; GOAT episodes have 5-10 goals of any kind,
pursued one after the other without resetting the agent's pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..types import Goal, GoalKind, Pose2D

Task = Literal["objectnav", "goat"]
TASKS: tuple[str, ...] = ("objectnav", "goat")
GOAL_KINDS: tuple[str, ...] = ("object", "description", "image")
FORMAT_NAME = "vlmnav-episodes"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class ViewPose:
    """Where an image goal was rendered from (kept so that it can be re-rendered and audited)."""

    x: float
    y: float
    yaw_deg: float


@dataclass(frozen=True)
class GoalSpec:
    """One subtask's goal as stored in the file.

    object:      `category`; any instance of it counts.
    description: `instance_id` + `text` (the scene's description of that instance).
    image:       `instance_id` + `image` (JPEG path relative to the episode file) + `view`.
    `category` is always set (privileged; the oracle and the measures use it, a VLM never sees it
    except as the object goal's text).
    """

    kind: GoalKind
    category: str
    instance_id: str | None = None
    text: str = ""
    image: str | None = None  # relative path of the JPEG, for image goals
    view: ViewPose | None = None
    mask_fraction: float | None = None  # share of the image covered by the instance
    image_rgb: np.ndarray | None = field(default=None, compare=False, repr=False)  # loaded JPEG

    def to_goal(self) -> Goal:
        """The `Goal` the agent and the environment receive."""
        if self.kind == "object":
            return Goal.of_category(self.category)
        if self.kind == "description":
            return Goal(
                kind="description", text=self.text, category=self.category, instance_id=self.instance_id
            )
        return Goal(
            kind="image",
            text="",
            category=self.category,
            instance_id=self.instance_id,
            image=self.image_rgb,
        )


@dataclass(frozen=True)
class Episode:
    id: str
    scene: str  # a bundled scene name, or a scene file path relative to the episode file
    start: Pose2D  # yaw in radians in code; stored as yaw_deg in the file
    goals: tuple[GoalSpec, ...]
    # Geodesic distance (m) from `start` to the first goal's nearest success region, measured at
    # generation time. Informative; evaluation measures it again (and flags a drift).
    start_geodesic_m: float | None = None


@dataclass(frozen=True)
class EpisodeSet:
    name: str
    task: Task
    episodes: tuple[Episode, ...]
    # scene name -> digest of the scene's content when the set was generated
    scene_digests: dict[str, str] = field(default_factory=dict)
    generator: dict = field(default_factory=dict)  # how it was generated: seed, per_scene, ...
    source: str = field(default="", compare=False)  # the file it was loaded from

    def select(self, scenes: list[str] | None = None, limit: int | None = None) -> "EpisodeSet":
        """The subset an evaluation runs: episodes of the given scenes, the first `limit` of them."""
        episodes = [e for e in self.episodes if not scenes or e.scene in scenes]
        if limit is not None:
            episodes = episodes[:limit]
        return EpisodeSet(
            name=self.name,
            task=self.task,
            episodes=tuple(episodes),
            scene_digests=self.scene_digests,
            generator=self.generator,
            source=self.source,
        )


def pose_to_json(pose: Pose2D) -> dict:
    return {"x": round(pose.x, 4), "y": round(pose.y, 4), "yaw_deg": round(math.degrees(pose.yaw), 3)}
