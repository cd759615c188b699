"""Up axis and floor level: the file's frame -> the simulator's (Z-up, metres, floor at z = 0).

glTF says Y-up, but scans are not always stored that way. The up axis is the one the home's
large horizontal surfaces face: of the triangles whose normal lies along Y or Z, the axis with
the most area is the vertical one (floors, ceilings, table tops; walls split their area between
the two horizontal axes). Its sign is the file's (+Y or +Z up): a home stored upside down is
not turned over (nothing tells a floor slab's underside from a ceiling reliably). `up="y"` or
`up="z"` overrides the guess. Y-up converts with `habitat_frame.Y_UP_TO_Z_UP` (the one
conversion: sim (x, y, z) = (hx, -hz, hy)); Z-up is kept as it is.

The floor level is the lowest height holding at least `FLOOR_SHARE` of the largest height's
upward-facing area (a multi-storey home gets its ground floor); the home is shifted so that it
lies at z = 0, where the agent stands.
"""

from __future__ import annotations

import numpy as np

from ...errors import SceneError
from ..habitat_frame import Y_UP_TO_Z_UP

UP_CHOICES = ("y", "z")
HORIZONTAL_COS = 0.95  # |normal . axis| above this: a horizontal surface
UPWARD_COS = 0.9  # normal . up above this: a floor-like surface (7 % slope at most... 25 deg)
LEVEL_BIN_M = 0.05
FLOOR_SHARE = 0.25


def face_normals(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (F, 3) and areas (F,) of the triangles (winding: counter-clockwise out)."""
    a, b, c = positions[:, 0].astype(float), positions[:, 1].astype(float), positions[:, 2].astype(float)
    cross = np.cross(b - a, c - a)
    norm = np.linalg.norm(cross, axis=1)
    return cross / np.maximum(norm, 1e-12)[:, None], norm / 2.0


def detect_up(positions: np.ndarray) -> str:
    """"y" or "z": which file axis points up (the module docstring says how)."""
    normals, areas = face_normals(positions)
    best, best_area = "y", -1.0
    for name, k in (("y", 1), ("z", 2)):
        facing = np.abs(normals[:, k]) > HORIZONTAL_COS
        area = float(areas[facing].sum())
        if area > best_area:
            best, best_area = name, area
    return best


def rotation_to_sim(up: str) -> np.ndarray:
    """The 3x3 rotation taking file coordinates to the simulator's Z-up frame."""
    if up == "y":
        return Y_UP_TO_Z_UP
    if up == "z":
        return np.eye(3)
    raise ValueError(f"up must be one of {UP_CHOICES}, not {up!r}")


def floor_level(positions: np.ndarray, source: str, min_area_m2: float) -> float:
    """Height (simulator frame) of the lowest floor: see the module docstring."""
    normals, areas = face_normals(positions)
    upward = normals[:, 2] > UPWARD_COS
    if not upward.any() or areas[upward].sum() < min_area_m2:
        raise SceneError(source, "floor", f"no floor found: under {min_area_m2:g} m^2 of upward-facing surface "
                         "(is the up axis right? try --up y or --up z)")
    heights = positions[upward].mean(axis=1)[:, 2]
    bins = np.floor(heights / LEVEL_BIN_M).astype(np.int64)
    lo = bins.min()
    area_per_bin = np.bincount(bins - lo, weights=areas[upward])
    floor_bin = int(np.nonzero(area_per_bin >= max(FLOOR_SHARE * area_per_bin.max(), min_area_m2))[0][0])
    if area_per_bin[floor_bin] < min_area_m2:
        raise SceneError(source, "floor", "no floor found: no level holds enough upward-facing surface")
    in_bin = (bins - lo) == floor_bin
    return float(np.average(heights[in_bin], weights=areas[upward][in_bin]))


def frame_to_sim(positions: np.ndarray, up: str | None, source: str, min_area_m2: float) -> tuple[np.ndarray, str, float]:
    """(the 3x3 rotation file -> simulator, the up axis used, the floor's height after the
    rotation): a file point p lands at rotation @ p - (0, 0, floor)."""
    if up is not None and up not in UP_CHOICES:
        raise SceneError(source, "up", f"{up!r}; choose one of {', '.join(UP_CHOICES)}")
    chosen = up or detect_up(positions)
    rotation = rotation_to_sim(chosen)
    rotated = apply(positions, rotation, 0.0)
    return rotation, chosen, floor_level(rotated, source, min_area_m2)


def apply(points: np.ndarray, rotation: np.ndarray, floor: float) -> np.ndarray:
    """File points (..., 3) -> simulator points, float32."""
    flat = np.asarray(points, float).reshape(-1, 3) @ rotation.T
    flat[:, 2] -= floor
    return flat.reshape(np.shape(points)).astype(np.float32)
