"""Goal images uploaded from a browser: validate, decode with limits, return an RGB array.

An upload is untrusted: viser enforces no size limit and `mime_type` only filters the file
picker. The uploaded file name is never used for anything but messages.
"""

from __future__ import annotations

import io
import warnings

import numpy as np

from vlmnav_app.errors import UserError

from .limits import UploadLimits

ALLOWED_FORMATS = ("PNG", "JPEG")


class UploadError(UserError):
    """An uploaded file that cannot be used as a goal image."""


def check_declared_size(size: int, limits: UploadLimits = UploadLimits()) -> None:
    """The file's size alone (also checked when a browser announces an upload, gui_guard)."""
    if size <= 0:
        raise UploadError("the file is empty")
    if size > limits.max_bytes:
        raise UploadError(f"the file is {size / 1e6:.1f} MB; the limit is {limits.max_bytes / 1e6:.0f} MB")


def decode_goal_image(content: bytes, limits: UploadLimits = UploadLimits()) -> np.ndarray:
    """PNG or JPEG bytes -> (H, W, 3) uint8 RGB, upright (EXIF orientation applied), downscaled
    to `limits.stored_max_side`; 16-bit images are scaled to 8 bits, not clipped.

    Raises UploadError with a one-line reason for anything else: too large, empty, another
    format, truncated or corrupt data, too many pixels (decompression bomb), more memory to
    decode than `limits.max_decoded_bytes`, too small or too narrow once downscaled.
    The console runs it on its one-job worker, so at most one upload is decoded at a time.
    """
    from PIL import Image

    check_declared_size(len(content), limits)
    try:
        with warnings.catch_warnings():
            # Pillow warns (instead of failing) between MAX_IMAGE_PIXELS and 2x that: fail.
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(content)) as image:
                _check_header(image, limits)
                image.draft("RGB", (limits.stored_max_side, limits.stored_max_side))  # JPEG: decode smaller
                _check_decoded_size(image, limits)
                orientation = image.getexif().get(EXIF_ORIENTATION)
                image = _to_rgb(image)
                image.thumbnail((limits.stored_max_side, limits.stored_max_side))  # in place
                if orientation in ORIENTATION_TRANSPOSE:  # upright, on the small image
                    image = image.transpose(Image.Transpose[ORIENTATION_TRANSPOSE[orientation]])
                if min(image.size) < limits.min_side:  # the header check makes this unreachable
                    raise UploadError(f"the image is {image.size[0]}x{image.size[1]} once downscaled; "
                                      f"at least {limits.min_side} px per side is needed")
                return np.asarray(image, dtype=np.uint8).copy()
    except UploadError:
        raise
    except (Image.DecompressionBombError, Image.DecompressionBombWarning):
        raise UploadError(f"the image has too many pixels; the limit is {limits.max_pixels / 1e6:.0f} megapixels") from None
    except Exception as error:  # Pillow raises many types for corrupt data
        raise UploadError(f"not a readable PNG or JPEG image ({type(error).__name__})") from None


# Pillow's modes that hold more than 8 bits per sample (16-bit PNGs open as "I;16" or "I"):
# convert("RGB") clips them at 255, which made every 16-bit image white.
WIDE_MODES = frozenset({"I;16", "I;16B", "I;16L", "I;16N", "I"})
# Bytes per pixel of each mode as decoded (for the memory bound).
MODE_BYTES = {"1": 1, "L": 1, "P": 1, "LA": 2, "PA": 2, "RGB": 3, "YCbCr": 3, "RGBA": 4, "RGBX": 4, "CMYK": 4,
              "I;16": 2, "I;16B": 2, "I;16L": 2, "I;16N": 2, "I": 4, "F": 4}


EXIF_ORIENTATION = 0x0112
# EXIF orientation -> the transpose that makes the image upright (as PIL.ImageOps.exif_transpose).
ORIENTATION_TRANSPOSE = {2: "FLIP_LEFT_RIGHT", 3: "ROTATE_180", 4: "FLIP_TOP_BOTTOM", 5: "TRANSPOSE",
                         6: "ROTATE_270", 7: "TRANSVERSE", 8: "ROTATE_90"}


def _to_rgb(image):
    """8-bit RGB, without a copy when it already is (a 25-megapixel copy is 75 MB)."""
    from PIL import Image

    if image.mode == "RGB":
        image.load()
        return image
    if image.mode not in WIDE_MODES:
        return image.convert("RGB")
    # The high byte of each 16-bit sample (within one level of value * 255 / 65535), without a
    # float copy of the whole image.
    samples = np.asarray(image)
    if samples.dtype != np.uint16:  # mode "I": 32-bit integers holding 16-bit samples
        samples = np.clip(samples, 0, 65535).astype(np.uint16)
    return Image.fromarray((samples >> 8).astype(np.uint8), "L").convert("RGB")


def _check_decoded_size(image, limits: UploadLimits) -> None:
    """Memory the decoded pixels take (after a JPEG's draft reduction), before decoding."""
    width, height = image.size
    needed = width * height * MODE_BYTES.get(image.mode, 8)
    if needed > limits.max_decoded_bytes:
        raise UploadError(f"the image needs {needed / 1e6:.0f} MB to decode ({width}x{height} {image.mode}); "
                          f"the limit is {limits.max_decoded_bytes / 1e6:.0f} MB")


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
    # The goal image is downscaled to stored_max_side: a long thin image becomes a sliver
    # (16x8192 -> 2x1024). Its short side must still be min_side after that.
    scale = min(1.0, limits.stored_max_side / max(width, height))
    if min(width, height) * scale < limits.min_side:
        raise UploadError(f"the image is {width}x{height}: too narrow, it would be "
                          f"{max(1, round(width * scale))}x{max(1, round(height * scale))} once downscaled to "
                          f"{limits.stored_max_side} px; at least {limits.min_side} px per side is needed")
