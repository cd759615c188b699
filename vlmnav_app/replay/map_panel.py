"""The map panel of a video export: the whole episode's path on one north-up canvas.

Each step's stored map image is the explored map in an 8 m window centred on the agent (the
method's `render_map` default, which the replay writer uses), so a path longer than 4 m runs
off its edges. The panel instead fits the bounding box of every recorded pose (plus a margin),
pastes each step's stored window at its place as the episode goes on (the map only grows, so a
later window covers what an earlier one showed there) and draws the path so far and the agent
on top, in the panel's own scale. Only the poses and the stored images are used: nothing is
rendered from the scene, so a run replays the same after its scene changed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from .reader import ReplayEpisode, ReplayStep

STORED_WINDOW_M = 8.0  # the side of a stored map image (method/agents/base.py render_map's size_m)
MARGIN_M = 1.0  # around the path's bounding box
MIN_EXTENT_M = STORED_WINDOW_M  # a short path is shown at the stored images' own scale
PATH_RGB = (60, 120, 255)  # the stored map's path colour (method/explored_map.py)
AGENT_RGB = (255, 60, 60)
UNKNOWN_RGB = (0, 0, 0)  # the explored map's unknown cells


def _xy(value: Any) -> tuple[float, float] | None:
    if isinstance(value, (list, tuple)) and len(value) >= 2 and all(isinstance(v, (int, float)) for v in value[:2]):
        return float(value[0]), float(value[1])
    return None


def step_start(step: ReplayStep) -> tuple[float, float] | None:
    """Where the agent was when the step began (the pose it saw)."""
    outcome = step.event.get("outcome") or {}
    return _xy(step.event.get("pose_seen")) or _xy(outcome.get("pose_before"))


def step_end(step: ReplayStep) -> tuple[float, float] | None:
    return _xy((step.event.get("outcome") or {}).get("pose"))


def path_points(episode: ReplayEpisode, through: int | None = None) -> list[tuple[float, float]]:
    """The recorded path: each step's start, and the end of the last step taken (up to `through`)."""
    steps = episode.steps if through is None else episode.steps[: through + 1]
    points: list[tuple[float, float]] = []
    for step in steps:
        for point in (step_start(step), step_end(step)):
            if point is not None and (not points or points[-1] != point):
                points.append(point)
    return points


@dataclass(frozen=True)
class PanelGeometry:
    """World metres to panel pixels: x to the right, +y up."""

    x0: float  # world x at the panel's left edge
    y1: float  # world y at the panel's top edge
    scale: float  # pixels per metre
    size: int  # the panel is size x size pixels

    def to_px(self, x: float, y: float) -> tuple[float, float]:
        return (x - self.x0) * self.scale, (self.y1 - y) * self.scale


def panel_geometry(episode: ReplayEpisode, size: int) -> PanelGeometry:
    """A square that holds every recorded pose with MARGIN_M to spare, at least MIN_EXTENT_M wide."""
    points = path_points(episode) or [(0.0, 0.0)]
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    extent = max(MIN_EXTENT_M, max(xs) - min(xs) + 2 * MARGIN_M, max(ys) - min(ys) + 2 * MARGIN_M)
    cx, cy = (max(xs) + min(xs)) / 2, (max(ys) + min(ys)) / 2
    return PanelGeometry(cx - extent / 2, cy + extent / 2, size / extent, size)


class MapPanel:
    """The panel, step by step: `add(step)` pastes its stored window; `image(position)` draws."""

    def __init__(self, episode: ReplayEpisode, size: int):
        self.episode = episode
        self.geometry = panel_geometry(episode, size)
        self.canvas = Image.new("RGB", (size, size), UNKNOWN_RGB)
        # The path through each step, in pixels, made once (a frame per step would redo it: O(n^2)).
        self.points = [self.geometry.to_px(*p) for p in path_points(episode)]
        self.points_through = self._points_through(episode)

    @staticmethod
    def _points_through(episode: ReplayEpisode) -> list[int]:
        """How many of the path's points lie on the steps up to each step (as path_points counts)."""
        counts, last, count = [], None, 0
        for step in episode.steps:
            for point in (step_start(step), step_end(step)):
                if point is not None and point != last:
                    count, last = count + 1, point
            counts.append(count)
        return counts

    def add(self, step: ReplayStep) -> None:
        path, centre = step.images.get("map"), step_start(step)
        if path is None or centre is None:
            return  # a teleop move stores no map
        self.canvas.paste(*self._window(path, centre))

    def _window(self, path: Path, centre: tuple[float, float]) -> tuple[Image.Image, tuple[int, int]]:
        geometry = self.geometry
        side = max(1, round(STORED_WINDOW_M * geometry.scale))
        with Image.open(path) as stored:
            window = stored.convert("RGB").resize((side, side), Image.Resampling.BILINEAR)
        left, top = geometry.to_px(centre[0] - STORED_WINDOW_M / 2, centre[1] + STORED_WINDOW_M / 2)
        return window, (round(left), round(top))

    def image(self, position: int) -> Image.Image:
        """The canvas so far with the path through step `position` and the agent at its end."""
        panel = self.canvas.copy()
        draw = ImageDraw.Draw(panel)
        points = self.points[: self.points_through[position]]
        if len(points) >= 2:
            draw.line(points, fill=PATH_RGB, width=2)
        if points:
            x, y = points[-1]
            radius = max(2.0, 0.17 * self.geometry.scale)
            draw.ellipse((x - radius, y - radius, x + radius, y + radius), fill=AGENT_RGB)
        return panel


def path_pixels(panel: np.ndarray) -> np.ndarray:
    """A mask of the panel's path-coloured pixels (what a test and a reader look for)."""
    difference = np.abs(panel.astype(int) - np.array(PATH_RGB)).sum(axis=2)
    return difference < 60
