"""The mesh raster's obstacle distance against the exact distance (issue 24).

A surface anywhere inside its 0.025 m cell must read at its own distance, not at its marked
cell's near edge (which was 0 to 1 cell short): walls at sub-cell offsets, a box, a corner and
a 45-degree wall, read bilinearly at points 0.1-1.0 m away, against the exact 2D distance to
their footprints' segments.
"""

from __future__ import annotations

import numpy as np
import pytest

from vlmnav_app.sim.mesh_raster import RASTER_CELL_M, build_raster

CELL = RASTER_CELL_M
# The anchor is the triangles' lowest x and y, so the raster's cell centres sit at
# 0.0125 + k * CELL on both axes (build_raster: triangles' minimum - PAD_M + half a cell).
ANCHOR = ((0.0, 0.0), (0.0, 0.02))
CENTRE_X = 3.0 + CELL / 2  # a cell centre
CENTRE_Y = 2.0 + CELL / 2
OFFSETS = (0.0, 0.3, 0.5, 0.7, 0.99)  # of a cell, from a cell centre


def _quad(p0, p1, z0: float = 0.0, z1: float = 2.5) -> list:
    """A vertical quad over the segment p0-p1 (two triangles)."""
    a, b = (p0[0], p0[1], z0), (p1[0], p1[1], z0)
    c, d = (p1[0], p1[1], z1), (p0[0], p0[1], z1)
    return [[a, b, c], [a, c, d]]


def _box(lo, hi, z0: float = 0.0, z1: float = 0.8) -> list:
    """A closed axis-aligned box's 12 triangles."""
    (x0, y0), (x1, y1) = lo, hi
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    tris = []
    for k in range(4):
        tris += _quad(corners[k], corners[(k + 1) % 4], z0, z1)
    for z in (z0, z1):
        a, b, c, d = ((x, y, z) for x, y in corners)
        tris += [[a, b, c], [a, c, d]]
    return tris


def _segments_of_box(lo, hi) -> list:
    (x0, y0), (x1, y1) = lo, hi
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    return [(corners[k], corners[(k + 1) % 4]) for k in range(4)]


def _exact(points: np.ndarray, segments) -> np.ndarray:
    """Exact distance from each point to the nearest of the segments."""
    best = np.full(len(points), np.inf)
    for p0, p1 in segments:
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        d = p1 - p0
        t = np.clip(((points - p0) @ d) / max(d @ d, 1e-18), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (p0 + t[:, None] * d), axis=1))
    return best


def _check(tris: list, segments: list, tolerance: float, outside_box=None, seed: int = 0) -> None:
    """Read the raster at random points 0.1-1.0 m from the segments (outside `outside_box`)
    and compare with the exact distance; a step along the gradient raises the value."""
    tris = np.asarray(_quad(*ANCHOR) + tris, float)
    segments = [ANCHOR, *segments]
    raster = build_raster(tris, 0.0, 1.5)
    lo, hi = tris[..., :2].reshape(-1, 2).min(axis=0), tris[..., :2].reshape(-1, 2).max(axis=0)
    rng = np.random.default_rng(seed)
    points = rng.uniform(lo - 1.0, hi + 1.0, size=(60_000, 2))
    exact = _exact(points, segments)
    keep = (exact >= 0.1) & (exact <= 1.0)
    if outside_box is not None:
        (x0, y0), (x1, y1) = outside_box
        keep &= ~((points[:, 0] > x0) & (points[:, 0] < x1) & (points[:, 1] > y0) & (points[:, 1] < y1))
    points, exact = points[keep], exact[keep]
    assert len(points) > 500
    value, grad = raster.obstacle_distance(points)
    error = value - exact
    worst = int(np.argmax(np.abs(error)))
    assert np.abs(error).max() < tolerance, (
        f"error {error[worst] * 1000:+.1f} mm at {points[worst]} (exact {exact[worst]:.4f} m)")
    # sliding's property: a (small) step along the reported gradient raises the value read back
    raised, _ = raster.obstacle_distance(points + 1e-4 * grad)
    assert np.all(raised > value)
    # on a surface, away from its ends (where the cells beyond the end are free), the value is
    # about zero (a surface on a cell's edge blends in the free neighbour's distance to the
    # points nearest it, up to half their spacing along the surface), and it is negative at
    # the centre of the cell a surface runs through
    on = np.array([np.add(p0, p1) / 2 for p0, p1 in segments[1:]], float)
    assert np.all(raster.obstacle_distance(on)[0] <= 0.1 * CELL)
    field = raster.obstacle
    cells = np.rint((on - field.origin) / field.cell).astype(int)
    assert np.all(raster.obstacle_distance(field.origin + cells * field.cell)[0] < 0)


@pytest.mark.parametrize("offset", OFFSETS)
def test_a_wall_reads_at_its_distance_at_any_offset_in_its_cell(offset):
    x = CENTRE_X + offset * CELL
    _check(_quad((x, 1.0), (x, 4.0)), [((x, 1.0), (x, 4.0))], tolerance=0.005)


@pytest.mark.parametrize("offset", OFFSETS)
def test_a_wall_along_x_reads_at_its_distance_at_any_offset_in_its_cell(offset):
    y = CENTRE_Y + offset * CELL
    _check(_quad((2.0, y), (5.0, y)), [((2.0, y), (5.0, y))], tolerance=0.005)


@pytest.mark.parametrize("offset", OFFSETS)
def test_a_box_reads_at_its_distance_at_any_offset_in_its_cell(offset):
    lo = (CENTRE_X + offset * CELL, CENTRE_Y + offset * CELL)
    hi = (lo[0] + 0.8 + 0.37 * CELL, lo[1] + 0.6 + 0.81 * CELL)  # the far sides at other offsets
    _check(_box(lo, hi), _segments_of_box(lo, hi), tolerance=0.005, outside_box=(lo, hi))


@pytest.mark.parametrize("offset", (0.2, 0.5, 0.85))
def test_a_corner_of_two_walls_reads_at_its_distance(offset):
    """An L of two walls meeting at a corner inside a cell: the inside of the L (a room's
    corner, the nearer of two planes) and the outside (round the corner)."""
    x, y = CENTRE_X + offset * CELL, CENTRE_Y + (1 - offset) * CELL
    walls = [((x, y), (x, y + 2.0)), ((x, y), (x + 2.0, y))]
    _check(_quad(*walls[0]) + _quad(*walls[1]), walls, tolerance=0.01)


@pytest.mark.parametrize("offset", (0.0, 0.35, 0.7))
def test_a_diagonal_wall_reads_at_its_distance(offset):
    start = (CENTRE_X + offset * CELL, CENTRE_Y + offset * 0.4 * CELL)
    end = (start[0] + 2.0, start[1] + 2.0)
    _check(_quad(start, end), [(start, end)], tolerance=0.01)
