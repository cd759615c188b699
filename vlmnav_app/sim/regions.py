"""Success regions: where the agent may stop and be credited with reaching an object.

For one object instance the region is every navigable cell whose centre is within
`success_distance_m` of the object's floor footprint (the union of its parts' footprints, at
any height) and from which the object is visible: a ray from the camera's height above the
cell to some point of the object hits that object first (walls and other objects block it).
This is Habitat's rule (within 1 m and able to see it) evaluated on every cell instead of a few
precomputed view points. A category's region is the union over its instances.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from vlmnav_app.defaults import SUCCESS_DISTANCE_M
from vlmnav_app.scenes.parts import Part

from .footprint import Footprints
from .occupancy import OccupancyGrid
from .world import PybulletWorld


@dataclass(frozen=True)
class RegionConfig:
    success_distance_m: float = SUCCESS_DISTANCE_M  # GOAT-Bench's 1 m; the paper's ObjectNav text says 1.2 m
    eye_height_m: float = 1.5  # the camera's height: visibility is judged from there
    max_targets: int = 32  # points of the object the rays aim at


class SuccessRegions:
    """Success regions of a scene's objects, computed on demand and cached."""

    def __init__(self, world: PybulletWorld, grid: OccupancyGrid, config: RegionConfig | None = None):
        self.world, self.grid = world, grid
        self.config = config or RegionConfig()
        self._parts_by_owner: dict[str, list[Part]] = {}
        for part in world.parts:
            self._parts_by_owner.setdefault(part.owner, []).append(part)
        self._cache: dict[str, np.ndarray] = {}

    def instance_ids(self, category: str | None = None) -> list[str]:
        """Scene objects (not floors or walls), optionally of one category."""
        return [
            owner
            for owner, parts in self._parts_by_owner.items()
            if parts[0].category not in ("floor", "wall") and (category is None or parts[0].category == category)
        ]

    def instance(self, instance_id: str) -> np.ndarray:
        """(H, W) bool success region of one object instance."""
        if instance_id not in self._cache:
            if instance_id not in self._parts_by_owner:
                raise KeyError(instance_id)
            self._cache[instance_id] = self._compute(instance_id)
        return self._cache[instance_id]

    def union(self, instance_ids: Iterable[str]) -> np.ndarray:
        region = np.zeros(self.grid.shape, bool)
        for instance_id in instance_ids:
            region |= self.instance(instance_id)
        return region

    def footprint_distance(self, instance_id: str, x: float, y: float) -> float:
        """Straight-line metres from (x, y) to the object's floor footprint (the distance the
        success region is measured from; 0 on or over it)."""
        footprint = Footprints.from_parts(self._parts_by_owner[instance_id])
        distance, _ = footprint.obstacle_distance(np.array([[x, y]], float))
        return max(0.0, float(distance[0]))

    def category(self, category: str) -> np.ndarray:
        return self.union(self.instance_ids(category))

    # ------------------------------------------------------------------ internals
    def _compute(self, instance_id: str) -> np.ndarray:
        parts = self._parts_by_owner[instance_id]
        near = self._near_cells(parts)
        rows, cols = np.nonzero(near)
        visible = self._visible(instance_id, parts, rows, cols)
        region = np.zeros(self.grid.shape, bool)
        region[rows[visible], cols[visible]] = True
        return region

    def _near_cells(self, parts: Sequence[Part]) -> np.ndarray:
        """Navigable cells within the success distance of the object's floor footprint."""
        footprint = Footprints.from_parts(parts)
        xs, ys = self.grid.cell_centers()
        reach = self.config.success_distance_m
        corners = [np.asarray(p.position[:2]) for p in parts]
        extent = max(max(p.size[0], p.size[1]) for p in parts)
        lo = np.min(corners, axis=0) - extent - reach
        hi = np.max(corners, axis=0) + extent + reach
        window = self.grid.free & (xs >= lo[0]) & (xs <= hi[0]) & (ys >= lo[1]) & (ys <= hi[1])
        near = np.zeros(self.grid.shape, bool)
        rows, cols = np.nonzero(window)
        if len(rows):
            distance, _ = footprint.obstacle_distance(np.stack([xs[rows, cols], ys[rows, cols]], axis=1))
            near[rows[distance <= reach], cols[distance <= reach]] = True
        return near

    def _visible(self, instance_id: str, parts: Sequence[Part], rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """For each cell, whether some ray from the eye reaches the object first. Rays go in
        rounds, one target point per round, only for the cells not yet known to see it."""
        body = self.world.body_of_owner[instance_id]
        targets = target_points(parts, self.config.max_targets)
        x, y = self.grid.cell_to_world(rows, cols)
        eyes = np.stack([x, y, np.full(len(rows), self.config.eye_height_m)], axis=1)
        visible = np.zeros(len(rows), bool)
        for target in targets:
            todo = np.nonzero(~visible)[0]
            if not len(todo):
                break
            starts = eyes[todo]
            # aim a little past the point, so a point on a surface is still reached
            ends = starts + (target - starts) * 1.05
            hits = self.world.cast_rays(starts, ends)
            visible[todo[hits.body == body]] = True
        return visible


def target_points(parts: Sequence[Part], limit: int) -> np.ndarray:
    """Points inside the object for the visibility rays: each part's centre first (largest
    parts first, at most half the budget), then points at 60 % of each part's half extents
    towards its corners."""
    if any(p.shape == "mesh" for p in parts):
        return mesh_target_points(parts, limit)
    ordered = sorted(parts, key=lambda p: -p.size[0] * p.size[1] * p.size[2])
    centres = [np.asarray(p.position, float) for p in ordered]
    corners = []
    for p in ordered:
        c, s = np.cos(p.yaw), np.sin(p.yaw)
        hx, hy, hz = (0.6 * v / 2 for v in p.size)
        if p.shape == "sphere":
            hz = hx
        for sz in (1, -1):
            for sx, sy in ((1, 1), (-1, -1), (1, -1), (-1, 1)):
                lx, ly = sx * hx, sy * hy
                corners.append(np.asarray(p.position) + np.array([c * lx - s * ly, s * lx + c * ly, sz * hz]))
    centres = centres[: max(1, limit // 2)]
    return np.array(centres + corners[: max(0, limit - len(centres))])


def mesh_target_points(parts: Sequence[Part], limit: int) -> np.ndarray:
    """A mesh object's points for the visibility rays: centroids of its triangles drawn by area
    (a fixed draw: the same points every time), the largest triangle's first. Its box's centre
    may be air (between a chair's legs); its surface never is."""
    triangles = np.concatenate([p.mesh.soup.positions for p in parts if p.shape == "mesh"]).astype(float)
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    areas = np.linalg.norm(np.cross(b - a, c - a), axis=1) / 2
    centroids = triangles.mean(axis=1)
    usable = np.nonzero(areas > 0)[0]
    if len(usable) <= limit:
        return centroids[usable[np.argsort(-areas[usable])]] if len(usable) else centroids[:limit]
    weights = areas[usable] / areas[usable].sum()
    picked = np.random.default_rng(0).choice(usable, size=limit - 1, replace=False, p=weights)
    return np.vstack([centroids[np.argmax(areas)][None], centroids[picked]])
