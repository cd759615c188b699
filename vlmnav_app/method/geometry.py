"""Camera geometry: depth -> points, floor point <-> pixel, polar action <-> world endpoint.

Frames (vlmnav_app.types): world metres, z up, floor z = 0; camera frame OpenCV (+x right,
+y down, +z forward); depth is z in the camera frame. The agent's ego frame used by navigability
has its origin at the agent's floor point, +x forward, +y left, +z up, so a bearing theta
(+ = left) is atan2(y, x).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from vlmnav_app.types import CameraIntrinsics, Pose2D

FLOOR_Z = 0.0


def camera_to_world(pose: Pose2D, height_m: float, pitch_down_rad: float) -> np.ndarray:
    """(4, 4) OpenCV camera -> world for a camera `height_m` above the agent, pitched down."""
    cp, sp = math.cos(pitch_down_rad), math.sin(pitch_down_rad)
    cy, sy = math.cos(pose.yaw), math.sin(pose.yaw)
    forward = np.array([cy * cp, sy * cp, -sp])
    right = np.array([sy, -cy, 0.0])
    down = np.cross(forward, right)
    transform = np.eye(4)
    transform[:3, 0], transform[:3, 1], transform[:3, 2] = right, down, forward
    transform[:3, 3] = (pose.x, pose.y, height_m)
    return transform


def ego_from_world(pose: Pose2D) -> np.ndarray:
    """(4, 4) world -> ego (agent floor point origin, x forward, y left, z up)."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    transform = np.eye(4)
    transform[:2, :2] = [[c, s], [-s, c]]
    transform[:2, 3] = -transform[:2, :2] @ np.array([pose.x, pose.y])
    return transform


def camera_to_ego(pose: Pose2D, cam_to_world: np.ndarray) -> np.ndarray:
    return ego_from_world(pose) @ cam_to_world


@lru_cache(maxsize=16)
def _pixel_rays(width: int, height: int, fx: float, fy: float, cx: float, cy: float, stride: int):
    """Camera-frame ray directions with z = 1 for every `stride`-th pixel: (h, w, 3) float32."""
    u = np.arange(0, width, stride, dtype=np.float32)
    v = np.arange(0, height, stride, dtype=np.float32)
    rays = np.empty((len(v), len(u), 3), dtype=np.float32)
    rays[..., 0] = ((u - cx) / fx)[None, :]
    rays[..., 1] = ((v - cy) / fy)[:, None]
    rays[..., 2] = 1.0
    rays.setflags(write=False)
    return rays


def pixel_rays(intrinsics: CameraIntrinsics, stride: int = 1) -> np.ndarray:
    k = intrinsics
    return _pixel_rays(k.width, k.height, k.fx, k.fy, k.cx, k.cy, int(stride))


@lru_cache(maxsize=16)
def _coefficients(intrinsics: CameraIntrinsics, stride: int, rotation: tuple[float, ...]) -> np.ndarray:
    """rays @ R^T for a rotation (cached: the camera's mounting, hence the rotation into the
    ego frame or the height row, is the same every step)."""
    matrix = np.array(rotation, dtype=np.float32).reshape(-1, 3)
    out = pixel_rays(intrinsics, stride) @ matrix.T
    out.setflags(write=False)
    return out


def _rotation_key(rows: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in np.round(np.asarray(rows, dtype=float), 9).ravel())


def ray_coefficients(intrinsics: CameraIntrinsics, stride: int, transform: np.ndarray) -> np.ndarray:
    """(3, h, w) planes c such that a pixel's point in `transform`'s frame is t + depth * c."""
    return _planes(intrinsics, int(stride), _rotation_key(transform[:3, :3]))


@lru_cache(maxsize=16)
def _planes(intrinsics: CameraIntrinsics, stride: int, rotation: tuple[float, ...]) -> np.ndarray:
    out = np.ascontiguousarray(np.moveaxis(_coefficients(intrinsics, stride, rotation), -1, 0))
    out.setflags(write=False)
    return out


def backproject(
    depth: np.ndarray, intrinsics: CameraIntrinsics, transform: np.ndarray, stride: int = 1
) -> np.ndarray:
    """Depth (H, W) -> points (h, w, 3) in the frame `transform` maps the camera to (e.g.
    cam_to_world or camera_to_ego), for every `stride`-th pixel. Non-finite depth gives
    non-finite points."""
    z = np.asarray(depth[::stride, ::stride], dtype=np.float32)
    coefficients = _coefficients(intrinsics, int(stride), _rotation_key(transform[:3, :3]))  # point = t + z c
    with np.errstate(invalid="ignore", over="ignore"):  # inf depth x 0 coefficient -> NaN
        return coefficients * z[..., None] + np.asarray(transform[:3, 3], dtype=np.float32)


def heights(depth: np.ndarray, intrinsics: CameraIntrinsics, cam_to_world: np.ndarray) -> np.ndarray:
    """World height z of every pixel's back-projected point (H, W); NaN/inf where depth is."""
    coefficient = _coefficients(intrinsics, 1, _rotation_key(cam_to_world[2:3, :3]))[..., 0]
    with np.errstate(invalid="ignore", over="ignore"):
        return coefficient * np.asarray(depth, dtype=np.float32) + np.float32(cam_to_world[2, 3])


