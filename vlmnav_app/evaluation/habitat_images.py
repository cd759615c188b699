"""GOAT-Bench's image goals, rendered here.

GOAT-Bench ships no goal images: an image subtask names a camera (`image_goals[i]`: `position`
[x, y, z] with y the camera's height, `rotation` [x, y, z, w], `hfov` degrees,
`image_dimensions` [height, width]) that habitat-sim renders the image from. This renders the
same camera in the simulator (pose, height, pitch and field of view through habitat_frame), so
the agent is shown the goal object as this home looks; the JPEG is stored beside the converted
episode file like a generated set's. A view in which the goal object covers nothing (the home
differs from the one the file was made for) is left out, never shown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.build import build_env
from ..core.settings import EpisodeSettings
from ..errors import UserError
from ..scenes.habitat_frame import pitch_down_deg, position_to_sim, yaw_to_sim
from ..sim.camera import HFOV_RANGE_DEG, CameraConfig
from ..sim.env import NavEnv
from ..types import Pose2D
from ..vlm.images import jpeg_bytes
from .episode_set import ViewPose

JPEG_QUALITY = 85
MAX_SIDE = 1024  # a larger goal image is rendered at this size (same aspect): the model sees less anyway
MIN_MASK_FRACTION = 0.001  # the goal object must cover at least this share of its image


@dataclass(frozen=True)
class ImageCamera:
    pose: Pose2D
    camera: CameraConfig

    def view(self) -> ViewPose:
        return ViewPose(self.pose.x, self.pose.y, math.degrees(self.pose.yaw))


def image_camera(params: dict, floor_height: float) -> ImageCamera:
    """GOAT-Bench's camera parameters -> a pose and a camera; ValueError says what is wrong.
    `floor_height`: habitat's height (y) of the floor the camera stands over; the episode's
    start, which habitat puts on the floor, gives it (a mesh home's floor is moved to z = 0)."""
    position, rotation = params.get("position") or [], params.get("rotation") or []
    if not _numbers(position, 3) or not _numbers(rotation, 4):
        raise ValueError("an image goal needs position [x, y, z] and rotation [x, y, z, w]")
    hfov = params.get("hfov", 90)
    dims = params.get("image_dimensions", [512, 512])
    if not _numbers([hfov], 1) or not _numbers(dims, 2):
        raise ValueError("an image goal's hfov and image_dimensions must be numbers")
    low, high = HFOV_RANGE_DEG
    if not low <= float(hfov) <= high:
        raise ValueError(f"hfov {float(hfov):g} is outside the {low:g}-{high:g} degrees this camera renders")
    height, width = (int(v) for v in dims)
    scale = min(1.0, MAX_SIDE / max(height, width, 1))
    x, y, z = position_to_sim(position)
    try:
        camera = CameraConfig(width=max(16, round(width * scale)), height=max(16, round(height * scale)),
                              hfov_deg=float(hfov), height_m=z - floor_height, pitch_deg=pitch_down_deg(rotation))
    except UserError as error:
        raise ValueError(str(error)) from None
    return ImageCamera(Pose2D(x, y, yaw_to_sim(rotation)), camera)


def _numbers(values, count: int) -> bool:
    return (isinstance(values, list) and len(values) == count
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values))


class ImageRenderer:
    """One simulator world per scene, built on the first image goal of that scene."""

    def __init__(self) -> None:
        self.envs: dict[str, NavEnv] = {}

    def render(self, scene_path: str, scene, view: ImageCamera, instance_id: str) -> tuple[bytes, float] | None:
        """(JPEG bytes, share of the image the instance covers), or None when it covers none."""
        if scene_path not in self.envs:
            self.envs[scene_path] = build_env(scene, EpisodeSettings())
        world = self.envs[scene_path].world
        observation = world.render(view.pose, view.camera)
        body = world.body_of_owner.get(instance_id)
        fraction = float(np.mean(observation.instance_mask == body)) if body is not None else 0.0
        if fraction < MIN_MASK_FRACTION:
            return None
        return jpeg_bytes(observation.rgb, JPEG_QUALITY), fraction

    def close(self) -> None:
        for env in self.envs.values():
            env.close()
        self.envs.clear()
