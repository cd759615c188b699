import hashlib

import numpy as np
import pytest

from vlmnav_app.vlm.images import JPEG_MAGIC, JpegSettings, decode_jpeg, encode_jpeg, scaled_size


def test_longest_side_is_capped_and_aspect_kept(image):
    encoded = encode_jpeg(image, JpegSettings(max_side=320))
    assert (encoded.width, encoded.height) == (320, 240)
    assert decode_jpeg(encoded.data).shape == (240, 320, 3)


def test_small_images_are_never_upscaled(image):
    encoded = encode_jpeg(image, JpegSettings(max_side=4096))
    assert (encoded.width, encoded.height) == (640, 480)


def test_bytes_are_jpeg_and_hash_matches(image):
    encoded = encode_jpeg(image)
    assert encoded.data.startswith(JPEG_MAGIC)
    assert encoded.sha256 == hashlib.sha256(encoded.data).hexdigest()
    assert encoded.nbytes == len(encoded.data)
    assert encoded.data_uri().startswith("data:image/jpeg;base64,/9j/")


def test_quality_trades_size(image):
    low = encode_jpeg(image, JpegSettings(quality=30))
    high = encode_jpeg(image, JpegSettings(quality=95))
    assert low.nbytes < high.nbytes


def test_colours_survive_in_rgb_order(image):
    decoded = decode_jpeg(encode_jpeg(image, JpegSettings(quality=95)).data)
    red_block = decoded[120:180, 320:380].reshape(-1, 3).mean(axis=0)
    assert red_block[0] > 200 and red_block[1] < 50 and red_block[2] < 50


@pytest.mark.parametrize("bad", [np.zeros((4, 4), np.uint8), np.zeros((4, 4, 4), np.uint8), np.zeros((4, 4, 3), np.float32)])
def test_rejects_non_rgb_uint8(bad):
    with pytest.raises(ValueError):
        encode_jpeg(bad)


def test_scaled_size_portrait_and_zero_means_keep():
    assert scaled_size(480, 640, 320) == (240, 320)
    assert scaled_size(1920, 1080, 0) == (1920, 1080)
