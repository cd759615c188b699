"""The ceiling: drawn into the no-hit pixels of every render, not built as a body.

Scenes have walls and floors but no ceiling, so above the walls every render showed white
void, which no indoor photograph (and no VLM's training data) contains. A ceiling slab would
need lighting (TinyRenderer's made one gloomy) and would hide the scene in the human's top-down
3D view. Instead: in an enclosed apartment whose walls all reach height H, a camera ray that
leaves the camera upwards and hits no body is exactly a ray that meets the plane z = H before
it could reach any wall. So those pixels get

- depth: the analytic distance along the optical axis to the plane z = H (exact, not rendered);
- colour: `CeilingSettings.near_rgb` overhead, falling off gently with the horizontal distance
  of the ceiling point towards `far_rgb` (a room lit from inside is brighter near the camera);
- instance mask: -1, as before: the ceiling is no body (nothing collides with it, it is not in
  `instance_categories`). A mask value of -1 with finite depth is ceiling; with inf depth it is
  void (a ray going level or downwards into nothing, e.g. out of an open side of a scene).

H is the top of the highest wall part (`ceiling_height`). Rays that meet the plane beyond the
camera's far plane stay void. `PybulletWorld` applies this once to the output of every renderer
(gl, tiny, egl), so depth, navigability and the console all see the same ceiling.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from vlmnav_app.scenes.parts import Part
from vlmnav_app.types import CameraIntrinsics

NO_BODY = -1  # instance mask of ceiling and void pixels alike


@dataclass(frozen=True)
class CeilingSettings:
    """Colour of the drawn ceiling. Shaded walls render at about 160-196 of 255 (measured on the
    bundled scenes at pitch 0): overhead the ceiling is a little brighter than the lit walls, far
    away a little darker, so it reads as a surface meeting the walls at a corner, neither as
    white void (255) nor as gloom. Chosen by looking at three candidates side by side."""

    near_rgb: tuple[int, int, int] = (226, 224, 219)  # warm off-white, straight overhead
    far_rgb: tuple[int, int, int] = (190, 188, 184)  # what it tends to far away
    falloff_m: float = 3.5  # horizontal distance at which 63% of the way to far_rgb is reached


def ceiling_height(parts: Sequence[Part]) -> float | None:
    """Top of the highest wall part (metres), or None where the scene has no walls."""
    tops = [p.position[2] + p.size[2] / 2.0 for p in parts if p.category == "wall"]
    return max(tops) if tops else None


def apply_ceiling(
    rgb: np.ndarray,
    depth: np.ndarray,
    mask: np.ndarray,
    intrinsics: CameraIntrinsics,
    cam_to_world: np.ndarray,
    height: float,
    far: float,
    settings: CeilingSettings,
) -> np.ndarray:
    """Draw the ceiling into `rgb` and `depth` (in place) where `mask` is NO_BODY and the pixel's
    ray meets the plane z = `height` within `far`. Returns the (H, W) bool mask of those pixels."""
    void = mask == NO_BODY
    ceiling = np.zeros(mask.shape, bool)
    origin = cam_to_world[:3, 3]
    if not void.any() or origin[2] >= height:
        return ceiling
    # Flat indices, not np.nonzero's (row, column) pairs: the same pixels in the same order,
    # 40 against 700 us for a 512x288 frame (numpy's 2-D nonzero is slow), and flat writes.
    index = np.flatnonzero(void)
    v, u = np.divmod(index, mask.shape[1])
    # World direction of the camera-frame ray (x, y, 1) through each void pixel.
    x = (u - intrinsics.cx) / intrinsics.fx
    y = (v - intrinsics.cy) / intrinsics.fy
    rotation = cam_to_world[:3, :3]
    up = rotation[2, 0] * x + rotation[2, 1] * y + rotation[2, 2]
    rises = up > 1e-9
    t = np.full(up.shape, np.inf)
    t[rises] = (height - origin[2]) / up[rises]  # = depth along the optical axis (ray z = 1)
    hits = t <= far
    index, u, v, x, y, t = index[hits], u[hits], v[hits], x[hits], y[hits], t[hits]
    ceiling.reshape(-1)[index] = True
    _put(depth, index, v, u, t)
    dx = (rotation[0, 0] * x + rotation[0, 1] * y + rotation[0, 2]) * t
    dy = (rotation[1, 0] * x + rotation[1, 1] * y + rotation[1, 2]) * t
    _put(rgb, index, v, u, ceiling_colour(np.hypot(dx, dy), settings))
    return ceiling


def _put(image: np.ndarray, index: np.ndarray, v: np.ndarray, u: np.ndarray, values: np.ndarray) -> None:
    """image[v, u] = values, through a flat view where the image is C-contiguous (a renderer's
    output always is): a channel at a time, as numpy writes rows of 3 bytes slowly."""
    if not image.flags.c_contiguous:
        image[v, u] = values
    elif image.ndim == 2:
        image.reshape(-1)[index] = values
    else:
        flat, channels = image.reshape(-1), image.shape[2]
        for channel in range(channels):
            flat[channels * index + channel] = values[:, channel]


def ceiling_colour(distance_m: np.ndarray, settings: CeilingSettings) -> np.ndarray:
    """(N, 3) uint8 colours for ceiling points `distance_m` (horizontal) from the camera."""
    near = np.asarray(settings.near_rgb, float)
    far = np.asarray(settings.far_rgb, float)
    weight = 1.0 - np.exp(-np.asarray(distance_m, float) / settings.falloff_m)
    return np.rint(near + weight[:, None] * (far - near)).astype(np.uint8)
