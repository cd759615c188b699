"""One camera's videos in a LeRobot v3 dataset: episodes one after another in
`videos/<key>/chunk-CCC/file-FFF.mp4`, a new file once one passes the size limit (at an episode's
end, as LeRobot does), each episode's span in the file as from/to timestamps.

H.264 (what PyAV's wheel encodes everywhere; LeRobot decodes it with PyAV or torchcodec) in
yuv420p, a keyframe every `gop` frames so that a loader seeking one frame decodes few, and the
index first (faststart). Frames arrive one at a time: nothing is held but the encoder's state.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

from .lerobot_layout import VIDEO_FILES_SIZE_MB, VIDEO_PATH, next_file


@dataclass(frozen=True)
class VideoSettings:
    crf: int = 23
    gop: int = 2  # LeRobot's own default keyframe interval


@dataclass(frozen=True)
class EpisodeSpan:
    chunk_index: int
    file_index: int
    from_timestamp: float
    to_timestamp: float


class CameraVideo:
    def __init__(self, root: Path, key: str, size: tuple[int, int], fps: int,
                 settings: VideoSettings = VideoSettings(), limit_mb: float = VIDEO_FILES_SIZE_MB):
        self.root, self.key, self.size, self.fps = root, key, size, fps  # size: (height, width), both even
        self.settings, self.limit_bytes = settings, limit_mb * 2**20
        self.chunk_index, self.file_index = 0, 0
        self.container: av.container.OutputContainer | None = None
        self.stream: av.VideoStream | None = None
        self.frames_in_file = 0
        self.bytes_in_file = 0
        self.episode_start = 0

    def path(self) -> Path:
        return self.root / VIDEO_PATH.format(video_key=self.key, chunk_index=self.chunk_index,
                                             file_index=self.file_index)

    def _open(self) -> None:
        path = self.path()
        path.parent.mkdir(parents=True, exist_ok=True)
        self.container = av.open(str(path), mode="w", options={"movflags": "faststart"})
        self.stream = self.container.add_stream("libx264", rate=self.fps)
        self.stream.height, self.stream.width = self.size
        self.stream.pix_fmt = "yuv420p"
        self.stream.options = {"crf": str(self.settings.crf), "g": str(self.settings.gop)}
        self.stream.time_base = Fraction(1, self.fps)
        self.frames_in_file = self.bytes_in_file = 0

    def start_episode(self) -> None:
        if self.container is not None and self.bytes_in_file >= self.limit_bytes:
            self._close()
            self.chunk_index, self.file_index = next_file(self.chunk_index, self.file_index)
        if self.container is None:
            self._open()
        self.episode_start = self.frames_in_file

    def add(self, rgb: np.ndarray) -> None:
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        frame.pts = self.frames_in_file
        assert self.stream is not None  # start_episode() opened the file
        self._mux(self.stream.encode(frame))
        self.frames_in_file += 1

    def end_episode(self) -> EpisodeSpan:
        return EpisodeSpan(self.chunk_index, self.file_index, self.episode_start / self.fps,
                           self.frames_in_file / self.fps)

    def close(self) -> None:
        if self.container is not None:
            self._close()

    def _mux(self, packets) -> None:
        assert self.container is not None  # called between _open() and _close()
        for packet in packets:
            self.bytes_in_file += packet.size
            self.container.mux(packet)

    def _close(self) -> None:
        assert self.container is not None and self.stream is not None  # close() and start_episode() check
        self._mux(self.stream.encode())
        self.container.close()
        self.container = self.stream = None
