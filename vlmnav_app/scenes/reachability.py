"""Where the agent can go, from the scene description alone (numpy + scipy, no pybullet).

Walls (split at their door openings) and object footprints are rasterised on a grid, the free
floor is shrunk by the agent's radius, and a flood fill from the first room says which rooms
and objects the agent can reach. This is the validator's view; the simulator builds its own
occupancy from the rendered geometry (`vlmnav_app.sim.occupancy`), which agrees up to a cell.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .geometry import Grid, object_footprint, part_footprint
from .parts import wall_parts
from .schema import Scene


@dataclass(frozen=True)
class ReachabilitySettings:
    cell_m: float = 0.05  # grid resolution
    agent_radius_m: float = 0.17  # the agent is a cylinder of this radius (REFERENCE.md)
    agent_height_m: float = 1.5  # wall parts above this (door lintels) do not block
    approach_distance_m: float = 1.0  # an object must have reachable floor this close to it


@dataclass
class FreeSpace:
    grid: Grid
    floor: np.ndarray  # bool (rows, cols): inside some room, not wall, not furniture
    navigable: np.ndarray  # floor cells the agent's centre may occupy (inflated by its radius)
    reachable: np.ndarray  # navigable cells connected to the first room's largest free region


def free_space(scene: Scene, settings: ReachabilitySettings = ReachabilitySettings()) -> FreeSpace:
    grid = Grid(scene.bounds(), settings.cell_m)
    floor = np.zeros(grid.shape, dtype=bool)
    for room in scene.rooms:
        grid.fill_bounds(floor, room.bounds, True)
    blocked = np.zeros(grid.shape, dtype=bool)
    for part in wall_parts(scene):
        if part.position[2] - part.size[2] / 2 < settings.agent_height_m:
            grid.fill_polygon(blocked, part_footprint(part))
    for obj in scene.objects:
        grid.fill_polygon(blocked, object_footprint(obj))
    floor &= ~blocked
    # Distance from each floor cell centre to the nearest blocked cell's centre; half a cell is
    # added back because the obstacle's edge lies between the two centres.
    clearance = (ndimage.distance_transform_edt(floor) - 0.5) * settings.cell_m
    navigable = floor & (clearance >= settings.agent_radius_m)
    reachable = _component_from(grid, navigable, scene.rooms[0].bounds)
    return FreeSpace(grid=grid, floor=floor, navigable=navigable, reachable=reachable)


def _component_from(grid: Grid, navigable: np.ndarray, bounds) -> np.ndarray:
    """The connected navigable region with the most cells inside `bounds` (the first room)."""
    labels, count = ndimage.label(navigable)
    if count == 0:
        return np.zeros_like(navigable)
    in_room = np.zeros_like(navigable)
    grid.fill_bounds(in_room, bounds, True)
    counts = np.bincount(labels[in_room & navigable], minlength=count + 1)
    counts[0] = 0
    if counts.max() == 0:
        return np.zeros_like(navigable)
    return labels == int(counts.argmax())


def room_is_reachable(space: FreeSpace, bounds) -> bool:
    mask = np.zeros_like(space.reachable)
    space.grid.fill_bounds(mask, bounds, True)
    return bool((mask & space.reachable).any())


def distance_to_reachable(space: FreeSpace) -> np.ndarray:
    """Metres from each cell centre to the nearest reachable cell centre."""
    if not space.reachable.any():
        return np.full(space.reachable.shape, np.inf)
    return ndimage.distance_transform_edt(~space.reachable) * space.grid.cell


def object_approach_distance(space: FreeSpace, footprint: np.ndarray, to_reachable: np.ndarray) -> float:
    """Shortest distance from the footprint to reachable floor (metres, up to a cell)."""
    mask = np.zeros(space.grid.shape, dtype=bool)
    space.grid.fill_polygon(mask, footprint)
    center = footprint.mean(axis=0)
    i, j = space.grid.cell_of(float(center[0]), float(center[1]))
    if 0 <= i < mask.shape[0] and 0 <= j < mask.shape[1]:
        mask[i, j] = True
    if not mask.any():
        return float("inf")
    # The footprint's cells are blocked, so the value is measured from the footprint's inner
    # cell centres; subtract half a cell to refer to its edge.
    return float(to_reachable[mask].min() - space.grid.cell / 2)
