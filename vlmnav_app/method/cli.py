"""`vlmnav-app perf-method`: the method's per-step pipeline time without the VLM call.

(`perf` belongs to the simulator; this is a separate top-level command.)
"""

from __future__ import annotations

import argparse

from vlmnav_app.errors import UserError

from vlmnav_app.plugins import METHODS, NAVIGABILITY_MODES


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "perf-method",
        help="time the method's pipeline per step (no VLM call)",
        description="Time one agent step without the VLM call - navigability, explored map, proposer, "
        "projection, prompts, JPEG encoding of the images sent, decide with an instant offline "
        "policy, commit - on synthetic observations of a demo room. Prints a table of medians.",
    )
    parser.add_argument("--resolutions", default="512x288,640x360,640x480,1280x720,1920x1080", help="comma-separated WxH list (default: %(default)s)")
    parser.add_argument("--steps", type=int, default=30, help="timed steps per resolution (default: %(default)s)")
    parser.add_argument("--method", choices=METHODS.names(), default=METHODS.names()[0], help="agent (default: %(default)s)")
    parser.add_argument("--mode", choices=NAVIGABILITY_MODES.names(), default=NAVIGABILITY_MODES.names()[0], help="navigability mode for vlmnav (default: %(default)s)")
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    parser.set_defaults(handler=run)


def parse_resolutions(text: str) -> list[tuple[int, int]]:
    sizes = []
    for item in text.split(","):
        try:
            width, height = (int(v) for v in item.lower().strip().split("x"))
        except ValueError:
            raise UserError(f"--resolutions: {item.strip()!r} is not WIDTHxHEIGHT (e.g. 640x360)") from None
        if not (16 <= width <= 4096 and 16 <= height <= 4096):
            raise UserError(f"--resolutions: {width}x{height} is outside 16..4096 pixels per side")
        sizes.append((width, height))
    return sizes


def run(args: argparse.Namespace) -> int:
    if args.steps < 1:
        raise UserError("--steps must be at least 1")
    sizes = parse_resolutions(args.resolutions)
    from vlmnav_app.bench import method_perf as perf  # heavy imports stay out of --help

    results = []
    for width, height in sizes:
        results.append(perf.measure(args.method, width, height, args.steps, args.mode))
        print(f"measured {width}x{height}: median total {results[-1].median('total'):.1f} ms", flush=True)
    print(perf.format_table(results))
    if args.json:
        import json

        try:
            with open(args.json, "w", encoding="utf-8") as handle:
                json.dump([r.to_json() for r in results], handle, indent=2)
        except OSError as error:
            raise UserError(f"--json: cannot write {args.json}: {error.strerror}") from None
    return 0
