"""Goal images uploaded from a browser: validate, decode with limits, return an RGB array.

An upload is untrusted: viser enforces no size limit and `mime_type` only filters the file
picker. The uploaded file name is never used for anything but messages.
"""

from __future__ import annotations

import io
import warnings

import numpy as np

from vlmnav_app.errors import UserError

from .settings import UploadLimits

ALLOWED_FORMATS = ("PNG", "JPEG")


class UploadError(UserError):
    """An uploaded file that cannot be used as a goal image."""


def decode_goal_image(content: bytes, limits: UploadLimits = UploadLimits()) -> np.ndarray:
    """PNG or JPEG bytes -> (H, W, 3) uint8 RGB, downscaled to `limits.stored_max_side`.

    Raises UploadError with a one-line reason for anything else: too large, empty, another
    format, truncated or corrupt data, too many pixels (decompression bomb), too small.
    """
    from PIL import Image

    if not content:
        raise UploadError("the file is empty")
    if len(content) > limits.max_bytes:
        raise UploadError(
            f"the file is {len(content) / 1e6:.1f} MB; the limit is {limits.max_bytes / 1e6:.0f} MB"
        )
    try:
        with warnings.catch_warnings():
            # Pillow warns (instead of failing) between MAX_IMAGE_PIXELS and 2x that: fail.
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(content)) as image:
                _check_header(image, limits)
                image.draft("RGB", (limits.stored_max_side, limits.stored_max_side))
                image = image.convert("RGB")
                image.thumbnail((limits.stored_max_side, limits.stored_max_side))
                return np.asarray(image, dtype=np.uint8).copy()
    except UploadError:
        raise
    except (Image.DecompressionBombError, Image.DecompressionBombWarning):
        raise UploadError(f"the image has too many pixels; the limit is {limits.max_pixels / 1e6:.0f} megapixels") from None
    except Exception as error:  # Pillow raises many types for corrupt data
        raise UploadError(f"not a readable PNG or JPEG image ({type(error).__name__})") from None


def _check_header(image, limits: UploadLimits) -> None:
    """Checks done on the header alone, before any pixel is decoded."""
    if image.format not in ALLOWED_FORMATS:
        raise UploadError(f"only PNG and JPEG images are accepted, this is {image.format or 'unknown'}")
    width, height = image.size
    if width * height > limits.max_pixels or max(width, height) > limits.max_side:
        raise UploadError(
            f"the image is {width}x{height}; the limit is {limits.max_side} px per side "
            f"and {limits.max_pixels / 1e6:.0f} megapixels"
        )
    if min(width, height) < limits.min_side:
        raise UploadError(f"the image is {width}x{height}; at least {limits.min_side} px per side is needed")
