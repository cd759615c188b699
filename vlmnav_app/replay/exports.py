"""One episode to a file by its format: `export_episode` (GIF, MP4, offline HTML), for
`vlmnav-app export` (cli.py) and the export timings (bench/replay_perf.py)."""

from __future__ import annotations

from pathlib import Path

EXPORT_FORMATS = (".html", ".gif", ".mp4")  # one episode, by the suffix of --out


def export_episode(run, episode, out: Path, show_progress: bool = False, fmt: str | None = None) -> int:
    """Write `episode` to `out` by `fmt` (default: its suffix); returns the frames (GIF, MP4) or steps (HTML)."""
    fmt = fmt or out.suffix.lower()[1:]
    # Each writer is imported when its format is asked for: imageio, PyAV and the HTML page's
    # assets are not loaded for the others (start-up time of `vlmnav-app export`).
    if fmt == "gif":
        from .export_gif import export_gif
        return export_gif(episode, out, show_progress=show_progress)
    if fmt == "mp4":
        from .export_mp4 import export_mp4
        return export_mp4(episode, out, show_progress=show_progress)
    from .export_html import export_html
    return export_html(run, episode, out, show_progress=show_progress)
