"""Console subcommands: `serve` (the default), `report`, `console-perf`. Heavy imports (viser,
pybullet, the method) happen inside the handlers so that `--help` stays fast."""

from __future__ import annotations

import argparse
from pathlib import Path

from vlmnav_app.errors import UserError

from vlmnav_app.core.cli_args import add_episode_arguments, add_up_argument, episode_settings_from_args, scene_with_up

from vlmnav_app.web.serve_settings import SESSION_KINDS, ConsoleSettings, SessionSettings

DEFAULTS = ConsoleSettings()


def register(subparsers: argparse._SubParsersAction) -> None:
    _register_serve(subparsers)
    _register_report(subparsers)
    _register_perf(subparsers)
    _register_sessions_perf(subparsers)


def _register_serve(subparsers) -> None:
    parser = subparsers.add_parser(
        "serve",
        help="start the browser console (default command)",
        description="Start the VLMnav console: a viser web server where a VLM (or the offline "
        "oracle) drives the robot and a human watches, steps, overrides and records. "
        "Open the printed URL in a browser.",
    )
    parser.add_argument("--host", default=DEFAULTS.host,
                        help="address to bind (default %(default)s). Any other address (0.0.0.0: "
                        "every interface) needs an access token")
    parser.add_argument("--token", help="access token every browser must present (the printed URL "
                        "carries it as ?token=...); default $VLMNAV_TOKEN; required for a "
                        "non-loopback --host")
    parser.add_argument("--allow-host", action="append", default=[], metavar="NAME",
                        help="also answer to this host name (repeatable), for a proxy or port "
                        "forward that keeps its own name (a loopback console otherwise answers "
                        "only to localhost, 127.0.0.1 and ::1)")
    parser.add_argument("--port", type=int, default=DEFAULTS.port,
                        help="port (default %(default)s; 0 picks a free one)")
    parser.add_argument("--scene", help="bundled scene name, a scene JSON file or a mesh home (NAME.glb, "
                        "docs/SCENES.md) (default: the first bundled scene)")
    add_episode_arguments(parser)  # --method --vlm --model ... --hfov --navigability --seed, as `episode`
    add_up_argument(parser)
    parser.add_argument("--record", type=Path, metavar="DIR",
                        help="record every human-vs-VLM decision into DIR (also a toggle in the UI)")
    parser.add_argument("--mode", default=DEFAULTS.mode, choices=("auto", "suggest", "manual"),
                        help="who acts at start-up (default %(default)s)")
    parser.add_argument("--port-fallback", action="store_true",
                        help="if the port is taken, use the next free one instead of refusing")
    _add_session_arguments(parser)
    parser.set_defaults(handler=_serve)


def _add_session_arguments(parser) -> None:
    limits = DEFAULTS.sessions
    parser.add_argument("--sessions", default=limits.kind, choices=SESSION_KINDS,
                        help="shared: every tab drives one episode (a presenter's screen); per-client: "
                        "each browser gets its own world, episode, mode and recording (a class, a study). "
                        "Default %(default)s")
    parser.add_argument("--max-sessions", type=int, default=limits.max_sessions, metavar="N",
                        help="per-client: at most N sessions at once; the next visitor is told the "
                        "console is full (default %(default)s)")
    parser.add_argument("--idle-timeout", type=float, default=limits.idle_timeout_s / 60, metavar="MINUTES",
                        help="per-client: free a session nobody used for this long (default %(default)g)")
    parser.add_argument("--study", type=Path, metavar="FILE.toml",
                        help="run the study protocol in FILE.toml (implies --sessions per-client; "
                        "docs/STUDIES.md)")


def session_settings_from_args(args):
    kind = "per-client" if args.study else args.sessions
    if not 1 <= args.max_sessions <= 500:
        raise UserError("--max-sessions must be between 1 and 500")
    if not 0.1 <= args.idle_timeout <= 24 * 60:
        raise UserError("--idle-timeout must be between 0.1 and 1440 minutes")
    return SessionSettings(kind=kind, max_sessions=args.max_sessions, idle_timeout_s=60.0 * args.idle_timeout)


