"""Data types shared by every part: poses, camera, observations, actions and goals.

Conventions (used everywhere, never redefined):
- World frame: metres, z up, the floor is the plane z = 0.
- A 2D pose is (x, y, yaw); yaw is in radians, counter-clockwise from +x.
- Angles are radians in code. Settings named after the paper's degrees carry a `_deg` suffix
  and are converted once, where they are read.
- A polar action turns by `theta` (radians, positive = left / counter-clockwise) and then moves
  forward `r` metres.
- Camera frame: OpenCV convention, +x right, +y down, +z forward (the optical axis).
- Depth is metric distance along the optical axis (z in the camera frame), not range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, Mapping

import numpy as np


@dataclass(frozen=True)
class Pose2D:
    """Agent pose on the floor plane."""

    x: float
    y: float
    yaw: float

    def forward(self) -> tuple[float, float]:
        return (math.cos(self.yaw), math.sin(self.yaw))

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.yaw)


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels (OpenCV convention)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def hfov_rad(self) -> float:
        return 2.0 * math.atan(self.width / (2.0 * self.fx))

    @property
    def vfov_rad(self) -> float:
        return 2.0 * math.atan(self.height / (2.0 * self.fy))

    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Observation:
    """What the agent's RGB-D camera gives at one step.

    rgb:            (H, W, 3) uint8
    depth:          (H, W) float32, metres along the optical axis; `inf` where nothing was hit
    instance_mask:  (H, W) int32, instance id per pixel, -1 for background
    instance_categories: mask value -> category ("floor", "wall", "sofa", ...)
    instance_names: mask value -> the scene object's id ("sofa_1"; structure: "floor", "wall")
    pose:           the agent's pose when the image was taken
    intrinsics:     the camera's pinhole intrinsics
    cam_to_world:   (4, 4) float64, camera (OpenCV) frame -> world frame
    """

    rgb: np.ndarray
    depth: np.ndarray
    instance_mask: np.ndarray
    instance_categories: Mapping[int, str]
    instance_names: Mapping[int, str]
    pose: Pose2D
    intrinsics: CameraIntrinsics
    cam_to_world: np.ndarray

    @property
    def camera_height(self) -> float:
        return float(self.cam_to_world[2, 3])


@dataclass(frozen=True)
class PolarAction:
    """Rotate by `theta` (radians, + = left), then move forward `r` metres. `stop` ends the task."""

    theta: float = 0.0
    r: float = 0.0
    stop: bool = False

    @staticmethod
    def turn(theta: float) -> "PolarAction":
        return PolarAction(theta=theta, r=0.0)

    @staticmethod
    def stop_action() -> "PolarAction":
        return PolarAction(stop=True)


GoalKind = Literal["object", "description", "image"]


@dataclass(frozen=True)
class Goal:
    """A navigation goal.

    object:      a category name; any instance of it counts.
    description: free text that singles out one instance (instance_id set when known).
    image:       an RGB image (H, W, 3) uint8 of one instance (instance_id set when known).
    `instance_id` / `category` are privileged ground truth used by evaluation and the oracle,
    never shown to a VLM.
    """

    kind: GoalKind
    text: str = ""
    category: str | None = None
    instance_id: str | None = None
    image: np.ndarray | None = field(default=None, compare=False, repr=False)

    @classmethod
    def of_category(cls, category: str, text: str | None = None) -> "Goal":
        """The one factory of object goals: any instance of `category` counts (what satisfies
        a goal is scenes/goals.goal_instances). `text` is what a VLM is told (default: the
        category name; the resolver passes the category's everyday noun)."""
        return cls(kind="object", text=category if text is None else text, category=category)

    def label(self) -> str:
        """Short human-readable label for logs and the UI."""
        if self.kind == "object":
            return self.category or self.text
        if self.kind == "description":
            return self.text
        # Not the instance id: a label is shown to people (the console) and ids are ground truth.
        return f"image of a {self.category.replace('_', ' ')}" if self.category else "image of an object"
