"""The top-down explored map (paper section 3.1) and the exploration indicator e_i (section 3.2).

Each navigability ray paints "explored" out to min(0.8 r, 1.7 m) with a 0.6 m brush, at 1 cm
cells, as the public code. The map is a dict of square tiles created on demand, so it grows with
the scene in every direction and can neither overflow nor wrap (the code's fixed array does).

Painting is split in two so that `propose` stays free of side effects: `paint(...)` returns a
`MapPatch` for one step, `explored(..., patch)` reads the map as if the patch were applied, and
`apply(patch)` (called by the agent's `commit`) merges it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import cv2
import numpy as np

from vlmnav_app.types import Pose2D

from .settings import MapSettings

EXPLORED = np.uint8(1)
SEEN = np.uint8(2)  # seen navigable (drawn only)


def _flag_colours() -> np.ndarray:
    """The map's colour of every flag byte: explored grey over seen-navigable green over black."""
    colours = np.zeros((256, 3), np.uint8)
    values = np.arange(256)
    colours[(values & SEEN) > 0] = (40, 140, 60)
    colours[(values & EXPLORED) > 0] = (150, 150, 150)
    return colours


_FLAG_COLOUR_CHANNELS = tuple(np.ascontiguousarray(channel) for channel in _flag_colours().T)  # R, G, B


def _halved_colours() -> np.ndarray:
    """The colour of every 2x2 block of cells shrunk to one pixel, by the block's code (the
    colour bits of its top-left, top-right, bottom-left and bottom-right cells, two bits each):
    cv2's INTER_AREA shrink of the block itself, so the table gives its pixels exactly."""
    codes = np.arange(256)
    cells = np.stack([(codes >> shift) & 3 for shift in (0, 2, 4, 6)], axis=1)  # (256, 4)
    blocks = _flag_colours()[cells].reshape(256, 2, 2, 3)
    strip = np.ascontiguousarray(blocks.transpose(1, 0, 2, 3).reshape(2, 512, 3))  # the blocks side by side
    return cv2.resize(strip, (256, 1), interpolation=cv2.INTER_AREA)[0]


_HALVED_COLOUR_CHANNELS = tuple(np.ascontiguousarray(channel) for channel in _halved_colours().T)


def coloured(turned: np.ndarray, pixels: int) -> np.ndarray:
    """The (pixels, pixels, 3) RGB image of a window of flags already turned north up. A window
    of exactly twice the pixels (the default: 8 m of 1 cm cells in 400 pixels) is coloured a
    2x2 block at a time from a table: 0.7-0.9 ms of CPU against 1.9-4.5 for colouring 640,000
    cells into a 1.9 MB image to shrink it (the more when malloc maps that image afresh). Any
    other is coloured, then shrunk or grown."""
    if turned.shape == (2 * pixels, 2 * pixels):
        # a cell's other bits leave its colour; cv2 takes a number as a Scalar, which its stub leaves out
        bits = cv2.bitwise_and(turned, int(EXPLORED | SEEN))  # type: ignore[call-overload]
        code = bits[0::2, 0::2] | (bits[0::2, 1::2] << 2) | (bits[1::2, 0::2] << 4) | (bits[1::2, 1::2] << 6)
        return cv2.merge([cv2.LUT(code, channel) for channel in _HALVED_COLOUR_CHANNELS])
    full = cv2.merge([cv2.LUT(turned, channel) for channel in _FLAG_COLOUR_CHANNELS])
    return cv2.resize(full, (pixels, pixels), interpolation=cv2.INTER_AREA)


@dataclass(frozen=True)
class MapPatch:
    """Flags for the cells [i0, i0 + h) x [j0, j0 + w) (cell (i, j) covers x in
    [i cell, (i + 1) cell), y in [j cell, (j + 1) cell))."""

    i0: int
    j0: int
    flags: np.ndarray  # (h, w) uint8


