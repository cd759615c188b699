"""Navigability (paper section 3.1): which directions are free, and how far.

Input: one `Observation` (depth, intrinsics, cam_to_world, pose; instance mask for floor-seg).
Output: `Navigability` - for each of `num_directions` bearings theta (+ = left of the heading),
the free distance r, plus the floor mask and the rays, for the console's pipeline view.

Three modes (settings.NavigabilityMode):

- "ray": the paper's public code. A pixel is floor if its back-projected height is within
  `floor_height_tolerance` of (floor - `floor_offset`). For each theta, march along the image line
  from the agent's foot pixel toward the pixel of the floor point 2 m away (and on to the image
  border); the obstacle is the first window of 4 samples holding at most 2 floor pixels, and r is
  the horizontal distance of that pixel's back-projected point. One-pixel rays ignore the body.
- "floor-seg": as "ray", but the floor mask is the instance mask's "floor" category and r comes
  from the obstacle pixel's ray meeting the floor plane (no depth at all).
- "footprint" (default): a top-down grid in the agent's frame. A cell is free when its floor
  point is seen as floor, or it is in the camera's near blind zone (unseen cells nearer than what
  the camera sees along their bearing: below the image's bottom edge; the rays of "ray" start
  there too), or it is unseen but within `unseen_free_radius_m` of the agent (beside the body,
  where no pixel looks; without this the body's first centimetres would block every turn beyond
  ~40 deg). Cells holding obstacle points (non-floor points lower than the agent) are never free;
  other unseen space is not free. r is how far the agent's centre can go along theta while
  keeping `agent_radius + clearance_margin` from every non-free cell (a start already closer
  than that may move as long as it does not get closer): that is `r_safe`, and r = r_safe + the
  clearance is what a ray would measure. Proposed moves are min(2/3 r, r_safe, 1.7 m), so they
  collide almost never (measured in docs/METHOD.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np

from vlmnav_app.types import Observation

from . import geometry
from .settings import NavigabilitySettings


@dataclass(frozen=True)
class TopDownGrid:
    """The footprint mode's grid in the agent's ego frame (x forward, y left): cell [i, j] has
    its centre at (x_min + (i + 0.5) cell, y_min + (j + 0.5) cell)."""

    x_min: float
    y_min: float
    cell: float
    free: np.ndarray  # (nx, ny) bool
    obstacle: np.ndarray  # (nx, ny) bool
    clearance: np.ndarray  # (nx, ny) float32, metres to the nearest non-free cell

    def image(self, pixels_per_cell: int = 2) -> np.ndarray:
        """RGB top-down view, forward up and left to the left: free light, obstacles red,
        unseen dark, the agent's cell blue."""
        rgb = np.full(self.free.shape + (3,), 40, np.uint8)
        rgb[self.free] = (220, 220, 220)
        rgb[self.obstacle] = (200, 40, 40)
        i0, j0 = int(-self.x_min / self.cell), int(-self.y_min / self.cell)
        rgb[max(i0 - 1, 0) : i0 + 2, max(j0 - 1, 0) : j0 + 2] = (40, 80, 255)
        view = rgb[::-1, ::-1]  # rows: far forward first; columns: left first
        return np.ascontiguousarray(np.repeat(np.repeat(view, pixels_per_cell, 0), pixels_per_cell, 1))


@dataclass(frozen=True)
class Navigability:
    """Free distance per direction; NaN where the direction is unusable (its floor point 2 m away
    is out of view).

    r has the paper's meaning in every mode: how far along theta the first obstacle is (what the
    explored map paints with and the proposer clips to 2/3). r_safe is how far the agent's centre
    can go without its body touching anything: r itself for "ray" / "floor-seg" (they cannot
    tell), the body-aware distance for "footprint", whose r is then r_safe plus the clearance
    kept (radius + margin) - the distance a ray would report in the same place."""

    mode: str
    thetas: np.ndarray  # (n,) radians, + = left, ascending
    r: np.ndarray  # (n,) metres
    usable: np.ndarray  # (n,) bool
    floor_mask: np.ndarray  # (H, W) bool
    ray_pixels: np.ndarray  # (n, 2, 2): (start, end) pixel (u, v) of each ray; NaN if unusable
    r_safe: np.ndarray | None = None  # (n,) metres; None means r
    grid: TopDownGrid | None = field(default=None, repr=False)

    @property
    def safe(self) -> np.ndarray:
        return self.r if self.r_safe is None else self.r_safe

    def usable_actions(self) -> list[tuple[float, float, float]]:
        """A_initial: (theta, r, r_safe) of the usable directions."""
        return [(float(t), float(r), float(s)) for t, r, s, ok in zip(self.thetas, self.r, self.safe, self.usable) if ok]