def _register_report(subparsers) -> None:
    parser = subparsers.add_parser(
        "report",
        help="summarise a console recording (agreement, confusion table), optionally export it",
        description="Summarise a directory written by `vlmnav-app serve --record DIR`: top-1 "
        "agreement and mean angular difference between the VLM's and the human's choices, per "
        "scene and goal type, and a confusion table. --export writes one row per decision.",
    )
    parser.add_argument("directory", type=Path, metavar="DIR", help="the record directory")
    parser.add_argument("--export", type=Path, metavar="FILE",
                        help="write one flat row per decision to FILE (.csv or .jsonl; columns in docs/CONSOLE.md)")
    parser.add_argument("--csv", type=Path, metavar="FILE",
                        help="a study directory: its decisions to FILE.csv and the statistics to FILE.summary.csv")
    parser.add_argument("--parquet", type=Path, metavar="FILE",
                        help="a study directory: the same as Parquet (FILE.parquet, FILE.summary.parquet)")
    parser.add_argument("--against", type=Path, metavar="EVAL_RUN_DIR",
                        help="a study with episode blocks: the model's SR/SPL/steps from this eval run on the same "
                        "episode ids, with paired bootstrap intervals of the difference")
    parser.set_defaults(handler=_report)


def _register_sessions_perf(subparsers) -> None:
    parser = subparsers.add_parser(
        "sessions-perf",
        help="measure per-client capacity: N participants stepping, click-to-image, memory per session",
        description="Start `serve --sessions per-client` with the oracle, connect N participants as "
        "websocket clients that each press Step every PERIOD seconds, and report click-to-image "
        "(p50/p90) and the server's memory per session, for each N given.",
    )
    parser.add_argument("--participants", default="1,5,10,20", metavar="N,N,...",
                        help="participant counts to measure (default %(default)s)")
    parser.add_argument("--period", type=float, default=3.0, help="seconds between a participant's steps (default %(default)s)")
    parser.add_argument("--duration", type=float, default=30.0, help="seconds measured per count (default %(default)s)")
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write the figures as JSON")
    parser.add_argument("--study", type=Path, metavar="FILE.toml",
                        help="measure study pages instead: `serve --study FILE` (temporary records); each participant "
                        "enters a code, presses Start, then one of the offered choices every PERIOD seconds "
                        "(studies/capacity.toml; the capacity's target is then p90 under 400 ms)")
    parser.set_defaults(handler=_sessions_perf)


def _sessions_perf(args: argparse.Namespace) -> int:
    from vlmnav_app.bench.sessions_perf import main as perf_main

    try:
        counts = [int(n) for n in args.participants.split(",")]
    except ValueError:
        raise UserError("--participants: a comma-separated list of whole numbers, such as 1,5,10") from None
    if not all(1 <= n <= 200 for n in counts) or not 0.2 <= args.period <= 60 or not 1 <= args.duration <= 3600:
        raise UserError("--participants 1..200 each, --period 0.2..60 s, --duration 1..3600 s")
    if args.study is not None and not args.study.is_file():
        raise UserError(f"--study: {args.study} is not a file")
    return perf_main(counts, period_s=args.period, duration_s=args.duration, json_path=args.json, study=args.study)