class ExploredMap:
    def __init__(self, settings: MapSettings = MapSettings()):
        self.settings = settings
        self.cell = settings.cell_m
        self.tile = settings.tile_cells
        self._tiles: dict[tuple[int, int], np.ndarray] = {}

    # ------------------------------------------------------------------ painting

    def paint(self, pose: Pose2D, thetas: Sequence[float], r: Sequence[float]) -> MapPatch:
        """The patch that one step's rays paint: explored to min(0.8 r, 1.7 m), seen navigable
        to min(r - 0.5 m, seen_max_m)."""
        s = self.settings
        angles, ranges = np.asarray(thetas, float), np.asarray(r, float)
        keep = np.isfinite(ranges)
        angles, ranges = angles[keep], ranges[keep]
        explored_len = np.minimum(s.explore_fraction * ranges, s.explore_max_m)
        seen_len = np.clip(ranges - s.seen_offset_m, 0.0, s.seen_max_m)
        reach = max([s.explore_max_m, s.seen_max_m]) + s.brush_m / 2.0 + 2 * self.cell
        i0 = int(math.floor((pose.x - reach) / self.cell))
        j0 = int(math.floor((pose.y - reach) / self.cell))
        size = int(math.ceil(2 * reach / self.cell)) + 1
        flags = np.zeros((size, size), np.uint8)
        seen = np.zeros_like(flags)
        width = max(1, int(round(s.brush_m / self.cell)))
        origin = self._canvas_point(pose.x, pose.y, i0, j0)
        for theta, e_len, s_len in zip(angles, explored_len, seen_len):
            heading = pose.yaw + theta
            direction = (math.cos(heading), math.sin(heading))
            if s_len > 0:
                end = self._canvas_point(pose.x + s_len * direction[0], pose.y + s_len * direction[1], i0, j0)
                cv2.line(seen, origin, end, 1, width)
            if e_len > 0:
                end = self._canvas_point(pose.x + e_len * direction[0], pose.y + e_len * direction[1], i0, j0)
                cv2.line(flags, origin, end, 1, width)
        flags = flags * EXPLORED | seen * SEEN
        return MapPatch(i0, j0, flags)

    def _canvas_point(self, x: float, y: float, i0: int, j0: int) -> tuple[int, int]:
        # cv2 points are (column, row) = (j, i)
        return (int(math.floor(y / self.cell)) - j0, int(math.floor(x / self.cell)) - i0)

    def apply(self, patch: MapPatch) -> None:
        """Merge a patch into the map, creating tiles as needed."""
        h, w = patch.flags.shape
        for (ti, tj), (si, sj, ti0, tj0, hh, ww) in self._tile_spans(patch.i0, patch.j0, h, w):
            source = patch.flags[si : si + hh, sj : sj + ww]
            if not source.any():
                continue
            tile = self._tiles.get((ti, tj))
            if tile is None:
                tile = self._tiles[(ti, tj)] = np.zeros((self.tile, self.tile), np.uint8)
            tile[ti0 : ti0 + hh, tj0 : tj0 + ww] |= source

    def _tile_spans(self, i0: int, j0: int, h: int, w: int):
        """For a cell window, yield each overlapped tile key and the matching sub-windows:
        (source i, source j, tile i, tile j, height, width)."""
        t = self.tile
        for ti in range(i0 // t, (i0 + h - 1) // t + 1):
            for tj in range(j0 // t, (j0 + w - 1) // t + 1):
                ci0, cj0 = max(i0, ti * t), max(j0, tj * t)
                ci1, cj1 = min(i0 + h, (ti + 1) * t), min(j0 + w, (tj + 1) * t)
                yield (ti, tj), (ci0 - i0, cj0 - j0, ci0 - ti * t, cj0 - tj * t, ci1 - ci0, cj1 - cj0)

    def reset(self) -> None:
        self._tiles.clear()

    def copy_from(self, other: "ExploredMap") -> None:
        """This map becomes a copy of `other`'s cells (other is not changed; same cell size)."""
        if other.cell != self.cell or other.tile != self.tile:
            raise ValueError("copy_from needs maps with the same cell and tile size")
        self._tiles = {key: tile.copy() for key, tile in other._tiles.items()}

    # ------------------------------------------------------------------ reading

    def flags_at(self, xy: np.ndarray, patch: MapPatch | None = None) -> np.ndarray:
        """Flags of the cells holding the world points xy (..., 2)."""
        xy = np.asarray(xy, float)
        i = np.floor(xy[..., 0] / self.cell).astype(np.int64).ravel()
        j = np.floor(xy[..., 1] / self.cell).astype(np.int64).ravel()
        out = np.zeros(i.shape, np.uint8)
        t = self.tile
        tile_i, tile_j = i // t, j // t
        # One lookup per tile the points fall in (a step's probes touch a few tiles).
        for ti, tj in set(zip(tile_i.tolist(), tile_j.tolist())):
            tile = self._tiles.get((ti, tj))
            if tile is not None:
                inside = (tile_i == ti) & (tile_j == tj)
                out[inside] = tile[i[inside] % t, j[inside] % t]
        if patch is not None:
            pi, pj = i - patch.i0, j - patch.j0
            inside = (pi >= 0) & (pi < patch.flags.shape[0]) & (pj >= 0) & (pj < patch.flags.shape[1])
            out[inside] |= patch.flags[pi[inside], pj[inside]]
        return out.reshape(xy.shape[:-1])

    def explored(self, xy: np.ndarray, patch: MapPatch | None = None) -> np.ndarray:
        return (self.flags_at(xy, patch) & EXPLORED) > 0

    def probe_points(self, pose: Pose2D, theta: float, r: float) -> np.ndarray:
        """The 8 samples of the exploration probe: a cross of +-1, +-2 cm around the point at
        0.8 r along the action (the code's 4 + 4 cells)."""
        s = self.settings
        heading = pose.yaw + theta
        cx = pose.x + s.probe_fraction * r * math.cos(heading)
        cy = pose.y + s.probe_fraction * r * math.sin(heading)
        offsets = [o for d in s.probe_offsets_m for o in (d, -d)]
        points = [(cx + o, cy) for o in offsets] + [(cx, cy + o) for o in offsets]
        return np.array(points)

    def _probes(self, pose: Pose2D, thetas: Sequence[float], r: Sequence[float]) -> np.ndarray:
        """`probe_points` of every (theta, r) as one (n, 8, 2) array: the centres from the same
        float expressions, the offsets added by numpy (the same sums), without an array a probe."""
        s = self.settings
        centres = np.array([(pose.x + s.probe_fraction * float(d) * math.cos(pose.yaw + float(t)),
                             pose.y + s.probe_fraction * float(d) * math.sin(pose.yaw + float(t)))
                            for t, d in zip(thetas, r)], float).reshape(-1, 2)
        offsets = np.array([o for d in s.probe_offsets_m for o in (d, -d)], float)
        k = len(offsets)
        points = np.empty((len(centres), 2 * k, 2))
        points[:, :k, 0] = centres[:, :1] + offsets  # (cx + o, cy)
        points[:, :k, 1] = centres[:, 1:]
        points[:, k:, 0] = centres[:, :1]  # (cx, cy + o)
        points[:, k:, 1] = centres[:, 1:] + offsets
        return points

    def is_unexplored(self, pose: Pose2D, theta: float, r: float, patch: MapPatch | None = None) -> bool:
        """e_i = 1: fewer than probe_min_explored of the probe's samples are explored."""
        hits = int(self.explored(self.probe_points(pose, theta, r), patch).sum())
        return hits < self.settings.probe_min_explored

    def unexplored(self, pose: Pose2D, thetas: Sequence[float], r: Sequence[float], patch: MapPatch | None = None) -> list[bool]:
        """`is_unexplored` of each (theta, r), with one map lookup for all their probes."""
        if len(thetas) == 0:
            return []
        points = self._probes(pose, thetas, r)
        hits = self.explored(points, patch).sum(axis=1)
        return [bool(h < self.settings.probe_min_explored) for h in hits]

    def explored_area_m2(self) -> float:
        count = sum(int(np.count_nonzero(tile & EXPLORED)) for tile in self._tiles.values())
        return count * self.cell * self.cell

    def bounds(self) -> tuple[float, float, float, float] | None:
        """World (x_min, y_min, x_max, y_max) of the painted tiles, or None if empty."""
        if not self._tiles:
            return None
        keys = np.array(list(self._tiles))
        span = self.tile * self.cell
        return (
            float(keys[:, 0].min() * span),
            float(keys[:, 1].min() * span),
            float((keys[:, 0].max() + 1) * span),
            float((keys[:, 1].max() + 1) * span),
        )

    def painted_bounds(self, patch: MapPatch | None = None) -> tuple[float, float, float, float] | None:
        """World (x_min, y_min, x_max, y_max) of the painted cells themselves (with the patch),
        or None if nothing is painted: `bounds` is a whole tile (2.56 m) too generous."""
        boxes = [(ti * self.tile, tj * self.tile, tile) for (ti, tj), tile in self._tiles.items()]
        if patch is not None:
            boxes.append((patch.i0, patch.j0, patch.flags))
        spans = []
        for i0, j0, flags in boxes:
            rows, cols = np.flatnonzero(flags.any(axis=1)), np.flatnonzero(flags.any(axis=0))
            if rows.size:
                spans.append((i0 + rows[0], j0 + cols[0], i0 + rows[-1] + 1, j0 + cols[-1] + 1))
        if not spans:
            return None
        a = np.array(spans, float) * self.cell
        return float(a[:, 0].min()), float(a[:, 1].min()), float(a[:, 2].max()), float(a[:, 3].max())

    @property
    def tile_count(self) -> int:
        return len(self._tiles)

    # ------------------------------------------------------------------ rendering

    def window(self, i0: int, j0: int, h: int, w: int, patch: MapPatch | None = None) -> np.ndarray:
        """Dense flags for the cells [i0, i0 + h) x [j0, j0 + w)."""
        out = np.zeros((h, w), np.uint8)
        for key, (si, sj, ti0, tj0, hh, ww) in self._tile_spans(i0, j0, h, w):
            tile = self._tiles.get(key)
            if tile is not None:
                out[si : si + hh, sj : sj + ww] |= tile[ti0 : ti0 + hh, tj0 : tj0 + ww]
        if patch is not None:
            ph, pw = patch.flags.shape
            a0, b0 = max(i0, patch.i0), max(j0, patch.j0)
            a1, b1 = min(i0 + h, patch.i0 + ph), min(j0 + w, patch.j0 + pw)
            if a0 < a1 and b0 < b1:
                out[a0 - i0 : a1 - i0, b0 - j0 : b1 - j0] |= patch.flags[a0 - patch.i0 : a1 - patch.i0, b0 - patch.j0 : b1 - patch.j0]
        return out

    def render(
        self,
        center: tuple[float, float],
        size_m: float = 8.0,
        pixels: int = 400,
        *,
        patch: MapPatch | None = None,
        pose: Pose2D | None = None,
        path: Iterable[tuple[float, float]] = (),
        candidates: Iterable[tuple[int, float, float]] = (),
    ) -> np.ndarray:
        """RGB image (pixels x pixels) of the square window of side size_m around `center`,
        north (+y) up: explored grey, seen navigable green, unknown black; optional path (blue),
        agent (red dot + heading) and candidates as (number, world x, world y)."""
        half = size_m / 2.0
        i0 = int(math.floor((center[0] - half) / self.cell))
        j0 = int(math.floor((center[1] - half) / self.cell))
        n = int(math.ceil(size_m / self.cell))
        flags = self.window(i0, j0, n, n, patch)
        # rows are x, columns are y: transpose to rows = y, then flip so +y is up. The one-byte
        # flags are turned, then coloured by table lookups (`coloured`): colouring with boolean
        # masks and turning three bytes a cell took 20 ms of a replay step; numpy's turn of a
        # transposed view 0.6 ms against cv2's 0.1 (an 800x800 window, one thread).
        image = coloured(cv2.flip(cv2.transpose(flags), 0), pixels)
        scale = pixels / size_m
        x_min, y_max = i0 * self.cell, (j0 + n) * self.cell

        def to_px(x: float, y: float) -> tuple[int, int]:
            return (int(round((x - x_min) * scale)), int(round((y_max - y) * scale)))

        points = [to_px(x, y) for x, y in path]
        if len(points) >= 2:
            cv2.polylines(image, [np.array(points, np.int32)], False, (60, 120, 255), 2, cv2.LINE_AA)
        if pose is not None:
            for number, x, y in candidates:
                end = to_px(x, y)
                cv2.line(image, to_px(pose.x, pose.y), end, (255, 0, 0), 1, cv2.LINE_AA)
                cv2.circle(image, end, 7, (255, 255, 255), -1, cv2.LINE_AA)
                cv2.putText(image, str(number), (end[0] - 4, end[1] + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1, cv2.LINE_AA)
            centre = to_px(pose.x, pose.y)
            tip = to_px(pose.x + 0.4 * math.cos(pose.yaw), pose.y + 0.4 * math.sin(pose.yaw))
            cv2.line(image, centre, tip, (255, 60, 60), 2, cv2.LINE_AA)
            cv2.circle(image, centre, max(2, int(0.17 * scale)), (255, 60, 60), -1, cv2.LINE_AA)
        return image