def compute_navigability(obs: Observation, settings: NavigabilitySettings, step: int = 0) -> Navigability:
    """Navigability of one observation. `step` seeds the optional depth corruption, so the same
    (settings, step, depth) always gives the same result."""
    depth = corrupt_depth(obs.depth, settings, seed=(settings.depth_noise_seed, step))
    thetas = direction_thetas(obs.intrinsics.hfov_rad, settings)
    probe_pixels, usable = probe_directions(obs, thetas, settings)
    if settings.mode == "floor-seg":
        floor = floor_mask_from_segmentation(obs.instance_mask, obs.instance_categories)
    else:
        floor = floor_mask_from_depth(depth, obs, settings)
    start = geometry.foot_pixel(obs.pose, obs.intrinsics, obs.cam_to_world)
    grid, r_safe = None, None
    if settings.mode == "footprint":
        grid = footprint_grid(depth, obs, settings, floor)
        r_safe = np.where(usable, footprint_distances(grid, thetas, settings), np.nan)
        r = r_safe + settings.agent_radius + settings.clearance_margin
    else:
        r = ray_distances(obs, depth, floor, start, probe_pixels, usable, settings)
    r = np.where(usable, r, np.nan)
    ends, _ = geometry.floor_point_pixel(obs.pose, thetas, np.nan_to_num(r), obs.intrinsics, obs.cam_to_world)
    ray_pixels = np.stack([np.broadcast_to(start, ends.shape), ends], axis=1)
    ray_pixels[~usable] = np.nan
    return Navigability(settings.mode, thetas, r, usable, floor, ray_pixels, r_safe, grid)


def direction_thetas(hfov_rad: float, settings: NavigabilitySettings) -> np.ndarray:
    span = settings.direction_span * hfov_rad / 2.0
    return np.linspace(-span, span, settings.num_directions)


def probe_directions(obs: Observation, thetas: np.ndarray, settings: NavigabilitySettings):
    """Pixels of the floor points `probe_distance_m` away, and which of them are in view."""
    pixels, in_front = geometry.floor_point_pixel(
        obs.pose, thetas, settings.probe_distance_m, obs.intrinsics, obs.cam_to_world
    )
    k = obs.intrinsics
    return pixels, in_front & geometry.inside_image(pixels, k.width, k.height)


def corrupt_depth(depth: np.ndarray, settings: NavigabilitySettings, seed) -> np.ndarray:
    """Optional additive Gaussian noise (metres) and dropout (pixels set to NaN), seeded."""
    if settings.depth_noise_std <= 0.0 and settings.depth_dropout <= 0.0:
        return depth
    rng = np.random.default_rng(list(np.atleast_1d(seed)))
    noisy = np.asarray(depth, dtype=np.float32).copy()
    if settings.depth_noise_std > 0.0:
        noisy += rng.normal(0.0, settings.depth_noise_std, size=noisy.shape).astype(np.float32)
        noisy[noisy <= 0.0] = np.nan
    if settings.depth_dropout > 0.0:
        noisy[rng.random(noisy.shape) < settings.depth_dropout] = np.nan
    return noisy


def floor_band(settings: NavigabilitySettings) -> tuple[float, float]:
    """Heights that count as floor: the paper's band, capped for "footprint"."""
    centre = geometry.FLOOR_Z - settings.floor_offset
    low, high = centre - settings.floor_height_tolerance, centre + settings.floor_height_tolerance
    if settings.mode == "footprint":
        high = min(high, geometry.FLOOR_Z + settings.footprint_floor_max_height)
    return low, high