def _register_perf(subparsers) -> None:
    parser = subparsers.add_parser(
        "console-perf",
        help="measure the console: Step click -> updated images in headless Chromium, bytes per step",
        description="Start a console on a free port with the oracle, drive it from headless "
        "Chromium and report the time from a Step click until both sidebar images are on "
        "screen (and until the 3D view is redrawn), and the websocket bytes received per step. "
        "Needs Debian's chromium.",
    )
    parser.add_argument("--steps", type=int, default=20, help="steps to time (default %(default)s)")
    parser.add_argument("--scene", help="scene (default: the first bundled scene)")
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write the figures as JSON")
    parser.add_argument("--scene-after-panels", type=float, metavar="SECONDS",
                        help="send the 3D view's update this long after the panels' "
                        f"(default {DEFAULTS.scene_after_panels_s}; 0 sends both at once)")
    parser.add_argument("--width", type=int, metavar="W", help="camera width (default: the camera's, 512)")
    parser.add_argument("--height", type=int, metavar="H",
                        help="camera height (default: the camera's, 288); --width 1920 --height 1080 is the paper's")
    parser.set_defaults(handler=_perf)
    lab = subparsers.add_parser(
        "lab-perf", help="measure the teaching lab: What-if change -> updated images in headless Chromium",
        description="Start a console with the oracle, change a What-if control from headless Chromium and "
        "report the time until both what-if images are on screen. Needs Debian's chromium.")
    lab.add_argument("--changes", type=int, default=20, help="changes to time per control (default %(default)s)")
    lab.add_argument("--control", nargs="+", default=["fov", "navigability", "colour"],
                     choices=["fov", "navigability", "colour"], help="which controls to change (default: all)")
    lab.add_argument("--scene", help="scene (default: the first bundled scene)")
    lab.add_argument("--json", type=Path, metavar="FILE", help="also write the figures as JSON")
    lab.set_defaults(handler=lambda args: __import__("vlmnav_app.bench.lab_perf", fromlist=["main"]).main(
        args.changes, tuple(args.control), args.json, args.scene))


def _serve(args: argparse.Namespace) -> int:
    import os
    import sys

    from vlmnav_app.web.access import TOKEN_ENV, is_loopback, resolve_token

    token = resolve_token(args.host, args.token, os.environ)  # a missing one: exit 2 before any import
    if not is_loopback(args.host):
        print(f"warning: --host {args.host} makes the console reachable from other machines; "
              f"only browsers with the access token (--token or {TOKEN_ENV}) get in", file=sys.stderr)

    from .serve import serve_forever
    from vlmnav_app.web.origin import allowed_host_name

    episode = episode_settings_from_args(args)  # a bad value: one line, before the server starts

    settings = ConsoleSettings(
        host=args.host,
        token=token,
        allowed_hosts=tuple(allowed_host_name(name) for name in args.allow_host),
        port=args.port,
        scene=scene_with_up(args.scene, args.up),
        episode=episode,
        record_dir=args.record,
        mode=args.mode,
        seed=args.seed,
        sessions=session_settings_from_args(args),
    )
    return serve_forever(settings, port_fallback=args.port_fallback, study=args.study)


def _report(args: argparse.Namespace) -> int:
    from vlmnav_app.studies.report import is_study

    if is_study(args.directory):  # written by `serve --study` (docs/STUDIES.md)
        from vlmnav_app.studies.cli import report_study

        return report_study(args.directory, csv_path=args.csv, parquet_path=args.parquet, against=args.against)
    if args.against:
        raise UserError(f"{args.directory} is not a study directory (no study.json): --against is for studies")
    if args.csv or args.parquet:
        raise UserError(f"{args.directory} is not a study directory (no study.json): use --export FILE")
    from .report import export, format_summary, load_recording, summarise

    recording = load_recording(args.directory)
    print(format_summary(recording, summarise(recording)))
    if args.export:
        rows = export(recording, args.export)
        print(f"exported {rows} rows to {args.export}")
    return 0


def _perf(args: argparse.Namespace) -> int:
    from vlmnav_app.bench.console_perf import main as perf_main

    if args.scene_after_panels is not None and not 0 <= args.scene_after_panels <= 1:
        raise UserError("--scene-after-panels must be between 0 and 1 second")
    if (args.width is None) != (args.height is None):
        raise UserError("--width and --height: give both, or neither")
    for name in ("width", "height"):
        value = getattr(args, name)
        if value is not None and not 16 <= value <= 4096:
            raise UserError(f"--{name} must be between 16 and 4096 pixels, got {value}")
    return perf_main(steps=args.steps, scene=args.scene, json_path=args.json,
                     scene_after_panels_s=args.scene_after_panels, width=args.width, height=args.height)
