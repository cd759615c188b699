"""`vlmnav-app perf sim`: the simulator's timings."""

from __future__ import annotations

import argparse

from vlmnav_app.errors import UserError


def perf_subparsers(subparsers):
    """The `perf` command's own subparsers, created on first use: every part may add its
    `vlmnav-app perf <target>` here without clashing with the others."""
    perf = subparsers.choices.get("perf")
    if perf is None:
        perf = subparsers.add_parser("perf", help="measure timings", description="Measure timings.")
        perf.set_defaults(handler=lambda args: perf.print_help())
        perf._perf_targets = perf.add_subparsers(dest="perf_target", metavar="TARGET")
    return perf._perf_targets


def register(subparsers) -> None:
    sim = perf_subparsers(subparsers).add_parser(
        "sim",
        help="render and step times of the simulator",
        description="Median render (RGB + depth + mask) and step (collision-checked move + render) "
        "times at several resolutions, on seeded navigable poses of one scene.",
    )
    sim.add_argument("--repeats", type=int, default=15, help="poses per resolution (default 15)")
    sim.add_argument("--scene", default="family_flat", help="bundled scene name or scene JSON path")
    sim.add_argument(
        "--resolutions",
        default=None,
        help="comma-separated WxH list (default 320x240,512x288,640x360,640x480,960x540,1280x720,1920x1080)",
    )
    sim.add_argument("--renderer", choices=("tiny", "egl"), default="tiny", help="pybullet renderer")
    sim.set_defaults(handler=_perf_sim)


def _parse_resolutions(text: str | None):
    from .perf import RESOLUTIONS

    if not text:
        return RESOLUTIONS
    out = []
    for item in text.split(","):
        try:
            w, h = (int(v) for v in item.lower().split("x"))
        except ValueError:
            raise UserError(f"--resolutions: {item!r} is not WIDTHxHEIGHT") from None
        out.append((w, h))
    return tuple(out)


def _perf_sim(args: argparse.Namespace) -> int:
    from datetime import date

    from .perf import machine_line, run
    from vlmnav_app.scenes.catalog import load_named

    if args.repeats < 1:
        raise UserError("--repeats must be at least 1")
    resolutions = _parse_resolutions(args.resolutions)
    scene = load_named(args.scene)
    print(f"scene {args.scene}, renderer {args.renderer}, {args.repeats} poses each; {machine_line()}; {date.today()}")
    print("median wall-clock ms (and process CPU ms, less distorted when the machine is busy)")
    print(f"{'resolution':>11}  {'render':>7}  {'(cpu)':>7}  {'step':>7}  {'(cpu)':>7}  {'move':>6}")
    for t in run(scene, args.repeats, resolutions, renderer=args.renderer):
        print(
            f"{t.width:>5}x{t.height:<5}  {t.render_ms:7.1f}  {t.render_cpu_ms:7.1f}  "
            f"{t.step_ms:7.1f}  {t.step_cpu_ms:7.1f}  {t.move_ms:6.2f}",
            flush=True,
        )
    return 0
