"""Small image helpers for what the console sends to browsers: always 3-channel uint8 RGB (sent
as JPEG; RGBA would go as PNG, ~10x slower and larger), downscaled to the sidebar's width."""

from __future__ import annotations

import cv2
import numpy as np


def as_rgb(image: np.ndarray) -> np.ndarray:
    """Any uint8 grey / RGB / RGBA image -> contiguous (H, W, 3) uint8."""
    image = np.asarray(image)
    if image.dtype != np.uint8:
        image = np.clip(image, 0, 255).astype(np.uint8)
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    elif image.shape[2] == 4:
        image = image[:, :, :3]
    return np.ascontiguousarray(image)


def fit_width(image: np.ndarray, width: int) -> np.ndarray:
    """RGB, downscaled (never upscaled) to at most `width` pixels wide."""
    image = as_rgb(image)
    height, current = image.shape[:2]
    if current <= width:
        return image
    new_height = max(1, round(height * width / current))
    return cv2.resize(image, (width, new_height), interpolation=cv2.INTER_AREA)


def placeholder(width: int, height: int, text: str) -> np.ndarray:
    """A light grey image with a centred caption, shown before the first step."""
    image = np.full((height, width, 3), 235, np.uint8)
    scale = max(0.4, width / 900)
    (text_w, text_h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    origin = ((width - text_w) // 2, (height + text_h) // 2)
    cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, (120, 120, 120), 1, cv2.LINE_AA)
    return image


def colorize_depth(depth: np.ndarray, max_depth_m: float = 6.0) -> np.ndarray:
    """Metric depth -> RGB (near warm, far cold; no hit / beyond max_depth_m: black)."""
    depth = np.asarray(depth, np.float32)
    valid = np.isfinite(depth) & (depth > 0)
    scaled = np.zeros(depth.shape, np.uint8)
    scaled[valid] = (255 * (1.0 - np.clip(depth[valid] / max_depth_m, 0.0, 1.0))).astype(np.uint8)
    rgb = cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO)[:, :, ::-1]
    rgb[~valid | (depth > max_depth_m)] = 0
    return np.ascontiguousarray(rgb)
