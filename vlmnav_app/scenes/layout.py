"""Walls from room rectangles: the helper behind the generator and the hand-made apartments.

Rooms are axis-aligned rectangles whose edges run along wall centre lines. Every room edge
becomes wall; collinear edges merge into one wall, so a wall shared by two rooms is built once.
A door is asked for as "between room A and room B" (optionally at a given point along their
shared edge) and lands as an opening in the wall that carries that edge.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

Bounds = tuple[float, float, float, float]
_EPS = 1e-6


@dataclass(frozen=True)
class DoorRequest:
    a: str  # room id
    b: str  # room id
    width: float = 0.9
    at: float | None = None  # centre of the opening along the shared edge; None = its middle


def _key(value: float) -> float:
    return round(value, 4)


def shared_edge(a: Bounds, b: Bounds) -> tuple[str, float, float, float] | None:
    """("x", x, y0, y1) for a vertical shared edge, ("y", y, x0, x1) for a horizontal one."""
    ax0, ay0, ax1, ay1 = a
    bx0, by0, bx1, by1 = b
    for x in {ax1, ax0} & {bx0, bx1}:
        if (abs(x - ax1) < _EPS and abs(x - bx0) < _EPS) or (abs(x - ax0) < _EPS and abs(x - bx1) < _EPS):
            lo, hi = max(ay0, by0), min(ay1, by1)
            if hi - lo > _EPS:
                return ("x", x, lo, hi)
    for y in {ay1, ay0} & {by0, by1}:
        if (abs(y - ay1) < _EPS and abs(y - by0) < _EPS) or (abs(y - ay0) < _EPS and abs(y - by1) < _EPS):
            lo, hi = max(ax0, bx0), min(ax1, bx1)
            if hi - lo > _EPS:
                return ("y", y, lo, hi)
    return None


def _merge(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    merged: list[tuple[float, float]] = []
    for lo, hi in sorted(intervals):
        if merged and lo <= merged[-1][1] + _EPS:
            merged[-1] = (merged[-1][0], max(merged[-1][1], hi))
        else:
            merged.append((lo, hi))
    return merged


def wall_segments(rooms: Sequence[Bounds]) -> list[tuple[str, float, float, float]]:
    """Maximal wall segments along every room edge, as (axis, coordinate, lo, hi)."""
    lines: dict[tuple[str, float], list[tuple[float, float]]] = {}
    for x0, y0, x1, y1 in rooms:
        for x in (x0, x1):
            lines.setdefault(("x", _key(x)), []).append((y0, y1))
        for y in (y0, y1):
            lines.setdefault(("y", _key(y)), []).append((x0, x1))
    segments = []
    for (axis, coordinate), intervals in sorted(lines.items()):
        for lo, hi in _merge(intervals):
            segments.append((axis, coordinate, lo, hi))
    return segments


def build_walls(
    rooms: Sequence[dict[str, Any]],
    doors: Sequence[DoorRequest],
    material: dict[str, Any] | None = None,
    thickness: float = 0.1,
    height: float = 2.5,
) -> list[dict[str, Any]]:
    """Scene-file wall dicts for `rooms` (dicts with "id" and "bounds") with the requested doors."""
    bounds = {room["id"]: tuple(room["bounds"]) for room in rooms}
    segments = wall_segments(list(bounds.values()))
    openings: dict[int, list[dict[str, float]]] = {i: [] for i in range(len(segments))}
    for door in doors:
        edge = shared_edge(bounds[door.a], bounds[door.b])
        if edge is None:
            raise ValueError(f"rooms {door.a!r} and {door.b!r} share no wall")
        axis, coordinate, lo, hi = edge
        center = (lo + hi) / 2 if door.at is None else door.at
        start, end = center - door.width / 2, center + door.width / 2
        if start < lo - _EPS or end > hi + _EPS:
            raise ValueError(f"door {door.a}-{door.b} at {center} does not fit their shared edge {lo}..{hi}")
        for i, (s_axis, s_coord, s_lo, s_hi) in enumerate(segments):
            if s_axis == axis and abs(s_coord - coordinate) < 1e-3 and s_lo - _EPS <= start and end <= s_hi + _EPS:
                openings[i].append({"offset": round(start - s_lo, 4), "width": round(door.width, 4)})
                break
    walls = []
    for i, (axis, coordinate, lo, hi) in enumerate(segments):
        ends = ([coordinate, lo], [coordinate, hi]) if axis == "x" else ([lo, coordinate], [hi, coordinate])
        wall: dict[str, Any] = {"start": ends[0], "end": ends[1], "thickness": thickness, "height": height}
        if material is not None:
            wall["material"] = material
        wall["doors"] = sorted(openings[i], key=lambda d: d["offset"])
        walls.append(wall)
    return walls
