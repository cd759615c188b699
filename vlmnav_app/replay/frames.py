"""The frames of a video export: the annotated view and the map panel side by side, a caption
band per step (goal, step, action chosen, by whom, outcome), and one last frame with the result.
The map panel holds the whole episode's path (map_panel.py), not the stored agent-centred
window. Frames are made one at a time (a generator): an export holds one frame, not the run.
Pillow draws the text (its bundled font: nothing is fetched)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from .map_panel import MapPanel
from .reader import ReplayEpisode
from .texts import caption


@dataclass(frozen=True)
class FrameSettings:
    height: int = 288  # of the image row; the map is scaled to this height too
    caption_px: int = 16  # the caption's font size
    caption_lines: int = 2
    background: tuple[int, int, int] = (24, 24, 28)
    text: tuple[int, int, int] = (240, 240, 240)


def _load(path: Path | None, height: int, fallback_width: int) -> Image.Image:
    if path is None:
        return Image.new("RGB", (fallback_width, height), (60, 60, 60))
    with Image.open(path) as stored:
        image = stored.convert("RGB")
        width = max(1, round(image.width * height / image.height))
        return image.resize((width, height), Image.Resampling.BILINEAR)


def _band(width: int, lines: list[str], settings: FrameSettings) -> Image.Image:
    font = ImageFont.load_default(size=settings.caption_px)
    line_px = settings.caption_px + 6
    band = Image.new("RGB", (width, 8 + line_px * settings.caption_lines), settings.background)
    draw = ImageDraw.Draw(band)
    for row, line in enumerate(lines[: settings.caption_lines]):
        draw.text((8, 4 + row * line_px), line, fill=settings.text, font=font)
    return band


def _even(image: Image.Image) -> Image.Image:
    """Even width and height (H.264's 4:2:0 needs them)."""
    width, height = image.width + image.width % 2, image.height + image.height % 2
    if (width, height) == image.size:
        return image
    padded = Image.new("RGB", (width, height))
    padded.paste(image, (0, 0))
    return padded


def step_frames(episode: ReplayEpisode, settings: FrameSettings = FrameSettings()) -> Iterator[np.ndarray]:
    """One RGB frame per step, then one frame with the result; all of one size."""
    size = None
    last_row = None
    panel = MapPanel(episode, settings.height)
    for position, step in enumerate(episode.steps):
        left = _load(step.images.get("annotated") or step.images.get("raw"), settings.height, settings.height * 16 // 9)
        panel.add(step)
        right = panel.image(position)
        row = Image.new("RGB", (left.width + right.width, settings.height))
        row.paste(left, (0, 0))
        row.paste(right, (left.width, 0))
        if size is not None and row.size != (size[0], settings.height):
            row = row.resize((size[0], settings.height), Image.Resampling.BILINEAR)  # a step of another size
        frame = _stack(row, caption(episode, position).split("\n"), settings)
        size = size or frame.size
        last_row = row
        yield np.asarray(frame)
    if last_row is not None:
        dimmed = Image.blend(last_row, Image.new("RGB", last_row.size), 0.55)
        yield np.asarray(_stack(dimmed, [f"Result: {episode.outcome_text()}",
                                        f"{len(episode.steps)} steps · scene {episode.scene}"], settings))


def _stack(row: Image.Image, lines: list[str], settings: FrameSettings) -> Image.Image:
    band = _band(row.width, lines, settings)
    frame = Image.new("RGB", (row.width, row.height + band.height))
    frame.paste(row, (0, 0))
    frame.paste(band, (0, row.height))
    return _even(frame)
