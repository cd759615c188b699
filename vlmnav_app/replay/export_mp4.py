"""MP4 export (PyAV: FFmpeg's libraries in its wheel): H.264, each step held for
`frames_per_step` frames (a frame group per step), the result for `result_frames`.

The index (`moov`) is written before the media data (`mdat`): FFmpeg's `movflags=faststart`
moves it there when the file is closed, so a browser plays the video while it downloads
instead of waiting for the whole file. Frames stream from frames.py: one is held at a time."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import av

from .export_limits import progress
from .frames import FrameSettings, step_frames
from .reader import ReplayEpisode


@dataclass(frozen=True)
class Mp4Settings:
    fps: int = 4
    frames_per_step: int = 4  # one second per step at 4 fps
    result_frames: int = 12
    crf: int = 23  # x264's quality (lower: better and larger)


def export_mp4(episode: ReplayEpisode, out: Path, settings: Mp4Settings = Mp4Settings(),
               frame_settings: FrameSettings = FrameSettings(), show_progress: bool = False) -> int:
    """Write the MP4; returns the number of video frames."""
    total = len(episode.steps) + 1  # step_frames: one a step, then the result
    written = 0
    with av.open(str(out), mode="w", options={"movflags": "faststart"}) as container:
        stream = None
        frames = progress(step_frames(episode, frame_settings), total, f"mp4 {episode.id}", show_progress)
        for position, frame in enumerate(frames):
            if stream is None:
                stream = _stream(container, frame.shape[:2], settings)
            repeat = settings.result_frames if position == total - 1 else settings.frames_per_step
            video_frame = av.VideoFrame.from_ndarray(frame, format="rgb24")
            for _ in range(repeat):
                video_frame.pts = written
                for packet in stream.encode(video_frame):
                    container.mux(packet)
                written += 1
        if stream is not None:
            for packet in stream.encode():
                container.mux(packet)
    return written


def _stream(container, shape: tuple[int, int], settings: Mp4Settings):
    stream = container.add_stream("libx264", rate=settings.fps)
    stream.height, stream.width = shape
    stream.pix_fmt = "yuv420p"
    stream.options = {"crf": str(settings.crf)}
    stream.time_base = Fraction(1, settings.fps)
    return stream
