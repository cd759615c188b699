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


def caption(image: np.ndarray, text: str) -> np.ndarray:
    """A copy with `text` on a dark band along the top edge."""
    out = as_rgb(image).copy()
    scale = max(0.35, out.shape[1] / 700)
    (_, text_h), baseline = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    band = text_h + baseline + 6
    out[:band] = (out[:band] * 0.35).astype(np.uint8)
    cv2.putText(out, text, (5, band - baseline - 3), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def mosaic(tiles: list[tuple[str, np.ndarray]], columns: int = 2, tile_width: int = 320) -> np.ndarray:
    """Captioned tiles of equal width in a grid (row-major); each tile keeps its aspect
    ratio and rows are as tall as their tallest tile (the rest is white)."""
    scaled = []
    for text, image in tiles:
        image = as_rgb(image)
        height = max(1, round(image.shape[0] * tile_width / image.shape[1]))
        resized = cv2.resize(image, (tile_width, height), interpolation=cv2.INTER_AREA)
        scaled.append(caption(resized, text))
    rows = []
    for start in range(0, len(scaled), columns):
        row = scaled[start:start + columns]
        height = max(tile.shape[0] for tile in row)
        canvas = np.full((height, tile_width * columns, 3), 255, np.uint8)
        for index, tile in enumerate(row):
            canvas[: tile.shape[0], index * tile_width:(index + 1) * tile_width] = tile
        rows.append(canvas)
    return np.vstack(rows) if rows else placeholder(tile_width * columns, tile_width // 2, "no stages")
