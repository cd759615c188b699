"""`vlmnav-app console-perf`: the time from a Step click to the updated images on screen in
the browser, and the websocket bytes the browser receives per step, with the oracle (no VLM
call) at the default camera resolution.

Everything is measured on the page's clock. A capturing `pointerdown` listener stamps the
click. A MutationObserver stamps each sidebar image's new `src` (viser swaps blob URLs when an
image changes) and, once that image is decoded, the end of the next drawn frame: the image is
on screen. Latency = the later of the two images (annotated view, explored map) on screen
minus the click; the time until both new `src`s are set is reported beside it. The 3D view's
update is stamped from viser's scene-tree store (its first change after the click, and the end
of the frame that drew it). Bytes = the websocket frames received from just before the click
until the step has settled.

Steps are paced like a person stepping through an episode: each click waits `pause_ms` after
the previous step's 3D view was drawn, so that viser's settle frames (it keeps drawing for
250 ms after each scene change) have ended.
"""

from __future__ import annotations

import json
import statistics
import time
from dataclasses import replace
from pathlib import Path

from vlmnav_app.console.app import ConsoleApp
from vlmnav_app.web.server_pieces import quiet_server
from vlmnav_app.web.serve_settings import console_settings
from vlmnav_app.testing.browser import headless_chromium, wait_connected

ANNOTATED_LABEL = "What the VLM sees (annotated)"
MAP_LABEL = "Explored map (top-down)"
PAUSE_MS = 600

# The 3D view: every change of viser's scene-tree store, and the end of the frame it is drawn in
# (the store changes inside the frame's callback, before the draw; a task queued from there
# runs after that frame).
SCENE_JS = """
(() => {
  window.__sceneChanges = [];
  const hook = () => {
    const tree = window.__viserSceneTree;
    if (!tree || !tree.getState()['/agent/camera']) { setTimeout(hook, 50); return; }
    tree.subscribe(() => {
      const change = {t: performance.now(), drawn: null};
      window.__sceneChanges.push(change);
      setTimeout(() => { change.drawn = performance.now(); }, 0);
    });
  };
  hook();
})();
"""


def measure(steps: int = 20, scene: str | None = None, scene_after_panels_s: float | None = None,
            pause_ms: int = PAUSE_MS, width: int | None = None, height: int | None = None) -> dict:
    settings = console_settings(port=0, vlm="oracle", scene=scene, mode="auto", max_steps=10_000,
                                width=width, height=height)
    if scene_after_panels_s is not None:
        settings = replace(settings, scene_after_panels_s=scene_after_panels_s)
    app = ConsoleApp(settings, server=quiet_server("127.0.0.1", 0))
    rows: list[dict] = []
    camera = f"{app.session.env.camera.width}x{app.session.env.camera.height}"
    try:
        with headless_chromium() as page:
            received: list[int] = []
            page.on("websocket", lambda ws: ws.on("framereceived", lambda payload: received.append(_size(payload))))
            page.add_init_script(SCENE_JS)
            page.goto(f"http://127.0.0.1:{app.server.get_port()}")
            wait_connected(page)
            step_button = page.get_by_role("button", name="Step", exact=True)
            step_button.wait_for()
            page.wait_for_timeout(1500)  # let the initial scene replay finish
            while len(rows) < steps:
                if app.session.counters.done:
                    episode = app.new_episode()
                    assert episode is not None  # None means busy: no job runs between the bench's steps
                    episode.result()
                    page.wait_for_timeout(1000)
                marks = page.evaluate("[window.__imgChanges.length, window.__clicks.length, window.__sceneChanges.length]")
                bytes_before = len(received)
                step_button.click()
                _wait_idle(app)
                if app.session.counters.done:
                    continue  # the stop step shows no new view: not a timed step
                _wait_step_drawn(page, marks, app)
                page.wait_for_timeout(pause_ms)
                row = page.evaluate(
                    """([[n, c, s], labels]) => {
                        const click = window.__clicks.slice(c).find(k => k.label === 'Step').t;
                        const images = labels.map(l => window.__imgChanges.slice(n).find(x => x.label === l));
                        const scene = window.__sceneChanges.slice(s)[0];
                        const o = performance.timeOrigin;
                        return {src: Math.max(...images.map(x => x.t)) - click,
                                images: Math.max(...images.map(x => x.painted)) - click,
                                scene: scene.drawn - click, epoch: [o + click, o + Math.max(...images.map(x => x.t)),
                                                                    o + Math.max(...images.map(x => x.painted))]};
                    }""",
                    [marks, [ANNOTATED_LABEL, MAP_LABEL]],
                )
                wall_ms, cpu_ms = app.job_times_ms[-1]
                row.update(server_ms=wall_ms, server_cpu_ms=cpu_ms, bytes=sum(received[bytes_before:]))
                row.update(_parts(row.pop("epoch"), app.job_marks[-1]))
                rows.append(row)
    finally:
        app.close()
    column = lambda key: [row[key] for row in rows]  # noqa: E731
    return {
        "steps": steps,
        "scene": app.session.scene_name,
        "camera": camera,
        "scene_after_panels_s": settings.scene_after_panels_s,
        "pause_ms": pause_ms,
        "click_to_images_ms_median": statistics.median(column("images")),
        "click_to_images_ms_p90": _percentile(column("images"), 0.9),
        "click_to_images_ms_all": [round(v, 1) for v in column("images")],
        "click_to_src_ms_median": statistics.median(column("src")),
        "click_to_scene_ms_median": statistics.median(column("scene")),
        "server_job_ms_median": statistics.median(column("server_ms")),
        "server_job_cpu_ms_median": statistics.median(column("server_cpu_ms")),
        "parts_ms_median": {part: statistics.median(column(part)) for part in PARTS},
        "bytes_per_step_median": statistics.median(column("bytes")),
        "bytes_per_step_all": column("bytes"),
    }


