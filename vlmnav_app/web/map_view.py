"""The console's explored map: the whole explored area and path fitted into the image (the
method's own map, the one the VLM may see, is a fixed window around the agent and is left so),
north up with a north marker, and a scale bar.

The explored area and the path only grow, so the fit zooms out as the episode goes, up to
`max_size_m`; beyond that the window follows the agent.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

NICE_LENGTHS_M = (0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0)
WHITE = (255, 255, 255)


@dataclass(frozen=True)
class MapViewSettings:
    pixels: int = 512  # the sidebar's width: drawn at the size it is shown, so the text is sharp
    margin_m: float = 0.75  # around the explored area, the path, the agent and its candidates
    min_size_m: float = 6.0  # a fresh episode is not zoomed in on one blob
    max_size_m: float = 30.0  # beyond this the window follows the agent (a 1 cm map costs size^2)
    scale_bar_fraction: float = 0.25  # the bar is the longest nice length up to this part of the width


@dataclass(frozen=True)
class MapFrame:
    """The square of the world the image shows: centre and side in metres."""

    center: tuple[float, float]
    size_m: float


def fit_frame(points: np.ndarray, settings: MapViewSettings = MapViewSettings()) -> MapFrame:
    """The square around every (x, y) point, with the margin, at least `min_size_m`; centred on
    the last point (the agent) when it would exceed `max_size_m`."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    size = max(float((hi - lo).max()) + 2 * settings.margin_m, settings.min_size_m)
    if size > settings.max_size_m:
        return MapFrame((float(points[-1, 0]), float(points[-1, 1])), settings.max_size_m)
    centre = (lo + hi) / 2
    return MapFrame((float(centre[0]), float(centre[1])), size)


def explored_map_image(agent, proposal=None, settings: MapViewSettings = MapViewSettings(), *,
                       ended_at=None) -> np.ndarray:
    """The agent's explored map (with the proposal's pending paint and candidates), fitted.
    `ended_at` (a Pose2D): the episode has ended there; the agent is drawn at that pose and no
    candidate is (nothing is offered any more)."""
    proposal = proposal or agent.last_proposal
    path = list(agent.path)
    patch, pose, endpoints = None, None, []
    if proposal is not None:
        pose = proposal.obs.pose
        patch = proposal.map_patch
        endpoints = [(c.number, *c.endpoint) for c in proposal.candidates if c.endpoint is not None]
        path.append((pose.x, pose.y))
    if ended_at is not None:
        pose, endpoints = ended_at, []
        if not path or path[-1] != (ended_at.x, ended_at.y):
            path.append((ended_at.x, ended_at.y))
    points = [*path, *((x, y) for _, x, y in endpoints)]
    bounds = agent.map.painted_bounds(patch)
    if bounds is not None:
        points += [bounds[:2], bounds[2:]]
    if pose is not None:
        points.append((pose.x, pose.y))  # last: the window follows the agent when it must
    frame = fit_frame(np.array(points or [(0.0, 0.0)], float), settings)
    image = agent.map.render(frame.center, frame.size_m, settings.pixels, patch=patch, pose=pose,
                             path=path, candidates=endpoints)
    draw_north(image)
    draw_scale_bar(image, frame.size_m, settings)
    return image


def scale_bar(size_m: float, pixels: int, settings: MapViewSettings = MapViewSettings()) -> tuple[float, int]:
    """(length in metres, length in pixels) of the scale bar for a map of side size_m."""
    longest = size_m * settings.scale_bar_fraction
    metres = max([n for n in NICE_LENGTHS_M if n <= longest] or [NICE_LENGTHS_M[0]])
    return metres, int(round(metres * pixels / size_m))


def draw_scale_bar(image: np.ndarray, size_m: float, settings: MapViewSettings = MapViewSettings()) -> None:
    """Top left (the panel may cut the image's bottom off): a white bar with end ticks and its
    length ("1 m")."""
    w = image.shape[1]
    metres, length = scale_bar(size_m, w, settings)
    x0, y = 14, 22
    cv2.line(image, (x0, y), (x0 + length, y), WHITE, 3)
    for x in (x0, x0 + length):
        cv2.line(image, (x, y - 6), (x, y + 6), WHITE, 2)
    text = f"{metres:g} m"
    cv2.putText(image, text, (x0 + length + 8, y + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.5, WHITE, 1, cv2.LINE_AA)


def draw_north(image: np.ndarray) -> None:
    """Top right: an arrow pointing up with an N (north, +y, is always up)."""
    w = image.shape[1]
    x, top = w - 22, 10
    cv2.arrowedLine(image, (x, top + 34), (x, top), WHITE, 2, cv2.LINE_AA, tipLength=0.35)
    cv2.putText(image, "N", (x - 6, top + 52), cv2.FONT_HERSHEY_SIMPLEX, 0.55, WHITE, 2, cv2.LINE_AA)
