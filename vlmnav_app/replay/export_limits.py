"""What one export may hold, and the progress bar every export shows on stderr.

An export of a 3,000-step recording once took 5 GB for a GIF (every frame held, twice) and wrote
a 68 MB HTML page that a browser struggles to open. Frames now stream (frames.py), and what is
still held whole is bounded here: Pillow's GIF writer keeps every palettised frame until the
file is written, and an HTML page inlines every image. Past a limit the export is refused with a
one-line error that says how to split it (`--steps A:B`) or which format streams instead.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Iterable, Iterator, TypeVar

from tqdm import tqdm

from ..errors import UserError
from .reader import ReplayEpisode

T = TypeVar("T")


@dataclass(frozen=True)
class ExportLimits:
    gif_max_steps: int = 400  # ~0.3 MB a palettised 800x340 frame held by Pillow: ~120 MB at most
    html_max_bytes: int = 40 * 1024 * 1024  # the inlined images (base64) and the 3D recording


def check_gif(episode: ReplayEpisode, limits: ExportLimits = ExportLimits()) -> None:
    steps = len(episode.steps)
    if steps > limits.gif_max_steps:
        raise UserError(f"a GIF holds at most {limits.gif_max_steps} steps and episode {episode.id} has {steps}: "
                        f"export .mp4 (it streams), or a part with --steps A:B")


def html_image_bytes(episode: ReplayEpisode, kinds: Iterable[str]) -> int:
    """The inlined images' size in the page: base64 makes 4 bytes of every 3."""
    stored = sum(path.stat().st_size for step in episode.steps for kind, path in step.images.items() if kind in kinds)
    return (stored + 2) // 3 * 4


def check_html(episode: ReplayEpisode, page_bytes: int, limits: ExportLimits = ExportLimits()) -> None:
    if page_bytes > limits.html_max_bytes:
        raise UserError(f"the HTML page of episode {episode.id} would be {page_bytes / 2**20:.0f} MB, over the "
                        f"{limits.html_max_bytes / 2**20:.0f} MB limit of one page: export a part with --steps A:B "
                        f"(the images are inlined: about 450 steps fit), or export .mp4 (it streams)")


def progress(items: Iterable[T], total: int, label: str, enabled: bool, unit: str = "frame") -> Iterator[T]:
    """`items` with a progress bar on stderr (none when not enabled: tests, library calls)."""
    if not enabled:
        yield from items
        return
    with tqdm(items, total=total, desc=label, unit=unit, file=sys.stderr, dynamic_ncols=True, leave=False) as bar:
        yield from bar