# Click-to-images in parts, on the one clock (the page's timeOrigin + now against time.time()).
PARTS = {"to the server": ("click", "job_start"), "server step": ("job_start", "action_end"),
         "view + encode": ("action_end", "panels_drawn"), "send": ("panels_drawn", "panels_sent"),
         "websocket + page": ("panels_sent", "src"), "browser decode + paint": ("src", "painted")}


def _parts(epoch_ms: list[float], marks: dict[str, float]) -> dict[str, float]:
    moments = {"click": epoch_ms[0] / 1000, "src": epoch_ms[1] / 1000, "painted": epoch_ms[2] / 1000, **marks}
    return {part: 1000 * (moments[b] - moments[a]) for part, (a, b) in PARTS.items()}


def _wait_idle(app, timeout_s: float = 60.0) -> None:
    """Until the console has started and finished the clicked step."""
    deadline = time.monotonic() + timeout_s
    time.sleep(0.05)
    while (app.worker.busy or app.session.status in ("thinking", "moving")) and time.monotonic() < deadline:
        time.sleep(0.01)


def _wait_step_drawn(page, marks: list[int], app) -> None:
    """Until both sidebar images are on screen and the 3D view has been redrawn."""
    try:
        page.wait_for_function(
            """([[n, c, s], labels]) => {
                const changes = window.__imgChanges.slice(n);
                const scene = window.__sceneChanges.slice(s);
                return labels.every(l => changes.some(x => x.label === l && x.painted !== null))
                    && scene.length > 0 && scene[0].drawn !== null;
            }""",
            arg=[marks, [ANNOTATED_LABEL, MAP_LABEL]],
            timeout=30_000,
        )
    except Exception:
        changes = page.evaluate("window.__imgChanges").__getitem__(slice(marks[0], None))
        raise RuntimeError(f"the view did not update after a Step click: image changes {changes}; "
                           f"episode step {app.session.counters.steps}, status {app.session.status}, "
                           f"done {app.session.counters.done}") from None


def _size(payload) -> int:
    return len(payload) if isinstance(payload, (bytes, bytearray, str)) else 0


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main(steps: int = 20, scene: str | None = None, json_path: Path | None = None,
         scene_after_panels_s: float | None = None, width: int | None = None, height: int | None = None) -> int:
    figures = measure(steps=steps, scene=scene, scene_after_panels_s=scene_after_panels_s, width=width, height=height)
    print(f"console perf: {figures['steps']} steps, scene {figures['scene']}, camera {figures['camera']}, oracle, "
          f"3D view sent {figures['scene_after_panels_s'] * 1000:.0f} ms after the panels")
    print(f"  Step click -> both images on screen: median {figures['click_to_images_ms_median']:.0f} ms, "
          f"p90 {figures['click_to_images_ms_p90']:.0f} ms "
          f"(new src set in the page: median {figures['click_to_src_ms_median']:.0f} ms)")
    print(f"  Step click -> 3D view redrawn: median {figures['click_to_scene_ms_median']:.0f} ms")
    print(f"  of which the server's step job (sim + method + drawing): median {figures['server_job_ms_median']:.0f} ms"
          f" wall, {figures['server_job_cpu_ms_median']:.0f} ms CPU of the worker thread")
    print("  click -> images in parts (medians): " + ", ".join(f"{part} {ms:.0f} ms" for part, ms in figures["parts_ms_median"].items()))
    print(f"  websocket bytes received per step: median {figures['bytes_per_step_median'] / 1024:.1f} KiB")
    if json_path:
        json_path.write_text(json.dumps(figures, indent=2))
    return 0
