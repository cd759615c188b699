"""`vlmnav-app replay-perf RUN`: the replay's step-change latency in the browser, the export
time and size per step of each format, and the stored bytes per step.

Latency, on the page's clock as `console-perf` measures it: from the Next step button's
`pointerdown` until both sidebar images (annotated view, explored map) have their new `src`,
are decoded and the next frame has been drawn. Two ways of sending a step's images are timed
side by side: the stored JPEG bytes as they are (what the replay does) and, as the baseline,
decoding them and letting viser re-encode (its `image` setter, what a console panel does).
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import numpy as np

from vlmnav_app.core.recorder import Recorder
from vlmnav_app.web.episode_session import EpisodeSession
from vlmnav_app.web.serve_settings import console_settings
from vlmnav_app.replay import app as app_module
from vlmnav_app.replay.exports import EXPORT_FORMATS, export_episode
from vlmnav_app.replay.reader import ReplayRun, open_run
from vlmnav_app.replay.settings import ReplaySettings
from vlmnav_app.testing.browser import headless_chromium, wait_connected
from vlmnav_app.vlm.images import decode_jpeg
from vlmnav_app.web.images import placeholder

ANNOTATED_LABEL = "What the VLM saw (annotated; executed arrow highlighted)"
MAP_LABEL = "Explored map (top-down)"
NEXT_LABEL = "Next step (right arrow)"
PAUSE_MS = 600


def _reencoding_show(handle, path, missing, width):
    """The baseline: decode the stored JPEG and let viser encode it again."""
    handle.image = decode_jpeg(path.read_bytes()) if path is not None else placeholder(width, width * 9 // 16, missing)


def browser_latency(run: ReplayRun, steps: int, reencode: bool = False, pause_ms: int = PAUSE_MS,
                    settings=None) -> list[float]:
    original = app_module.show_jpeg
    if reencode:
        app_module.show_jpeg = _reencoding_show
    replay = app_module.ReplayApp(run, settings or ReplaySettings(port=0),
                                  server=app_module.replay_server("127.0.0.1", 0))
    times: list[float] = []
    try:
        with headless_chromium() as page:
            page.goto(f"http://127.0.0.1:{replay.server.get_port()}")
            wait_connected(page)
            button = page.get_by_role("button", name=NEXT_LABEL)
            button.wait_for()
            page.wait_for_timeout(1500)
            episodes = iter(run.episodes)
            while len(times) < steps:
                shown = replay.episode
                assert shown is not None  # the app opens on the run's first episode
                if replay.position >= len(shown.steps) - 1:
                    episode = next(episodes, None)
                    if episode is None:
                        break
                    replay.select(episode.id)
                    page.wait_for_timeout(1000)
                    continue
                marks = page.evaluate("[window.__imgChanges.length, window.__clicks.length]")
                button.click()
                page.wait_for_function(
                    """([[n, c], labels]) => labels.every(l => window.__imgChanges.slice(n)
                           .some(x => x.label === l && x.painted !== null))""",
                    arg=[marks, [ANNOTATED_LABEL, MAP_LABEL]], timeout=30_000)
                times.append(page.evaluate(
                    """([[n, c], labels]) => {
                        const click = window.__clicks.slice(c).find(k => k.label.startsWith('Next step')).t;
                        const images = labels.map(l => window.__imgChanges.slice(n).find(x => x.label === l));
                        return Math.max(...images.map(x => x.painted)) - click;
                    }""", [marks, [ANNOTATED_LABEL, MAP_LABEL]]))
                page.wait_for_timeout(pause_ms)
    finally:
        replay.close()
        app_module.show_jpeg = original
    return times


def export_figures(run: ReplayRun, out_dir: Path) -> dict[str, dict[str, float]]:
    episode = max(run.episodes, key=lambda e: len(e.steps))
    figures = {}
    for suffix in EXPORT_FORMATS:
        out = out_dir / f"episode{suffix}"
        started = time.perf_counter()
        export_episode(run, episode, out)
        seconds = time.perf_counter() - started
        figures[suffix[1:]] = {"steps": len(episode.steps), "seconds": seconds,
                               "ms_per_step": 1000 * seconds / len(episode.steps),
                               "bytes": out.stat().st_size, "kib_per_step": out.stat().st_size / 1024 / len(episode.steps)}
    return figures


def stored_bytes(run: ReplayRun) -> dict[str, float]:
    """What the run keeps per step: the JPEGs by kind and the step line."""
    steps = [s for e in run.episodes for s in e.steps]
    by_kind: dict[str, list[int]] = {}
    for step in steps:
        for kind, path in step.images.items():
            by_kind.setdefault(kind, []).append(path.stat().st_size)
    line = [len(json.dumps(s.line)) for s in steps]
    return {"steps": len(steps), **{f"{k}_kib": float(np.mean(v)) / 1024 for k, v in sorted(by_kind.items())},
            "images_kib": sum(float(np.mean(v)) for v in by_kind.values()) / 1024,
            "line_kib": float(np.mean(line)) / 1024}


def main(run_dir: Path, steps: int, json_path: Path | None) -> int:
    import tempfile

    run = open_run(run_dir)
    stored = stored_bytes(run)
    print(f"replay perf: {run.kind} run {run.path}, {len(run.episodes)} episode(s), {stored['steps']} steps")
    print("  stored per step: " + ", ".join(f"{k[:-4]} {v:.1f} KiB" for k, v in stored.items() if k.endswith("_kib")))
    with tempfile.TemporaryDirectory() as scratch:
        exports = export_figures(run, Path(scratch))
    for name, figure in exports.items():
        print(f"  export {name}: {figure['steps']} steps in {figure['seconds']:.2f} s ({figure['ms_per_step']:.0f} ms/step),"
              f" {figure['bytes'] / 1024:.0f} KiB ({figure['kib_per_step']:.1f} KiB/step)")
    cost = record_cost()
    print(f"  console auto step (oracle, sim + method): median {cost['without recording']:.0f} ms without recording, "
          f"{cost['recording']:.0f} ms recording every step for replay")
    latency = {}

    variants = (("stored bytes", False, ReplaySettings(port=0)),
                ("decode + re-encode (baseline)", True, ReplaySettings(port=0)),
                ("stored bytes, 3D view in the panels' batch (baseline)", False,
                 ReplaySettings(port=0, scene_after_panels_s=0.0)))
    for name, reencode, settings in variants:
        times = browser_latency(run, steps, reencode=reencode, settings=settings)
        latency[name] = {"median_ms": statistics.median(times), "p90_ms": sorted(times)[int(0.9 * (len(times) - 1))],
                         "steps": len(times), "all_ms": [round(t, 1) for t in times]}
        print(f"  Next step click -> both images on screen, {name}: median {latency[name]['median_ms']:.0f} ms, "
              f"p90 {latency[name]['p90_ms']:.0f} ms ({len(times)} steps)")
    if json_path:
        json_path.write_text(json.dumps({"stored": stored, "exports": exports, "record_cost_ms": cost,
                                         "latency": latency}, indent=2))
    return 0


def record_cost(steps: int = 15) -> dict[str, float]:
    """A console episode's auto step, without and with recording (which now keeps every step's
    replay data: three JPEGs, an explored-map render, four fsyncs): medians in ms."""
    import tempfile

    figures = {}
    with tempfile.TemporaryDirectory() as scratch:
        for name, recorder in (("without recording", None), ("recording", Recorder(Path(scratch) / "rec"))):
            session = EpisodeSession(console_settings(vlm="oracle", mode="auto", seed=5, max_steps=10_000), recorder)
            session.load()
            times: list[float] = []
            try:
                while len(times) < steps:
                    if session.counters.done:
                        session.new_episode()
                    started = time.perf_counter()
                    session.auto_step()
                    times.append(1000 * (time.perf_counter() - started))
            finally:
                session.close()
            figures[name] = statistics.median(times)
    return figures
