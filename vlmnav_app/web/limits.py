"""What a browser front end accepts from browsers: uploads and GUI messages, checked before and
while they are used (uploads.py, gui_guard.py)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class UploadLimits:
    """Goal images uploaded from a browser: checked before and while decoding."""

    max_bytes: int = 10 * 1024 * 1024
    max_pixels: int = 25_000_000  # decompression-bomb guard (Pillow's MAX_IMAGE_PIXELS)
    max_side: int = 8192
    min_side: int = 16
    stored_max_side: int = 1024  # the goal image is downscaled to this before use
    # Pixels as decoded, before downscaling (the worker decodes one upload at a time, so this
    # bounds the memory uploads take): 25 megapixels of RGB fit, 25 of RGBA do not.
    max_decoded_bytes: int = 80 * 1024 * 1024


@dataclass(frozen=True)
class GuardLimits:
    """What the console accepts from browsers beyond the page's own checks (gui_guard.py)."""

    max_connections: int = 16  # tabs at once; each may buffer up to ~50 MB in viser
    max_text_chars: int = 2000  # a goal, a model id or a directory is far shorter
    max_uploads_in_flight: int = 2
    ack_linger_s: float = 5.0  # a finished upload's last acknowledgement is dropped this long after
    # An upload that sent no part for this long no longer counts against max_uploads_in_flight
    # (a tab that starts uploads and sends nothing must not block everyone's uploads).
    upload_stall_s: float = 30.0
