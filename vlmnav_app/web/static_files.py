"""Where the product's static files are (the logo, the example goal images): the repository's
static/ or the installed copy. The console's goals and examples and every front end's title bar
(server_pieces.py) read them."""

from __future__ import annotations

from pathlib import Path


def static_dir() -> Path:
    """The product's static files: the repository's static/ or the installed copy."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parents[1] / "static", here.parent / "_bundled" / "static"):
        if candidate.is_dir():
            return candidate
    return here.parents[1] / "static"