def floor_mask_from_depth(depth: np.ndarray, obs: Observation, settings: NavigabilitySettings) -> np.ndarray:
    z = geometry.heights(depth, obs.intrinsics, obs.cam_to_world)
    low, high = floor_band(settings)
    with np.errstate(invalid="ignore"):
        return (z > low) & (z < high)


def floor_mask_from_segmentation(instance_mask: np.ndarray, categories) -> np.ndarray:
    floor_ids = [int(i) for i, name in categories.items() if name == "floor"]
    return np.isin(instance_mask, floor_ids)


# ---------------------------------------------------------------- "ray" and "floor-seg"


def ray_distances(
    obs: Observation,
    depth: np.ndarray,
    floor: np.ndarray,
    start: np.ndarray,
    probe_pixels: np.ndarray,
    usable: np.ndarray,
    settings: NavigabilitySettings,
) -> np.ndarray:
    """r of every usable direction ("ray": all directions at once, `_ray_distances_at_once`;
    "floor-seg": one by one). A direction whose ray misses the image becomes unusable."""
    if settings.mode == "ray":
        return _ray_distances_at_once(obs, depth, floor, start, probe_pixels, usable, settings)
    return _ray_distances_one_by_one(obs, depth, floor, start, probe_pixels, usable, settings)


def _ray_distances_one_by_one(obs, depth, floor, start, probe_pixels, usable, settings) -> np.ndarray:
    """The ray of each usable direction in turn: `line_samples`, `first_obstacle_sample`,
    `sample_distance`."""
    height, width = floor.shape
    r = np.full(len(probe_pixels), np.nan)
    for index in np.flatnonzero(usable):
        samples = line_samples(start, probe_pixels[index], width, height)
        if samples is None:
            usable[index] = False
            continue
        stop = first_obstacle_sample(floor[samples[:, 1], samples[:, 0]], settings)
        if stop is None:
            r[index] = 0.0
            continue
        r[index] = sample_distance(obs, depth, samples, stop, settings)
    return r


def _ray_distances_at_once(obs, depth, floor, start, probe_pixels, usable, settings) -> np.ndarray:
    """`_ray_distances_one_by_one` for the depth rays of all usable directions in one pass over
    a (directions, samples) array: the same samples from the same float operations, the same
    window counts (integers) and the same point arithmetic, so the same r, bit for bit
    (tests/method/test_navigability.py); 4 -> ~1 ms a step at 512x288."""
    height, width = floor.shape
    r = np.full(len(probe_pixels), np.nan)
    indices = np.flatnonzero(usable)
    if not len(indices):
        return r
    start = np.asarray(start, float)
    direction = np.asarray(probe_pixels, float)[indices] - start  # line_samples' `through - start`
    if (np.abs(direction) < 1e-12).any():  # an axis-parallel ray: the one-by-one way decides
        return _ray_distances_one_by_one(obs, depth, floor, start, probe_pixels, usable, settings)
    # line_samples: where each ray enters and leaves the image
    s_enter, s_exit = np.zeros(len(indices)), np.full(len(indices), np.inf)
    for axis, size in ((0, width), (1, height)):
        d, p = direction[:, axis], start[axis]
        s0, s1 = (0.0 - p) / d, (size - 1 - p) / d
        s_enter, s_exit = np.maximum(s_enter, np.minimum(s0, s1)), np.minimum(s_exit, np.maximum(s0, s1))
    misses = s_enter > s_exit
    usable[indices[misses]] = False
    keep = ~misses
    indices, direction, s_enter, s_exit = indices[keep], direction[keep], s_enter[keep], s_exit[keep]
    if not len(indices):
        return r
    per_pixel = 1.0 / np.maximum(np.abs(direction[:, 0]), np.abs(direction[:, 1]))
    count = ((s_exit - s_enter) / per_pixel).astype(np.int64) + 1  # int() of a positive float
    steps = np.arange(int(count.max()))
    valid = steps[None, :] < count[:, None]
    s = s_enter[:, None] + per_pixel[:, None] * steps[None, :]
    u = np.rint(start[0] + s * direction[:, 0:1]).astype(np.int64)
    v = np.rint(start[1] + s * direction[:, 1:2]).astype(np.int64)
    np.clip(u, 0, width - 1, out=u)
    np.clip(v, 0, height - 1, out=v)
    u[~valid], v[~valid] = 0, 0  # past a ray's end: never read as samples
    # first_obstacle_sample: windows of `window` samples holding at most max_floor_in_window floor pixels
    is_floor = floor[v, u] & valid
    w = settings.window
    sums = np.zeros((len(indices), is_floor.shape[1] + 1), np.int64)
    np.cumsum(is_floor, axis=1, out=sums[:, 1:])
    window_count = sums[:, w:] - sums[:, :-w]  # (n, samples - w + 1): the window starting at each sample
    window_ok = steps[None, : window_count.shape[1]] < (count - w + 1)[:, None]
    hit = (window_count <= settings.max_floor_in_window) & window_ok
    any_hit = hit.any(axis=1)
    first_hit = np.where(any_hit, hit.argmax(axis=1), count - 1) if hit.shape[1] else count - 1
    stop = np.where(count < w, count - 1, first_hit)
    zero = ~is_floor[:, 0] | (any_hit & (count >= w) & (first_hit < settings.min_free_samples))
    # sample_distance: back from the stop to the nearest sample with a finite, positive depth
    z = depth[v, u]
    with np.errstate(invalid="ignore"):
        good = np.isfinite(z) & (z > 0.0) & (steps[None, :] <= stop[:, None])
    last_good = np.where(good.any(axis=1), good.shape[1] - 1 - good[:, ::-1].argmax(axis=1), -1)
    k, pose = obs.intrinsics, obs.pose
    rotation, translation = obs.cam_to_world[:3, :3], obs.cam_to_world[:3, 3]
    for row, index in enumerate(indices):
        if zero[row]:
            r[index] = 0.0
            continue
        at = last_good[row]
        if at < 0:
            r[index] = 0.0
            continue
        pu, pv, pz = u[row, at], v[row, at], float(z[row, at])
        ray = np.array([(pu - k.cx) / k.fx, (pv - k.cy) / k.fy, 1.0])
        point = rotation @ (ray * pz) + translation
        r[index] = float(math.hypot(point[0] - pose.x, point[1] - pose.y))
    return r


