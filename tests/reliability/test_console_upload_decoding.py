"""Goal images as cameras and editors really write them: 16-bit PNGs, EXIF-rotated JPEGs, long
thin images; and uploads arriving at once (viser runs upload callbacks on 32 threads)."""

from __future__ import annotations

import io
import struct
import threading
import time
import zlib

import cv2
import numpy as np
import pytest
from PIL import Image

from vlmnav_app.console import app as app_module
from vlmnav_app.web.limits import UploadLimits
from vlmnav_app.testing.console import console_app
from vlmnav_app.web.uploads import UploadError, decode_goal_image


def png16_gray(height=64, width=128) -> tuple[bytes, np.ndarray]:
    """A 16-bit grayscale ramp 0..65535 and the 8-bit image it should become."""
    ramp = np.linspace(0, 65535, width).round().astype(np.uint16)[None, :].repeat(height, 0)
    ok, data = cv2.imencode(".png", ramp)
    assert ok
    return data.tobytes(), np.rint(ramp / 65535 * 255).astype(np.uint8)


def png16_rgb(height=48, width=64) -> tuple[bytes, tuple[int, int, int]]:
    rgb16 = np.zeros((height, width, 3), np.uint16)
    rgb16[:] = (40000, 10000, 60000)  # R, G, B
    ok, data = cv2.imencode(".png", rgb16[:, :, ::-1])  # OpenCV writes BGR
    assert ok
    return data.tobytes(), tuple(round(v / 65535 * 255) for v in (40000, 10000, 60000))


def test_a_16_bit_gray_png_is_scaled_not_clipped_to_white():
    data, expected = png16_gray()
    image = decode_goal_image(data)
    assert image.shape == (*expected.shape, 3)
    assert np.abs(image[:, :, 0].astype(int) - expected).max() <= 1
    assert 120 <= image.mean() <= 135  # a ramp: mid-grey on average, not white


def test_a_16_bit_colour_png_keeps_its_colour():
    data, expected = png16_rgb()
    image = decode_goal_image(data)
    assert np.abs(image.reshape(-1, 3).astype(int) - expected).max() <= 1


def exif_rotated_jpeg() -> bytes:
    """Stored 200x100 with the left half red; EXIF orientation 6: show it turned 90 deg
    clockwise, so the red half is on top."""
    stored = np.zeros((100, 200, 3), np.uint8)
    stored[:, :100] = (220, 20, 20)
    stored[:, 100:] = (20, 20, 220)
    image = Image.fromarray(stored)
    exif = image.getexif()
    exif[0x0112] = 6
    buffer = io.BytesIO()
    image.save(buffer, format="JPEG", exif=exif.tobytes(), quality=95)
    return buffer.getvalue()


def test_the_exif_orientation_is_applied():
    image = decode_goal_image(exif_rotated_jpeg())
    assert image.shape == (200, 100, 3)
    top, bottom = image[:90].reshape(-1, 3).mean(0), image[110:].reshape(-1, 3).mean(0)
    assert top[0] > 150 > top[2] and bottom[2] > 150 > bottom[0], (top, bottom)


def thin_png(width: int, height: int) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(np.full((height, width, 3), 90, np.uint8)).save(buffer, format="PNG")
    return buffer.getvalue()


def test_the_minimum_side_is_checked_after_downscaling():
    limits = UploadLimits()
    with pytest.raises(UploadError, match="too narrow") as refused:
        decode_goal_image(thin_png(16, 8192), limits)  # would be 2x1024
    assert "\n" not in str(refused.value)
    image = decode_goal_image(thin_png(128, 8192), limits)  # 16x1024: just enough
    assert min(image.shape[:2]) >= limits.min_side


def png_header(width: int, height: int, bit_depth: int, colour_type: int) -> bytes:
    def chunk(kind: bytes, payload: bytes) -> bytes:
        return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", zlib.crc32(kind + payload))

    header = struct.pack(">IIBBBBB", width, height, bit_depth, colour_type, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


def test_an_image_that_needs_too_much_memory_is_refused_before_decoding():
    """5000x5000 16-bit RGBA: within the pixel limit, but 200 MB once decoded."""
    with pytest.raises(UploadError, match="MB to decode"):
        decode_goal_image(png_header(5000, 5000, 16, 6))


# -- the console: one decode at a time, on the worker ----------------------------------------------


def big_flat_png(side: int = 4000) -> bytes:
    """Small on disk (flat), 48 MB once decoded."""
    buffer = io.BytesIO()
    Image.fromarray(np.full((side, side, 3), 77, np.uint8)).save(buffer, format="PNG")
    return buffer.getvalue()


def test_eight_concurrent_uploads_are_decoded_one_at_a_time(monkeypatch):
    real_decode = decode_goal_image
    running, most, lock = [0], [0], threading.Lock()

    def counting_decode(content, limits):
        with lock:
            running[0] += 1
            most[0] = max(most[0], running[0])
        try:
            return real_decode(content, limits)
        finally:
            with lock:
                running[0] -= 1

    monkeypatch.setattr(app_module, "decode_goal_image", counting_decode)
    content = big_flat_png()
    with console_app() as app:
        start = threading.Barrier(8)
        results = []

        def upload():
            start.wait()
            try:
                results.append(app.upload_goal(content))
            except UploadError as error:
                results.append(error)

        threads = [threading.Thread(target=upload) for _ in range(8)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(120)
        futures = [r for r in results if r is not None]
        assert len(results) == 8 and futures, results
        assert all(future.result(timeout=120) is True for future in futures)
        deadline = time.monotonic() + 60
        while app.worker.busy and time.monotonic() < deadline:
            time.sleep(0.05)
        assert app.session.goal.kind == "image" and app.session.goal.image.shape == (1024, 1024, 3)
    assert most[0] == 1, f"{most[0]} uploads were decoded at once"