def world_to_pixel(
    points: np.ndarray, intrinsics: CameraIntrinsics, cam_to_world: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World points (..., 3) -> (pixels (..., 2) as float (u, v), in_front (...) bool)."""
    points = np.asarray(points, dtype=float)
    rotation, origin = cam_to_world[:3, :3], cam_to_world[:3, 3]
    cam = (points - origin) @ rotation  # = R^T (p - t) per point
    z = cam[..., 2]
    in_front = z > 1e-6
    safe_z = np.where(in_front, z, 1.0)
    u = intrinsics.fx * cam[..., 0] / safe_z + intrinsics.cx
    v = intrinsics.fy * cam[..., 1] / safe_z + intrinsics.cy
    return np.stack([u, v], axis=-1), in_front


def pixel_to_floor(
    pixels: np.ndarray, intrinsics: CameraIntrinsics, cam_to_world: np.ndarray, floor_z: float = FLOOR_Z
) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (..., 2) (u, v) -> (world points (..., 3) where each pixel's ray meets the floor
    plane, hits (...) bool: False for rays that never reach the floor)."""
    pixels = np.asarray(pixels, dtype=float)
    ray_cam = np.stack(
        [
            (pixels[..., 0] - intrinsics.cx) / intrinsics.fx,
            (pixels[..., 1] - intrinsics.cy) / intrinsics.fy,
            np.ones(pixels.shape[:-1]),
        ],
        axis=-1,
    )
    ray_world = ray_cam @ cam_to_world[:3, :3].T
    origin = cam_to_world[:3, 3]
    dz = ray_world[..., 2]
    hits = dz < -1e-9
    scale = np.where(hits, (floor_z - origin[2]) / np.where(hits, dz, -1.0), np.nan)
    return origin + ray_world * scale[..., None], hits


def polar_to_world(pose: Pose2D, theta: float | np.ndarray, r: float | np.ndarray) -> np.ndarray:
    """Endpoint(s) (..., 2) of turning by theta (+ = left) and moving r from `pose`."""
    heading = pose.yaw + np.asarray(theta, dtype=float)
    r = np.asarray(r, dtype=float)
    return np.stack([pose.x + r * np.cos(heading), pose.y + r * np.sin(heading)], axis=-1)


def world_to_polar(pose: Pose2D, x: float, y: float) -> tuple[float, float]:
    """(theta, r) of the world point (x, y) seen from `pose`; theta wrapped to (-pi, pi]."""
    dx, dy = x - pose.x, y - pose.y
    return wrap_angle(math.atan2(dy, dx) - pose.yaw), math.hypot(dx, dy)


def wrap_angle(angle: float) -> float:
    """Wrap to (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def floor_point_pixel(
    pose: Pose2D,
    theta: float | np.ndarray,
    r: float | np.ndarray,
    intrinsics: CameraIntrinsics,
    cam_to_world: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Pixel(s) of the floor point(s) at (theta, r) from the agent, and whether in front."""
    xy = polar_to_world(pose, theta, r)
    points = np.concatenate([xy, np.full(xy.shape[:-1] + (1,), FLOOR_Z)], axis=-1)
    return world_to_pixel(points, intrinsics, cam_to_world)


def foot_pixel(pose: Pose2D, intrinsics: CameraIntrinsics, cam_to_world: np.ndarray) -> np.ndarray:
    """Where the agent's own floor point projects (usually below the image's bottom edge).

    With the camera straight above the foot point and pitched down less than 90 deg, the point
    is in front of the camera; if not (a level camera), the bottom centre of the image is used.
    """
    pixel, in_front = world_to_pixel(np.array([pose.x, pose.y, FLOOR_Z]), intrinsics, cam_to_world)
    if not bool(in_front) or not np.all(np.isfinite(pixel)):
        return np.array([intrinsics.width / 2.0, intrinsics.height * 1.5])
    return pixel


def pixel_bearing(
    pixel: tuple[float, float], pose: Pose2D, intrinsics: CameraIntrinsics, cam_to_world: np.ndarray
) -> float:
    """Bearing (radians, + = left, relative to the agent's heading) of the pixel's viewing ray."""
    u, v = pixel
    ray_cam = np.array([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, 1.0])
    ray_world = cam_to_world[:3, :3] @ ray_cam
    return wrap_angle(math.atan2(ray_world[1], ray_world[0]) - pose.yaw)


def inside_image(pixels: np.ndarray, width: int, height: int, border_fraction: float = 0.0) -> np.ndarray:
    """Whether pixels (..., 2) lie at least border_fraction * size away from every border."""
    pixels = np.asarray(pixels, dtype=float)
    mx, my = border_fraction * width, border_fraction * height
    u, v = pixels[..., 0], pixels[..., 1]
    return (u >= mx) & (u <= width - 1 - mx) & (v >= my) & (v <= height - 1 - my)
