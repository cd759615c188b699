"""Occupancy grid of a scene and geodesic distances on it.

A cell is navigable when the agent's cylinder centred on it overlaps nothing: the same
`Footprints.clearance` test that `motion.py` uses for moves, evaluated at the cell centres, so
obstacles are inflated by the agent's radius exactly.

Geodesics run Dijkstra on a 32-connected grid: every cell links to the cells at offsets
(dx, dy) with max(|dx|, |dy|) <= 3 and gcd = 1 (0, 18.4, 26.6, 33.7, 45 deg, ...), each link
costing its Euclidean length and allowed only when the straight segment stays on navigable
cells. The largest angular gap between link directions is 18.4 deg, so a path in open space is
at most 1 / cos(9.2 deg) - 1 = 1.3 % too long (8-connected: 8.2 %, 16-connected: 2.7 %);
see docs/SIMULATOR.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from vlmnav_app.scenes.parts import Part
from vlmnav_app.types import Pose2D

from .footprint import Footprints
from .motion import AgentConfig

DEFAULT_CELL_M = 0.05
NEIGHBOUR_REACH = 3  # link offsets up to 3 cells: 32-connected


def link_offsets(reach: int = NEIGHBOUR_REACH) -> list[tuple[int, int]]:
    """Grid offsets (di, dj) with max(|di|, |dj|) <= reach and gcd 1: the link directions."""
    return [
        (di, dj)
        for di in range(-reach, reach + 1)
        for dj in range(-reach, reach + 1)
        if (di or dj) and math.gcd(abs(di), abs(dj)) == 1
    ]


def segment_cells(di: int, dj: int) -> list[tuple[int, int]]:
    """Cells (relative to the start cell) whose square the segment from the start cell's centre
    to cell (di, dj)'s centre touches, corners included (no cutting between two diagonal
    neighbours)."""
    cells: set[tuple[int, int]] = set()
    eps = 1e-9
    for t in np.linspace(0.0, 1.0, 64 * max(abs(di), abs(dj)) + 1):
        fi, fj = t * di, t * dj
        rows = {math.floor(fi + 0.5 - eps), math.floor(fi + 0.5 + eps)}
        cols = {math.floor(fj + 0.5 - eps), math.floor(fj + 0.5 + eps)}
        cells.update((r, c) for r in rows for c in cols)
    return sorted(cells)


class OccupancyGrid:
    """Navigable cells of a scene for an agent of the given cylinder.

    `free[row, col]`; row index follows y, column index follows x; cell (row, col) has its
    centre at (x0 + (col + 0.5) * cell, y0 + (row + 0.5) * cell).
    """

    def __init__(self, parts: Sequence[Part], agent: AgentConfig | None = None, cell_m: float = DEFAULT_CELL_M,
                 clearance: np.ndarray | None = None):
        """`clearance`: this grid's clearance as computed before (the scene-map cache), else computed."""
        self.agent = agent or AgentConfig()
        self.cell = float(cell_m)
        self.footprints = Footprints.from_parts(
            parts, z_min=self.agent.ground_clearance_m, z_max=self.agent.height_m
        )
        x0, y0, x1, y1 = self.footprints.bounds()
        self.origin = (x0, y0)
        self.cols = max(1, int(math.ceil((x1 - x0) / self.cell)))
        self.rows = max(1, int(math.ceil((y1 - y0) / self.cell)))
        xs = x0 + (np.arange(self.cols) + 0.5) * self.cell
        ys = y0 + (np.arange(self.rows) + 0.5) * self.cell
        if clearance is not None and clearance.shape == (self.rows, self.cols):
            self.clearance = clearance
        else:
            self.clearance = self.footprints.clearance_grid(xs, ys, self.agent.radius_m)
        self.free = self.clearance >= 0.0

    # ------------------------------------------------------------ coordinates
    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    def world_to_cell(self, x, y):
        """(row, col) of the cell containing (x, y); arrays in, arrays out. May be off-grid."""
        col = np.floor((np.asarray(x, float) - self.origin[0]) / self.cell).astype(int)
        row = np.floor((np.asarray(y, float) - self.origin[1]) / self.cell).astype(int)
        return row, col

    def cell_to_world(self, row, col):
        """Centre (x, y) of cell (row, col)."""
        x = self.origin[0] + (np.asarray(col, float) + 0.5) * self.cell
        y = self.origin[1] + (np.asarray(row, float) + 0.5) * self.cell
        return x, y

    def inside(self, row, col):
        row, col = np.asarray(row), np.asarray(col)
        return (row >= 0) & (row < self.rows) & (col >= 0) & (col < self.cols)

    def is_navigable(self, x: float, y: float) -> bool:
        row, col = self.world_to_cell(x, y)
        return bool(self.inside(row, col) and self.free[row, col])

    def cell_centers(self) -> tuple[np.ndarray, np.ndarray]:
        """(H, W) arrays of cell-centre x and y."""
        return self.cell_to_world(*np.indices(self.shape))

    # ---------------------------------------------------------------- graph
    @cached_property
    def _node_of_cell(self) -> np.ndarray:
        index = np.full(self.shape, -1, dtype=np.int64)
        index[self.free] = np.arange(int(self.free.sum()))
        return index

    @cached_property
    def graph(self) -> csr_matrix:
        """Sparse symmetric graph over the free cells, one link per allowed offset, weight = the
        link's length in metres. Built straight in CSR form (row = node, links in offset order)."""
        node = self._node_of_cell
        free_rows, free_cols = np.nonzero(self.free)
        offsets = link_offsets()
        targets = np.full((len(free_rows), len(offsets)), -1, dtype=np.int64)
        lengths = np.array([self.cell * math.hypot(di, dj) for di, dj in offsets])
        for k, (di, dj) in enumerate(offsets):
            allowed = self._link_allowed(di, dj)[free_rows, free_cols]
            rows, cols = free_rows[allowed] + di, free_cols[allowed] + dj
            targets[allowed, k] = node[rows, cols]
        valid = targets >= 0
        indptr = np.concatenate([[0], np.cumsum(valid.sum(axis=1))])
        weights = np.broadcast_to(lengths, targets.shape)[valid]
        n = len(free_rows)
        return csr_matrix((weights, targets[valid], indptr), shape=(n, n))

    def _link_allowed(self, di: int, dj: int) -> np.ndarray:
        """ok[r, c]: the segment from cell (r, c) to (r + di, c + dj) stays on free cells."""
        h, w = self.shape
        ok = np.zeros(self.shape, bool)
        r0, r1 = max(0, -di), min(h, h - di)
        c0, c1 = max(0, -dj), min(w, w - dj)
        if r1 <= r0 or c1 <= c0:
            return ok
        window = np.ones((r1 - r0, c1 - c0), bool)
        for si, sj in segment_cells(di, dj):
            window &= self.free[r0 + si : r1 + si, c0 + sj : c1 + sj]
        ok[r0:r1, c0:c1] = window
        return ok

    @cached_property
    def components(self) -> np.ndarray:
        """(H, W) connected-component label of each free cell, -1 for blocked cells."""
        labels = np.full(self.shape, -1, dtype=np.int64)
        if self.free.any():
            _, comp = connected_components(self.graph, directed=True, connection="weak")
            labels[self.free] = comp
        return labels

    # ------------------------------------------------------------- geodesics
    def distance_field(self, goal_cells: np.ndarray, initial: np.ndarray | None = None) -> np.ndarray:
        """(H, W) geodesic distance (m) from every cell to the nearest goal cell; inf where
        unreachable or blocked. `goal_cells` is an (H, W) bool mask (blocked cells ignored);
        `initial` (H, W), optional, is a distance already owed at each goal cell."""
        goal = np.asarray(goal_cells, bool) & self.free
        field = np.full(self.shape, np.inf)
        sources = self._node_of_cell[goal]
        if not len(sources):
            return field
        # The graph holds both directions of every link, so `directed=True` is exact and
        # spares scipy a transpose.
        if initial is None or not np.any(initial[goal]):
            dist = dijkstra(self.graph, directed=True, indices=sources, min_only=True)
        else:  # a virtual source node linked to each goal cell by its initial distance
            g, n = self.graph, self.graph.shape[0]
            owed = np.maximum(np.asarray(initial, float)[goal], 1e-9)  # 0 would drop the link
            augmented = csr_matrix(
                (
                    np.concatenate([g.data, owed]),
                    np.concatenate([g.indices, sources]),
                    np.concatenate([g.indptr, [g.indptr[-1] + len(sources)]]),
                ),
                shape=(n + 1, n + 1),
            )
            dist = dijkstra(augmented, directed=True, indices=n)[:n]
        field[self.free] = dist
        return field

    def field_at(self, field: np.ndarray, x: float, y: float) -> float:
        """Geodesic distance from (x, y) read from a distance field: bilinear between the four
        surrounding cell centres when all are navigable, else the best neighbouring cell plus
        the straight distance to its centre."""
        fx = (x - self.origin[0]) / self.cell - 0.5
        fy = (y - self.origin[1]) / self.cell - 0.5
        c0, r0 = int(math.floor(fx)), int(math.floor(fy))
        if 0 <= r0 < self.rows - 1 and 0 <= c0 < self.cols - 1:
            corners = field[r0 : r0 + 2, c0 : c0 + 2]
            if np.isfinite(corners).all():
                tx, ty = fx - c0, fy - r0
                top = corners[0, 0] * (1 - tx) + corners[0, 1] * tx
                bottom = corners[1, 0] * (1 - tx) + corners[1, 1] * tx
                return float(top * (1 - ty) + bottom * ty)
        row, col = self.world_to_cell(x, y)
        best = math.inf
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                r, c = int(row) + dr, int(col) + dc
                if 0 <= r < self.rows and 0 <= c < self.cols and math.isfinite(field[r, c]):
                    cx, cy = self.cell_to_world(r, c)
                    straight = math.hypot(float(cx) - x, float(cy) - y)
                    if straight <= 1.5 * self.cell:
                        best = min(best, float(field[r, c]) + straight)
        return best

    def point_field(self, x: float, y: float) -> np.ndarray:
        """Distance field to the point (x, y): seeded at the navigable cells around it with
        their straight distances, so that no half-cell snapping error is added."""
        row, col = self.world_to_cell(x, y)
        goal = np.zeros(self.shape, bool)
        initial = np.zeros(self.shape)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                r, c = int(row) + dr, int(col) + dc
                if 0 <= r < self.rows and 0 <= c < self.cols and self.free[r, c]:
                    cx, cy = self.cell_to_world(r, c)
                    goal[r, c] = True
                    initial[r, c] = math.hypot(float(cx) - x, float(cy) - y)
        return self.distance_field(goal, initial)

    def geodesic_distance(self, a: tuple[float, float], b: tuple[float, float]) -> float:
        """Shortest navigable path length (m) between two navigable points; inf if none."""
        if not (self.is_navigable(*a) and self.is_navigable(*b)):
            return math.inf
        return self.field_at(self.point_field(*b), *a)

    # -------------------------------------------------------------- sampling
    def sample_pose(self, rng: np.random.Generator, mask: np.ndarray | None = None) -> Pose2D:
        """A navigable pose (cell centre, uniform yaw) drawn with `rng`, within `mask` if given."""
        allowed = self.free if mask is None else (self.free & mask)
        rows, cols = np.nonzero(allowed)
        if not len(rows):
            raise ValueError("no navigable cell to sample a pose from")
        i = int(rng.integers(len(rows)))
        x, y = self.cell_to_world(rows[i], cols[i])
        return Pose2D(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))


@dataclass
class GeodesicField:
    """Geodesic distance to a goal region (a set of navigable cells) on an occupancy grid."""

    grid: OccupancyGrid
    region: np.ndarray  # (H, W) bool
    field: np.ndarray  # (H, W) float, metres

    @classmethod
    def to_region(cls, grid: OccupancyGrid, region: np.ndarray) -> "GeodesicField":
        region = np.asarray(region, bool) & grid.free
        return cls(grid=grid, region=region, field=grid.distance_field(region))

    def distance(self, x: float, y: float) -> float:
        """Metres from (x, y) to the region along navigable space; 0 inside, inf if unreachable."""
        if self.in_region(x, y):
            return 0.0
        return self.grid.field_at(self.field, x, y)

    def in_region(self, x: float, y: float) -> bool:
        row, col = self.grid.world_to_cell(x, y)
        return bool(self.grid.inside(row, col) and self.region[row, col])

    @property
    def empty(self) -> bool:
        return not self.region.any()
