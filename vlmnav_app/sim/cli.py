"""`vlmnav-app perf sim`: the simulator's timings."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from vlmnav_app.errors import UserError

if TYPE_CHECKING:  # imported where the bar is made: `--help` does not load tqdm
    from tqdm import tqdm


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
        "times at several resolutions, on seeded navigable poses of one scene, for several "
        "renderers side by side (they take turns on every pose).",
    )
    sim.add_argument("--repeats", type=int, default=15, help="poses per resolution (default 15)")
    sim.add_argument("--scene", default="family_flat", help="bundled scene name or scene JSON path")
    sim.add_argument(
        "--resolutions",
        default=None,
        help="comma-separated WxH list, or 'all' for 320x240 ... 1920x1080 (default 512x288,1920x1080)",
    )
    sim.add_argument(
        "--renderers",
        default="gl,tiny",
        help="comma-separated renderers to compare: gl (OpenGL via EGL), tiny (pybullet's "
        "TinyRenderer), egl (pybullet's EGL plugin) (default gl,tiny)",
    )
    sim.set_defaults(handler=_perf_sim)


def _parse_resolutions(text: str | None):
    from vlmnav_app.bench.sim_perf import ALL_RESOLUTIONS, RESOLUTIONS

    if not text:
        return RESOLUTIONS
    if text == "all":
        return ALL_RESOLUTIONS
    out = []
    for item in text.split(","):
        try:
            w, h = (int(v) for v in item.lower().split("x"))
        except ValueError:
            raise UserError(f"--resolutions: {item!r} is not WIDTHxHEIGHT") from None
        out.append((w, h))
    return tuple(out)


def _parse_renderers(text: str) -> tuple[str, ...]:
    from .renderers import check_renderer

    names = tuple(name.strip() for name in text.split(",") if name.strip())
    if not names:
        raise UserError("--renderers: name at least one renderer")
    return tuple(check_renderer(name, source="--renderers") for name in names)


def _perf_sim(args: argparse.Namespace) -> int:
    import os
    from datetime import date

    from vlmnav_app.bench.sim_perf import machine_line, run_by_resolution
    from vlmnav_app.scenes.catalog import load_named

    if args.repeats < 1:
        raise UserError("--repeats must be at least 1")
    resolutions = _parse_resolutions(args.resolutions)
    renderers = _parse_renderers(args.renderers)
    scene = load_named(args.scene)
    print(f"scene {args.scene}, {args.repeats} poses each, renderers take turns on each pose")
    print(f"{machine_line()}; {date.today()}")
    print("median wall-clock ms (and process CPU ms, less distorted when the machine is busy)")
    print(f"{'resolution':>11}  {'renderer':>8}  {'render':>7}  {'(cpu)':>7}  {'step':>7}  {'(cpu)':>7}  {'move':>6}  {'x':>5}",
          flush=True)
    baseline: dict[tuple[int, int], float] = {}
    progress = _Progress(resolutions, args.repeats, renderers)
    timings = (t for ts in run_by_resolution(scene, args.repeats, resolutions, renderers=renderers,
                                             on_pose=progress.pose) for t in ts)
    for t in timings:
        key = (t.width, t.height)
        baseline.setdefault(key, t.render_ms)
        ratio = t.render_ms / baseline[key] if baseline[key] > 0 else float("nan")
        print(
            f"{t.width:>5}x{t.height:<5}  {t.renderer:>8}  {t.render_ms:7.1f}  {t.render_cpu_ms:7.1f}  "
            f"{t.step_ms:7.1f}  {t.step_cpu_ms:7.1f}  {t.move_ms:6.2f}  {ratio:5.2f}",
            flush=True,
        )
    progress.close()
    print("x: this renderer's render time / the first one's (slower shows > 1)")
    print(f"load average after: {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    return 0


class _Progress:
    """A progress line on stderr per resolution (poses done), so that a run of minutes is
    never silent; the table on stdout stays clean."""

    def __init__(self, resolutions, repeats: int, renderers) -> None:
        self.resolutions, self.repeats, self.renderers = resolutions, repeats, ", ".join(renderers)
        self.bar: tqdm | None = None
        self.index = -1

    def pose(self, index: int, done: int) -> None:
        import sys

        from tqdm import tqdm

        if index != self.index:
            self.close()
            w, h = self.resolutions[index]
            self.index = index
            self.bar = tqdm(total=self.repeats, desc=f"perf sim {w}x{h} ({self.renderers})", unit="pose",
                            file=sys.stderr, dynamic_ncols=True, mininterval=1.0)
        bar = self.bar
        assert bar is not None  # a resolution's first pose opens it; close() comes after the last pose
        bar.update(done - bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