def line_samples(start: np.ndarray, through: np.ndarray, width: int, height: int) -> np.ndarray | None:
    """Integer pixels (n, 2) along the ray from `start` through `through`, from where it enters
    the image to where it leaves, one per pixel step; None if it misses the image."""
    direction = through - start
    s_enter, s_exit = 0.0, math.inf
    for axis, size in ((0, width), (1, height)):
        d, p = direction[axis], start[axis]
        if abs(d) < 1e-12:
            if not 0.0 <= p <= size - 1:
                return None
            continue
        s0, s1 = (0.0 - p) / d, (size - 1 - p) / d
        s_enter, s_exit = max(s_enter, min(s0, s1)), min(s_exit, max(s0, s1))
    if s_enter > s_exit:
        return None
    per_pixel = 1.0 / max(abs(direction[0]), abs(direction[1]))
    count = int((s_exit - s_enter) / per_pixel) + 1
    s = s_enter + per_pixel * np.arange(count)
    points = start + s[:, None] * direction
    samples = np.rint(points).astype(np.int64)
    samples[:, 0] = np.clip(samples[:, 0], 0, width - 1)
    samples[:, 1] = np.clip(samples[:, 1], 0, height - 1)
    return samples


def first_obstacle_sample(is_floor: np.ndarray, settings: NavigabilitySettings) -> int | None:
    """Index of the sample where the ray stops (the last sample if none); None means r = 0
    (the first sample is not floor, or the obstacle is within `min_free_samples`)."""
    if len(is_floor) == 0 or not is_floor[0]:
        return None
    w = settings.window
    if len(is_floor) < w:
        return len(is_floor) - 1
    counts = np.convolve(is_floor.astype(np.int32), np.ones(w, np.int32), mode="valid")
    hits = np.flatnonzero(counts <= settings.max_floor_in_window)
    if len(hits) == 0:
        return len(is_floor) - 1
    if hits[0] < settings.min_free_samples:
        return None
    return int(hits[0])


