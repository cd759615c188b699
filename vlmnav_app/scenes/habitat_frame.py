"""Habitat's frame -> the simulator's frame: the one place the conversion is written.

Habitat (and glTF, and HM3D/HSSD/ReplicaCAD files) are Y-up, metres, with an agent looking
along -Z at rotation identity. The simulator is Z-up (pybullet), metres, and a `Pose2D` yaw of 0
looks along +X, counter-clockwise positive (forward = (cos yaw, sin yaw)).

    sim (x, y, z) = (hx, -hz, hy)          habitat (x, y, z) = (sx, sz, -sy)

A habitat rotation is a unit quaternion [x, y, z, w] about +Y by phi; its forward -Z turns to
(-sin phi, 0, -cos phi), which is sim (-sin phi, cos phi): yaw = phi + pi/2.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

# Rows map a habitat (Y-up) column vector to the simulator's (Z-up) frame.
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
Z_UP_TO_Y_UP = Y_UP_TO_Z_UP.T  # a rotation: its inverse is its transpose (winding is kept)


def position_to_sim(position: Sequence[float]) -> tuple[float, float, float]:
    hx, hy, hz = (float(v) for v in position)
    return (hx, -hz, hy)


def position_to_habitat(position: Sequence[float]) -> tuple[float, float, float]:
    sx, sy, sz = (float(v) for v in position)
    return (sx, sz, -sy)


def points_to_sim(points) -> np.ndarray:
    """(N, 3) habitat points -> the simulator's frame (a mesh's vertices)."""
    return np.asarray(points, dtype=np.float64) @ Y_UP_TO_Z_UP.T


def points_to_habitat(points) -> np.ndarray:
    """(N, 3) simulator points -> habitat's (glTF's) Y-up frame."""
    return np.asarray(points, dtype=np.float64) @ Z_UP_TO_Y_UP.T


def heading_about_y(quaternion_xyzw: Sequence[float]) -> float:
    """The rotation about +Y (radians) of a habitat quaternion [x, y, z, w]; any tilt is
    dropped (an agent's start rotation is a pure heading)."""
    x, y, z, w = _unit(quaternion_xyzw)
    # The image of the agent's forward (-Z) under the rotation, projected on the floor (X, Z).
    fx = -(2.0 * (x * z + w * y))
    fz = -(1.0 - 2.0 * (x * x + y * y))
    return math.atan2(-fx, -fz)


def pitch_down_deg(quaternion_xyzw: Sequence[float]) -> float:
    """How far (degrees) a habitat camera rotation looks below the horizon (negative: above);
    the simulator's `CameraConfig.pitch_deg` has the same sign."""
    x, y, z, w = _unit(quaternion_xyzw)
    up = -(2.0 * (y * z - w * x))  # the rotated forward (-Z)'s Y (up) component
    return math.degrees(-math.asin(max(-1.0, min(1.0, up))))


def yaw_to_sim(quaternion_xyzw: Sequence[float]) -> float:
    """A habitat start rotation -> the simulator's `Pose2D.yaw`, wrapped to (-pi, pi]."""
    return _wrap(heading_about_y(quaternion_xyzw) + math.pi / 2.0)


def yaw_to_habitat(yaw: float) -> list[float]:
    """The simulator's yaw -> habitat's quaternion [x, y, z, w] about +Y."""
    phi = _wrap(yaw - math.pi / 2.0)
    return [0.0, math.sin(phi / 2.0), 0.0, math.cos(phi / 2.0)]


def _unit(quaternion_xyzw: Sequence[float]) -> tuple[float, float, float, float]:
    x, y, z, w = (float(v) for v in quaternion_xyzw)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(norm) or norm < 1e-9:
        raise ValueError(f"not a rotation quaternion: {list(quaternion_xyzw)}")
    return x / norm, y / norm, z / norm, w / norm


def _wrap(angle: float) -> float:
    wrapped = math.atan2(math.sin(angle), math.cos(angle))
    return math.pi if wrapped == -math.pi else wrapped
