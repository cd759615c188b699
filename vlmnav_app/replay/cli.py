"""`vlmnav-app replay DIR` and `vlmnav-app export RUN --episode ID --out FILE`."""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from vlmnav_app.errors import UserError
from vlmnav_app.terminal import for_terminal

from .exports import EXPORT_FORMATS, export_episode
from .settings import ReplaySettings

FORMATS = ("gif", "mp4", "html", "lerobot", "rrd")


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
        "export", help="an episode as .gif, .mp4 or offline .html; a run as a LeRobot dataset or Rerun recordings",
        description="Export one episode of RUN by the suffix of --out: .gif / .mp4 (annotated view and the "
        "whole path's map side by side, captioned per step, ending on the result; the MP4 streams) or .html "
        "(one file, images inlined, plays with a slider from file:// with the network off). --format lerobot "
        "writes the run (or a study directory) as a LeRobot v3 dataset in --out DIR; --format rrd a Rerun "
        "recording per episode. Limits and formats: docs/EXPORT.md.")
    export.add_argument("run", metavar="RUN", help="a run directory (eval, episode, console recording; a study for lerobot)")
    export.add_argument("--episode", default=None, metavar="ID",
                        help="the episode's id (default: the run's first, or every episode for lerobot and rrd; "
                        "`vlmnav-app export RUN --list` lists them)")
    export.add_argument("--list", action="store_true", help="list the run's episodes and exit")
    export.add_argument("--format", choices=FORMATS, default=None,
                        help="what to write (default: by the suffix of --out)")
    export.add_argument("--steps", default=None, metavar="A:B",
                        help="only steps A to B-1 (0-based, as Python slices), to split what exceeds a limit")
    export.add_argument("--out", metavar="PATH", help="the file to write (.gif, .mp4, .html, .rrd) or a folder "
                        "(lerobot; rrd: one .rrd per episode)")
    export.set_defaults(handler=_export)

    perf = subparsers.add_parser(
        "replay-perf", help="measure the replay: step change in headless Chromium, export time and size per step",
        description="On RUN: the stored bytes per step, each export format's time and size per step, and the "
        "time from a Next step click until both sidebar images are on screen (stored bytes vs. decode and "
        "re-encode). Needs Debian's chromium.")
    perf.add_argument("run", metavar="RUN")
    perf.add_argument("--steps", type=int, default=20, help="steps to time per variant (default %(default)s)")
    perf.add_argument("--json", type=Path, metavar="FILE", help="also write the figures as JSON")
    perf.set_defaults(handler=_perf)


def _replay(args: argparse.Namespace) -> int:
    from .app import serve_replay
    from .reader import open_run

    from vlmnav_app.web.access import is_loopback

    if not is_loopback(args.host):
        raise UserError("--host: the replay serves on loopback only (a recording may hold prompts and "
                        "images you did not mean to publish); use an SSH tunnel to share it")
    run = open_run(args.dir)
    return serve_replay(run, ReplaySettings(host=args.host, port=args.port))


def _perf(args: argparse.Namespace) -> int:
    from vlmnav_app.bench.replay_perf import main  # deferred: it brings the browser and the console in (start-up time)

    return main(Path(args.run), args.steps, args.json)


def _export(args: argparse.Namespace) -> int:
    from .export_runs import open_runs

    runs = open_runs(args.run)
    if args.list:
        for run in runs:
            for episode in run.episodes:
                # ids, scenes and outcomes are the recording's text: escaped for the terminal
                print(f"{for_terminal(episode.id)}\t{len(episode.steps)} steps\t{for_terminal(episode.scene)}\t"
                      f"{for_terminal(episode.outcome_text())}")
        return 0
    if not args.out:
        raise UserError("--out is required (a .gif, .mp4, .html or .rrd file, or a folder for lerobot and rrd)")
    out = Path(args.out)
    fmt = args.format or _format_of(out)
    episodes = [(run, _part(episode, args.steps)) for run in runs for episode in _chosen(run, args.episode)]
    if not episodes:
        notes = "; ".join(note for run in runs for note in run.notes)
        raise UserError(f"{args.run}: nothing to export ({notes or 'no episodes'})")
    started = time.monotonic()
    if fmt in ("lerobot", "rrd"):
        return _export_many(fmt, episodes, out, started)
    run, episode = episodes[0]
    if out.suffix.lower() != f".{fmt}" or out.is_dir():
        raise UserError(f"--out {out}: --format {fmt} writes one file named *.{fmt}")
    if not out.parent.is_dir():
        raise UserError(f"--out {out}: the folder {out.parent} does not exist")
    count = export_episode(run, episode, out, show_progress=True, fmt=fmt)
    size = out.stat().st_size
    print(f"wrote {out} ({fmt}, {len(episode.steps)} steps, {count} frames/steps, {size / 1024:.0f} KB, "
          f"{time.monotonic() - started:.2f} s)")
    return 0


def _format_of(out: Path) -> str:
    suffix = out.suffix.lower()
    if suffix == ".rrd":
        return "rrd"
    if suffix not in EXPORT_FORMATS:
        raise UserError(f"--out {out}: the suffix must be one of {', '.join(EXPORT_FORMATS)}, .rrd "
                        f"(or name --format lerobot / rrd with a folder)")
    return suffix[1:]


def _chosen(run, episode_id: str | None) -> list:
    """The one episode asked for, else every episode (lerobot, rrd) or the first (the others take it)."""
    return [run.episode(episode_id)] if episode_id is not None else run.episodes


def _part(episode, steps: str | None):
    """The episode, or its steps A:B (`--steps`), as an episode of its own named for the part."""
    if steps is None:
        return episode
    start, _, stop = steps.partition(":")
    try:
        first = int(start) if start else 0
        last = int(stop) if stop else len(episode.steps)
    except ValueError:
        raise UserError(f"--steps {steps!r}: expected A:B, two step numbers (0-based, B not included)") from None
    if not 0 <= first < last:
        raise UserError(f"--steps {steps!r}: expected A:B with 0 <= A < B (episode {episode.id} has "
                        f"{len(episode.steps)} steps)")
    part = episode.steps[first:last]
    if not part:
        raise UserError(f"--steps {steps!r}: episode {episode.id} has only {len(episode.steps)} steps")
    return dataclasses.replace(episode, id=f"{episode.id} steps {first}-{first + len(part) - 1}", steps=part)


def _export_many(fmt: str, episodes: list, out: Path, started: float) -> int:
    if fmt == "lerobot":
        from .export_lerobot import export_lerobot
        written = export_lerobot(episodes, out, show_progress=True)
        print(f"wrote {out} (LeRobot v3 dataset: {written.episodes} episodes, {written.frames} frames, "
              f"{written.bytes / 2**20:.1f} MB, {time.monotonic() - started:.2f} s)")
        return 0
    from .export_rrd import export_rrds
    files = export_rrds(episodes, out, show_progress=True)
    total = sum(path.stat().st_size for path in files)
    print(f"wrote {len(files)} Rerun recording(s) in {out if out.suffix != '.rrd' else out.parent} "
          f"({total / 2**20:.1f} MB, {time.monotonic() - started:.2f} s)")
    return 0