def sample_distance(obs: Observation, depth: np.ndarray, samples: np.ndarray, stop: int, settings) -> float:
    """Horizontal distance from the agent to the point seen at samples[stop]; walks back to the
    nearest sample with a usable point (finite depth, or a ray that meets the floor)."""
    pose = obs.pose
    for index in range(stop, -1, -1):
        u, v = samples[index]
        if settings.mode == "floor-seg":
            point, hits = geometry.pixel_to_floor(np.array([u, v], float), obs.intrinsics, obs.cam_to_world)
            if not bool(hits):
                continue
        else:
            z = float(depth[v, u])
            if not math.isfinite(z) or z <= 0.0:
                continue
            ray = np.array([(u - obs.intrinsics.cx) / obs.intrinsics.fx, (v - obs.intrinsics.cy) / obs.intrinsics.fy, 1.0])
            point = obs.cam_to_world[:3, :3] @ (ray * z) + obs.cam_to_world[:3, 3]
        return float(math.hypot(point[0] - pose.x, point[1] - pose.y))
    return 0.0


# ---------------------------------------------------------------- "footprint"


def pixel_stride(width: int, settings: NavigabilitySettings) -> int:
    return settings.pixel_stride or max(1, math.ceil(width / 320))


@dataclass(frozen=True)
class _GridLayout:
    """What never changes for one camera mounting: the grid, where each cell's floor point
    appears in the image, and which cells the camera cannot see but lies between the agent and
    what it sees (the near blind zone)."""

    x_min: float
    y_min: float
    nx: int
    ny: int
    cell: float
    pixel_index: np.ndarray  # (nx, ny) int64: flat pixel index of the cell's floor point, -1 if out of view
    blind: np.ndarray  # (nx, ny) bool
    own: np.ndarray  # (nx, ny) bool: the agent's own disc, grown by the clearance


def _grid_layout(obs: Observation, settings: NavigabilitySettings) -> _GridLayout:
    to_ego = geometry.camera_to_ego(obs.pose, obs.cam_to_world)
    key = (
        obs.intrinsics,
        tuple(np.round(to_ego[:3, :4], 6).ravel()),
        settings.grid_cell_m,
        settings.max_range_m,
        settings.behind_m,
        settings.agent_radius,
        settings.clearance_margin,
        settings.bearing_bin_deg,
        settings.unseen_free_radius_m,
    )
    return _cached_layout(key)


@lru_cache(maxsize=8)
def _cached_layout(key) -> _GridLayout:
    intrinsics, to_ego_flat, cell, max_range, behind, radius, margin, bin_deg, side_free = key
    reach = max_range + radius + margin + 2 * cell
    x_min, y_min = -behind, -reach
    nx, ny = int(math.ceil((reach - x_min) / cell)), int(math.ceil(2 * reach / cell))
    x = x_min + (np.arange(nx) + 0.5) * cell
    y = y_min + (np.arange(ny) + 0.5) * cell
    xx, yy = np.meshgrid(x, y, indexing="ij")
    rho = np.hypot(xx, yy)

    ego_to_cam_pose = np.eye(4)
    ego_to_cam_pose[:3, :4] = np.array(to_ego_flat).reshape(3, 4)
    # Treat the ego frame as "world" (agent at the origin, yaw 0) to project cell centres.
    points = np.stack([xx, yy, np.zeros_like(xx)], axis=-1)
    pixels, in_front = geometry.world_to_pixel(points, intrinsics, ego_to_cam_pose)
    u, v = np.rint(pixels[..., 0]), np.rint(pixels[..., 1])
    visible = in_front & (u >= 0) & (u <= intrinsics.width - 1) & (v >= 0) & (v <= intrinsics.height - 1)
    pixel_index = np.where(visible, v * intrinsics.width + u, -1).astype(np.int64)

    bin_rad = math.radians(bin_deg)
    bins = np.floor((np.arctan2(yy, xx) + math.pi) / bin_rad).astype(np.int64)
    near_visible = np.full(int(bins.max()) + 1, -np.inf)
    seen_near = np.full(near_visible.shape, np.inf)
    np.minimum.at(seen_near, bins[visible], rho[visible])
    near_visible[np.isfinite(seen_near)] = seen_near[np.isfinite(seen_near)]
    blind = ~visible & ((rho < near_visible[bins]) | (rho < side_free))
    own = rho < radius + margin + 2 * cell
    for array in (pixel_index, blind, own):
        array.setflags(write=False)
    return _GridLayout(x_min, y_min, nx, ny, cell, pixel_index, blind, own)


