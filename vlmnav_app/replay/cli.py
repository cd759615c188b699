"""`vlmnav-app replay DIR` and `vlmnav-app export RUN --episode ID --out FILE`."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from vlmnav_app.errors import UserError
from vlmnav_app.terminal import for_terminal

from .settings import ReplaySettings

EXPORT_FORMATS = (".html", ".gif", ".mp4")


def register(subparsers) -> None:
    replay = subparsers.add_parser(
        "replay", help="play back an eval run, an episode run or a console recording in the browser (read-only)",
        description="Open DIR (written by `eval`, `episode` or `serve --record`) in a read-only console: an "
        "episode picker, a timeline slider, Play / Pause, left/right arrow keys. Nothing is asked of a model: "
        "a Gemini run replays without a key or a network.")
    replay.add_argument("dir", metavar="DIR")
    replay.add_argument("--host", default=ReplaySettings.host, help="address to bind (default %(default)s)")
    replay.add_argument("--port", type=int, default=ReplaySettings.port,
                        help="port (default %(default)s; 0 picks a free one)")
    replay.set_defaults(handler=_replay)

    export = subparsers.add_parser(
        "export", help="one episode of a run as .gif, .mp4 or a self-contained offline .html",
        description="Export one episode of RUN by the suffix of --out: .gif / .mp4 (annotated view and map "
        "side by side, captioned per step, ending on the result) or .html (one file, images inlined, "
        "plays with a slider from file:// with the network off).")
    export.add_argument("run", metavar="RUN", help="a run directory (eval, episode or console recording)")
    export.add_argument("--episode", default=None, metavar="ID",
                        help="the episode's id (default: the run's first; `vlmnav-app export RUN --list` lists them)")
    export.add_argument("--list", action="store_true", help="list the run's episodes and exit")
    export.add_argument("--out", metavar="FILE", help="the file to write: .gif, .mp4 or .html")
    export.set_defaults(handler=_export)

    perf = subparsers.add_parser(
        "replay-perf", help="measure the replay: step change in headless Chromium, export time and size per step",
        description="On RUN: the stored bytes per step, each export format's time and size per step, and the "
        "time from a Next step click until both sidebar images are on screen (stored bytes vs. decode and "
        "re-encode). Needs Debian's chromium.")
    perf.add_argument("run", metavar="RUN")
    perf.add_argument("--steps", type=int, default=20, help="steps to time per variant (default %(default)s)")
    perf.add_argument("--json", type=Path, metavar="FILE", help="also write the figures as JSON")
    perf.set_defaults(handler=lambda args: __import__("vlmnav_app.replay.perf", fromlist=["main"]).main(
        Path(args.run), args.steps, args.json))


def _replay(args: argparse.Namespace) -> int:
    from .app import serve_replay
    from .reader import open_run

    from vlmnav_app.console.access import is_loopback

    if not is_loopback(args.host):
        raise UserError("--host: the replay serves on loopback only (a recording may hold prompts and "
                        "images you did not mean to publish); use an SSH tunnel to share it")
    run = open_run(args.dir)
    return serve_replay(run, ReplaySettings(host=args.host, port=args.port))


def _export(args: argparse.Namespace) -> int:
    from .reader import open_run

    run = open_run(args.run)
    if args.list:
        for episode in run.episodes:
            # ids, scenes and outcomes are the recording's text: escaped for the terminal
            print(f"{for_terminal(episode.id)}\t{len(episode.steps)} steps\t{for_terminal(episode.scene)}\t"
                  f"{for_terminal(episode.outcome_text())}")
        return 0
    if not args.out:
        raise UserError("--out FILE is required (.gif, .mp4 or .html)")
    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in EXPORT_FORMATS:
        raise UserError(f"--out {out}: the suffix must be one of {', '.join(EXPORT_FORMATS)}")
    if not run.episodes:
        raise UserError(f"{run.path}: nothing to export ({'; '.join(run.notes) or 'no episodes'})")
    episode = run.episode(args.episode) if args.episode is not None else run.episodes[0]
    if not out.parent.is_dir():
        raise UserError(f"--out {out}: the folder {out.parent} does not exist")
    started = time.monotonic()
    count = export_episode(run, episode, out)
    size = out.stat().st_size
    print(f"wrote {out} ({suffix[1:]}, {len(episode.steps)} steps, {count} frames/steps, {size / 1024:.0f} KB, "
          f"{time.monotonic() - started:.2f} s)")
    return 0


def export_episode(run, episode, out: Path) -> int:
    """Write `episode` to `out` by its suffix; returns the frames (GIF, MP4) or steps (HTML)."""
    suffix = out.suffix.lower()
    if suffix == ".gif":
        from .export_gif import export_gif
        return export_gif(episode, out)
    if suffix == ".mp4":
        from .export_mp4 import export_mp4
        return export_mp4(episode, out)
    from .export_html import export_html
    return export_html(run, episode, out)
