import numpy as np
import pytest

from vlmnav_app.vlm.retry import RetryPolicy
from vlmnav_app.testing.fake_vlm import FakeVLMServer

SECRET = "test-key-Zq8SECRET31415"  # must never show up in errors, reprs, records or logs

# Fast retries so tests take milliseconds; seeded so delays are reproducible.
FAST_RETRY = RetryPolicy(max_attempts=4, initial_delay_s=0.01, max_delay_s=0.05, seed=7)


@pytest.fixture
def server():
    with FakeVLMServer() as fake:
        yield fake


@pytest.fixture
def image():
    """A 640x480 image with structure (gradients + a block), so JPEG sizes are realistic."""
    y, x = np.mgrid[0:480, 0:640]
    rgb = np.stack([(x * 255 // 639), (y * 255 // 479), ((x + y) % 256)], axis=-1).astype(np.uint8)
    rgb[100:200, 300:400] = (255, 0, 0)
    return rgb