def footprint_grid(depth: np.ndarray, obs: Observation, settings: NavigabilitySettings, floor: np.ndarray) -> TopDownGrid:
    """The free / obstacle / clearance grid. A cell is observed floor when the pixel showing its
    floor point is a floor pixel (exact: no sampling gaps far away); an obstacle when a non-floor
    point lower than the agent falls in it; blind when the camera cannot see it but it lies
    nearer than what the camera sees along its bearing (below the image's bottom edge)."""
    layout = _grid_layout(obs, settings)
    nx, ny, cell = layout.nx, layout.ny, layout.cell
    observed = np.zeros((nx, ny), bool)
    in_view = layout.pixel_index >= 0
    observed[in_view] = floor.ravel()[layout.pixel_index[in_view]]

    stride = pixel_stride(obs.intrinsics.width, settings)
    to_ego = geometry.camera_to_ego(obs.pose, obs.cam_to_world)
    coefficients = geometry.ray_coefficients(obs.intrinsics, stride, to_ego)  # (3, h, w)
    z_cam = np.asarray(depth[::stride, ::stride], dtype=np.float32)
    low, high = floor_band(settings)
    with np.errstate(invalid="ignore", over="ignore"):
        z = coefficients[2] * z_cam + np.float32(to_ego[2, 3])
        # NaN/inf depth gives NaN/inf heights, which fail these comparisons
        obstacle_pixels = (z < settings.agent_height) & ~((z > low) & (z < high)) & np.isfinite(z_cam)
        depth_o = z_cam[obstacle_pixels]
        x = coefficients[0][obstacle_pixels] * depth_o + np.float32(to_ego[0, 3])
        y = coefficients[1][obstacle_pixels] * depth_o + np.float32(to_ego[1, 3])
    i = np.floor((x - layout.x_min) / cell).astype(np.int64)
    j = np.floor((y - layout.y_min) / cell).astype(np.int64)
    inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
    counts = np.bincount(i[inside] * ny + j[inside], minlength=nx * ny).reshape(nx, ny)
    obstacle = counts >= settings.obstacle_min_points

    free = (observed | layout.blind | layout.own) & ~obstacle
    free[0, :] = free[-1, :] = free[:, 0] = free[:, -1] = False  # outside the grid is unseen
    distance = cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, 5)
    clearance = np.maximum(distance * cell - cell / 2.0, 0.0).astype(np.float32)
    return TopDownGrid(layout.x_min, layout.y_min, cell, free, obstacle, clearance)


def footprint_distances(grid: TopDownGrid, thetas: np.ndarray, settings: NavigabilitySettings) -> np.ndarray:
    step = grid.cell / 2.0
    t = np.arange(0.0, settings.max_range_m + step / 2, step)
    x = t[None, :] * np.cos(thetas)[:, None]
    y = t[None, :] * np.sin(thetas)[:, None]
    i = np.clip(np.floor((x - grid.x_min) / grid.cell).astype(np.int64), 0, grid.free.shape[0] - 1)
    j = np.clip(np.floor((y - grid.y_min) / grid.cell).astype(np.int64), 0, grid.free.shape[1] - 1)
    clearance = grid.clearance[i, j]  # (n_theta, n_t)
    # Needed clearance: the body's radius plus margin; a start already closer than that (touching
    # a wall) may move while it does not get closer than the best clearance reached so far, so
    # the relaxed threshold ends as soon as the path has moved clear.
    tolerance = grid.cell
    best_so_far = np.maximum.accumulate(clearance, axis=1)
    needed = np.maximum(np.minimum(settings.agent_radius + settings.clearance_margin, best_so_far - tolerance), grid.cell / 2.0)
    blocked = clearance < needed
    blocked[:, 0] = False
    first = np.where(blocked.any(axis=1), blocked.argmax(axis=1), len(t))
    return t[np.maximum(first - 1, 0)]
