"""GIF export (Pillow): one frame per step, then the result frame, which is held longer.

Frames stream in and are palettised one at a time; Pillow's writer still keeps every
palettised frame until it writes the file, so a GIF is limited in steps (export_limits.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

from PIL import Image

from .export_limits import ExportLimits, check_gif, progress
from .frames import FrameSettings, step_frames
from .reader import ReplayEpisode

STEP_MS = 1000  # each step is shown this long
RESULT_MS = 3000


def export_gif(episode: ReplayEpisode, out: Path, frame_settings: FrameSettings = FrameSettings(),
               limits: ExportLimits = ExportLimits(), show_progress: bool = False) -> int:
    """Write the GIF; returns the number of frames (steps + 1)."""
    check_gif(episode, limits)
    total = len(episode.steps) + 1
    frames = _palettised(progress(step_frames(episode, frame_settings), total, f"gif {episode.id}", show_progress))
    durations = [STEP_MS] * (total - 1) + [RESULT_MS]
    first = next(frames)
    first.save(out, save_all=True, append_images=frames, duration=durations, loop=0, optimize=False, disposal=1)
    return total


def _palettised(frames) -> Iterator[Image.Image]:
    # An adaptive palette per frame; no dithering keeps captions crisp and the file smaller.
    for frame in frames:
        yield Image.fromarray(frame).quantize(colors=255, dither=Image.Dither.NONE)
