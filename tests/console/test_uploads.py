"""Goal-image uploads: good PNG/JPEG decode to RGB; every bad file is a one-line UploadError."""

import io
import struct
import zlib

import numpy as np
import pytest
from PIL import Image

from vlmnav_app.web.limits import UploadLimits
from vlmnav_app.web.uploads import UploadError, decode_goal_image


def encode(image: np.ndarray, fmt: str, mode: str | None = None) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(image, mode=mode).save(buffer, format=fmt)
    return buffer.getvalue()


def gradient(height=120, width=160) -> np.ndarray:
    ys, xs = np.mgrid[0:height, 0:width]
    return np.stack([xs * 255 // width, ys * 255 // height, np.full_like(xs, 90)], axis=-1).astype(np.uint8)


def test_png_round_trip_is_exact():
    image = gradient()
    decoded = decode_goal_image(encode(image, "PNG"))
    assert decoded.dtype == np.uint8 and decoded.shape == (120, 160, 3)
    np.testing.assert_array_equal(decoded, image)


def test_jpeg_and_rgba_png_become_rgb():
    jpeg = decode_goal_image(encode(gradient(), "JPEG"))
    assert jpeg.shape == (120, 160, 3)
    assert np.abs(jpeg.astype(int) - gradient().astype(int)).mean() < 6
    rgba = np.dstack([gradient(), np.full((120, 160), 128, np.uint8)])
    assert decode_goal_image(encode(rgba, "PNG")).shape == (120, 160, 3)


def test_large_images_are_downscaled():
    limits = UploadLimits(stored_max_side=64)
    decoded = decode_goal_image(encode(gradient(200, 400), "PNG"), limits)
    assert max(decoded.shape[:2]) == 64 and decoded.shape[2] == 3


@pytest.mark.parametrize(
    "content, reason",
    [
        (b"", "empty"),
        (b"this is not an image at all", "not a readable"),
        (b"GIF89a" + b"\0" * 64, "not a readable"),
    ],
)
def test_garbage_is_refused(content, reason):
    with pytest.raises(UploadError, match=reason):
        decode_goal_image(content)


def test_other_formats_are_refused():
    with pytest.raises(UploadError, match="only PNG and JPEG"):
        decode_goal_image(encode(gradient(), "BMP"))


def test_oversized_file_is_refused_before_decoding():
    with pytest.raises(UploadError, match="limit is 1 MB"):
        decode_goal_image(b"\x89PNG" + b"\0" * 2_000_000, UploadLimits(max_bytes=1_000_000))


def test_truncated_jpeg_is_refused():
    data = encode(gradient(), "JPEG")
    with pytest.raises(UploadError):
        decode_goal_image(data[: len(data) // 2])


def png_header_only(width: int, height: int) -> bytes:
    """A PNG whose header claims width x height, with a tiny (bogus) data stream."""
    def chunk(kind: bytes, payload: bytes) -> bytes:
        return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", zlib.crc32(kind + payload))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(b"\0" * 10)) + chunk(b"IEND", b"")


@pytest.mark.parametrize("width, height", [(60000, 60000), (9000, 9000), (8000, 100)])
def test_decompression_bombs_are_refused_from_the_header(width, height):
    with pytest.raises(UploadError, match="limit is"):
        decode_goal_image(png_header_only(width, height), UploadLimits(max_side=4096))


def test_tiny_images_are_refused():
    with pytest.raises(UploadError, match="at least"):
        decode_goal_image(encode(gradient(8, 8), "PNG"))
