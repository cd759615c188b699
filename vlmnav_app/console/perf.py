"""`vlmnav-app console-perf`: the time from a Step click to the updated images in the browser,
and the websocket bytes the browser receives per step, with the oracle (no VLM call) at the
default camera resolution.

Both ends are measured on the page's clock: a capturing `pointerdown` listener stamps the
click, a MutationObserver stamps each sidebar image's new `src` (viser swaps blob URLs when an
image changes). Latency = the later of the two images (annotated view, explored map) minus the
click. Bytes = the sizes of websocket frames received from just before the click until the
step's images have arrived and the Step button is enabled again.
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

from .browser import headless_chromium, wait_connected
from .settings import ConsoleSettings

ANNOTATED_LABEL = "What the VLM sees (annotated)"
MAP_LABEL = "Explored map (top-down)"


def measure(steps: int = 20, scene: str | None = None) -> dict:
    from .app import ConsoleApp, quiet_server

    app = ConsoleApp(ConsoleSettings(port=0, vlm="oracle", scene=scene, mode="auto", max_steps=10_000),
                     server=quiet_server("127.0.0.1", 0))
    latencies, frame_bytes, server_ms, server_cpu_ms = [], [], [], []
    camera = f"{app.session.env.camera.width}x{app.session.env.camera.height}"
    try:
        with headless_chromium() as page:
            received: list[int] = []
            page.on("websocket", lambda ws: ws.on("framereceived", lambda payload: received.append(_size(payload))))
            page.goto(f"http://127.0.0.1:{app.server.get_port()}")
            wait_connected(page)
            step_button = page.get_by_role("button", name="Step", exact=True)
            step_button.wait_for()
            page.wait_for_timeout(1500)  # let the initial scene replay finish
            while len(latencies) < steps:
                if app.session.counters.done:
                    app.new_episode().result()
                    page.wait_for_timeout(800)
                changes_before = page.evaluate("window.__imgChanges.length")
                clicks_before = page.evaluate("window.__clicks.length")
                bytes_before = len(received)
                step_button.click()
                _wait_idle(app)
                if app.session.counters.done:
                    continue  # the stop step shows no new view: not a timed step
                _wait_images(page, changes_before, app)
                page.wait_for_timeout(150)  # trailing messages of the same step
                times = page.evaluate(
                    """([n, c, labels]) => {
                        const click = window.__clicks.slice(c).find(k => k.label === 'Step');
                        const last = labels.map(l => window.__imgChanges.slice(n).find(x => x.label === l).t);
                        return [click.t, Math.max(...last)];
                    }""",
                    [changes_before, clicks_before, [ANNOTATED_LABEL, MAP_LABEL]],
                )
                latencies.append(times[1] - times[0])
                server_ms.append(app.job_times_ms[-1][0])
                server_cpu_ms.append(app.job_times_ms[-1][1])
                frame_bytes.append(sum(received[bytes_before:]))
    finally:
        app.close()
    return {
        "steps": steps,
        "scene": app.session.scene_name,
        "camera": camera,
        "click_to_images_ms_median": statistics.median(latencies),
        "click_to_images_ms_p90": _percentile(latencies, 0.9),
        "click_to_images_ms_all": [round(v, 1) for v in latencies],
        "server_job_ms_median": statistics.median(server_ms),
        "server_job_cpu_ms_median": statistics.median(server_cpu_ms),
        "bytes_per_step_median": statistics.median(frame_bytes),
        "bytes_per_step_all": frame_bytes,
    }


def _wait_idle(app, timeout_s: float = 60.0) -> None:
    """Until the console has started and finished the clicked step."""
    deadline = time.monotonic() + timeout_s
    time.sleep(0.05)
    while (app.worker.busy or app.session.status in ("thinking", "moving")) and time.monotonic() < deadline:
        time.sleep(0.01)


def _wait_images(page, changes_before: int, app) -> None:
    try:
        page.wait_for_function(
            """([n, labels]) => {
                const seen = new Set(window.__imgChanges.slice(n).map(c => c.label));
                return labels.every(l => seen.has(l));
            }""",
            arg=[changes_before, [ANNOTATED_LABEL, MAP_LABEL]],
            timeout=30_000,
        )
    except Exception:
        changes = page.evaluate("window.__imgChanges").__getitem__(slice(changes_before, None))
        raise RuntimeError(f"images did not update after a Step click: saw {changes}; "
                           f"episode step {app.session.counters.steps}, status {app.session.status}, "
                           f"done {app.session.counters.done}") from None


def _size(payload) -> int:
    return len(payload) if isinstance(payload, (bytes, bytearray, str)) else 0


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main(steps: int = 20, scene: str | None = None, json_path: Path | None = None) -> int:
    figures = measure(steps=steps, scene=scene)
    print(f"console perf: {figures['steps']} steps, scene {figures['scene']}, camera {figures['camera']}, oracle")
    print(f"  Step click -> both images updated: median {figures['click_to_images_ms_median']:.0f} ms, "
          f"p90 {figures['click_to_images_ms_p90']:.0f} ms")
    print(f"  of which the server's step job (sim + method + drawing): median {figures['server_job_ms_median']:.0f} ms"
          f" wall, {figures['server_job_cpu_ms_median']:.0f} ms CPU of the worker thread")
    print(f"  websocket bytes received per step: median {figures['bytes_per_step_median'] / 1024:.1f} KiB")
    if json_path:
        json_path.write_text(json.dumps(figures, indent=2))
    return 0
