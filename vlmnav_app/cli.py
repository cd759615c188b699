"""`vlmnav-app`: the command line. Each part registers its own subcommands; with no subcommand
the console starts (`vlmnav-app serve`)."""

from __future__ import annotations

import argparse
import importlib
import sys

from .errors import UserError
from .stop_signals import exit_status, install_stop_signals
from .terminal import for_terminal, guarded_streams

# Modules with `register(subparsers)`; each keeps heavy imports inside its handlers so that
# `--help` stays fast.
COMMAND_MODULES = (
    "vlmnav_app.console.cli",  # serve, report
    "vlmnav_app.scenes.cli",  # scenes list|validate|generate
    "vlmnav_app.runner.cli",  # episode
    "vlmnav_app.evaluation.cli",  # eval, episodes, sweep
    "vlmnav_app.sim.cli",  # perf
    "vlmnav_app.method.cli",  # perf-method
    "vlmnav_app.replay.cli",  # replay, export
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="vlmnav-app",
        description="VLMnav Console: a vision-language model drives a simulated robot. "
        "With no subcommand, starts the console (same as `vlmnav-app serve`).",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        # Every part is built: a module that fails to import is a broken install, and hiding it
        # (a subcommand silently missing) would only move the error somewhere less clear.
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    # a subparsers action's choices are a dict of the commands (typed as maybe None for other actions)
    commands = parser._subparsers._group_actions[0].choices if parser._subparsers else None
    known = set(commands or ())
    if (not argv or argv[0].startswith("-")) and "serve" in known and argv[:1] not in (["-h"], ["--help"]):
        argv = ["serve", *argv]
    args = parser.parse_args(argv)
    if not getattr(args, "handler", None):
        parser.print_help()
        return 0
    install_stop_signals()  # SIGTERM and SIGHUP clean up like Ctrl-C
    # pybullet's C extension prints a "build time" banner on import: not any command's output.
    from .web.quiet import import_pybullet_quietly

    import_pybullet_quietly()
    # Output names recorded ids, file names and scene names: no control character in them
    # reaches the terminal (terminal.py), whichever print forgot to escape its text.
    with guarded_streams():
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    try:
        return int(args.handler(args) or 0)
    except UserError as error:
        print(f"error: {for_terminal(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as interrupt:
        print("interrupted", file=sys.stderr)
        return exit_status(interrupt)


if __name__ == "__main__":
    sys.exit(main())
