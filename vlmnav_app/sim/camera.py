"""The agent's RGB-D camera: settings, pinhole intrinsics and extrinsics.

The camera sits `height_m` above the agent's floor point, looks along the agent's yaw and is
pitched down by `pitch_deg`. Frames follow `vlmnav_app.types`: the camera frame is OpenCV's
(+x right, +y down, +z forward); `cam_to_world` maps camera points to world points.

The intrinsics match pybullet's TinyRenderer exactly: its pixel centres unproject with
cx = W/2, cy = H/2 - 1 (measured; the usual +0.5 centres are off by 1.6-3 cm at 2 m, see
tests/sim/test_world.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vlmnav_app.errors import UserError
from vlmnav_app.types import CameraIntrinsics, Pose2D

HFOV_RANGE_DEG = (60.0, 150.0)

# 512x288: same 16:9 aspect as the paper's 1920x1080 (so the same vertical FOV, 101.97 deg at
# 131 deg horizontal). 640x360 measured 124-173 ms per step on the 2-core machine, about the
# 150 ms target rather than under it; 512x288 costs about 0.65x of that and leaves headroom for
# the method and the console. Figures: docs/BENCHMARKS.md, "Simulator".
DEFAULT_WIDTH = 512
DEFAULT_HEIGHT = 288


@dataclass(frozen=True)
class CameraConfig:
    """Camera settings. Defaults are the paper's (131 deg HFOV, 1.5 m, 25 deg down) at a
    resolution that renders fast on a CPU; the paper used 1920x1080."""

    width: int = DEFAULT_WIDTH
    height: int = DEFAULT_HEIGHT
    hfov_deg: float = 131.0
    height_m: float = 1.5
    pitch_deg: float = 25.0  # downwards; the paper's code uses 0.45 rad (25.8 deg)
    near: float = 0.05
    far: float = 30.0

    def __post_init__(self) -> None:
        low, high = HFOV_RANGE_DEG
        if not low <= self.hfov_deg <= high:
            raise UserError(
                f"camera hfov_deg must be between {low:g} and {high:g} degrees, got {self.hfov_deg:g}"
            )
        if self.width < 16 or self.height < 16 or self.width > 4096 or self.height > 4096:
            raise UserError(
                f"camera resolution must be between 16 and 4096 pixels per side, "
                f"got {self.width}x{self.height}"
            )
        if not 0.0 < self.near < self.far:
            raise UserError(f"camera needs 0 < near < far, got near={self.near} far={self.far}")
        if not -89.0 <= self.pitch_deg <= 89.0:
            raise UserError(f"camera pitch_deg must be within +-89 degrees, got {self.pitch_deg:g}")
        if not 0.0 < self.height_m < 10.0:
            raise UserError(f"camera height_m must be between 0 and 10 m, got {self.height_m:g}")

    @property
    def hfov_rad(self) -> float:
        return math.radians(self.hfov_deg)

    @property
    def vfov_rad(self) -> float:
        """Vertical FOV for square pixels: 2 atan(tan(hfov/2) H/W)."""
        return 2.0 * math.atan(math.tan(self.hfov_rad / 2.0) * self.height / self.width)

    @property
    def vfov_deg(self) -> float:
        return math.degrees(self.vfov_rad)

    @property
    def pitch_rad(self) -> float:
        return math.radians(self.pitch_deg)

    def intrinsics(self) -> CameraIntrinsics:
        focal = (self.width / 2.0) / math.tan(self.hfov_rad / 2.0)
        return CameraIntrinsics(
            width=self.width,
            height=self.height,
            fx=focal,
            fy=focal,
            cx=self.width / 2.0,
            cy=self.height / 2.0 - 1.0,  # TinyRenderer's pixel centres (see module docstring)
        )

    def cam_to_world(self, pose: Pose2D) -> np.ndarray:
        """(4, 4) camera (OpenCV) -> world transform for an agent at `pose`."""
        axes = camera_axes(pose.yaw, self.pitch_rad)
        transform = np.eye(4)
        transform[:3, 0] = axes.right
        transform[:3, 1] = axes.down
        transform[:3, 2] = axes.forward
        transform[:3, 3] = (pose.x, pose.y, self.height_m)
        return transform


@dataclass(frozen=True)
class CameraAxes:
    forward: np.ndarray
    right: np.ndarray
    down: np.ndarray


def camera_axes(yaw: float, pitch_down: float) -> CameraAxes:
    """World directions of the camera's axes for a given yaw and downward pitch."""
    cp, sp = math.cos(pitch_down), math.sin(pitch_down)
    cy, sy = math.cos(yaw), math.sin(yaw)
    forward = np.array([cy * cp, sy * cp, -sp])
    right = np.array([sy, -cy, 0.0])
    down = np.cross(forward, right)
    return CameraAxes(forward=forward, right=right, down=down)


def unproject(
    intrinsics: CameraIntrinsics, u: np.ndarray, v: np.ndarray, depth: np.ndarray
) -> np.ndarray:
    """Pixels (u right, v down) with depth along the optical axis -> camera-frame points (..., 3)."""
    u, v, depth = np.asarray(u, float), np.asarray(v, float), np.asarray(depth, float)
    x = (u - intrinsics.cx) / intrinsics.fx * depth
    y = (v - intrinsics.cy) / intrinsics.fy * depth
    return np.stack([x, y, depth], axis=-1)
