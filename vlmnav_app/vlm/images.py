"""Images on the wire: RGB arrays -> JPEG bytes of a bounded size, plus what a record keeps.

Every backend that sends pixels encodes them here, so the size and quality of what a model sees
is one setting, and each call's record can name the exact bytes sent (sha256 + size).
"""

from __future__ import annotations

import base64
import hashlib
from dataclasses import dataclass

import cv2
import numpy as np

JPEG_MAGIC = b"\xff\xd8\xff"


@dataclass(frozen=True)
class JpegSettings:
    """How images are encoded before they are sent to a model.

    max_side: the longest side in pixels after downscaling (never upscaled); 0 keeps the size.
    quality:  cv2's JPEG quality, 1..100.
    """

    max_side: int = 1024
    quality: int = 85

    def __post_init__(self) -> None:
        if self.max_side < 0:
            raise ValueError(f"max_side must be >= 0, got {self.max_side}")
        if not 1 <= self.quality <= 100:
            raise ValueError(f"quality must be in 1..100, got {self.quality}")


@dataclass(frozen=True)
class EncodedImage:
    """One JPEG as sent: the bytes and the facts a step record keeps about them."""

    data: bytes
    width: int
    height: int
    sha256: str

    @property
    def nbytes(self) -> int:
        return len(self.data)

    def base64(self) -> str:
        return base64.b64encode(self.data).decode("ascii")

    def data_uri(self) -> str:
        return "data:image/jpeg;base64," + self.base64()


def scaled_size(width: int, height: int, max_side: int) -> tuple[int, int]:
    """The (width, height) after shrinking so that the longest side is at most `max_side`."""
    longest = max(width, height)
    if max_side <= 0 or longest <= max_side:
        return width, height
    scale = max_side / longest
    return max(1, round(width * scale)), max(1, round(height * scale))


def jpeg_bytes(rgb: np.ndarray, quality: int) -> bytes:
    """An (H, W, 3) uint8 RGB array as JPEG bytes at its own size: what a model is sent (after
    `encode_jpeg`'s downscale) and what a replay keeps."""
    # cvtColor, not a reversed-channel view: cv2 copies a view with a negative stride slowly
    # (2.5 against 0.9 ms of CPU for a 512x288 image, the same bytes).
    bgr = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR)
    ok, buffer = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("cv2 could not encode the image as JPEG")
    return buffer.tobytes()


def encode_jpeg(rgb: np.ndarray, settings: JpegSettings = JpegSettings()) -> EncodedImage:
    """Encode an (H, W, 3) uint8 RGB array as JPEG, downscaled to `settings.max_side`."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"expected an (H, W, 3) uint8 RGB image, got shape {rgb.shape} {rgb.dtype}")
    height, width = rgb.shape[:2]
    new_width, new_height = scaled_size(width, height, settings.max_side)
    if (new_width, new_height) != (width, height):
        # INTER_AREA averages pixels when shrinking, so thin arrows and digits stay legible
        # (channel by channel: the same pixels before or after the RGB -> BGR swap).
        rgb = cv2.resize(rgb, (new_width, new_height), interpolation=cv2.INTER_AREA)
    data = jpeg_bytes(rgb, settings.quality)
    return EncodedImage(data, new_width, new_height, hashlib.sha256(data).hexdigest())


def decode_jpeg(data: bytes) -> np.ndarray:
    """JPEG bytes -> (H, W, 3) uint8 RGB. Raises ValueError when the bytes are not an image."""
    array = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if array is None:
        raise ValueError("not a decodable image")
    return cv2.cvtColor(array, cv2.COLOR_BGR2RGB)
