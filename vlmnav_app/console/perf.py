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
from pathlib import Path

from .browser import headless_chromium, wait_connected
from .settings import ConsoleSettings

ANNOTATED_LABEL = "What the VLM sees (annotated)"
MAP_LABEL = "Explored map (top-down)"


def measure(steps: int = 20, scene: str | None = None) -> dict:
    from .app import ConsoleApp, quiet_server

    app = ConsoleApp(ConsoleSettings(port=0, vlm="oracle", scene=scene, mode="auto", max_steps=10_000),
                     server=quiet_server("127.0.0.1", 0))
    latencies, frame_bytes = [], []
    try:
        with headless_chromium() as page:
            received: list[int] = []
            page.on("websocket", lambda ws: ws.on("framereceived", lambda payload: received.append(_size(payload))))
            page.goto(f"http://127.0.0.1:{app.server.get_port()}")
            wait_connected(page)
            step_button = page.get_by_role("button", name="Step", exact=True)
            step_button.wait_for()
            page.wait_for_timeout(1500)  # let the initial scene replay finish
            for _ in range(steps):
                if app.session.counters.done:
                    app.new_episode().result()
                    page.wait_for_timeout(800)
                changes_before = page.evaluate("window.__imgChanges.length")
                clicks_before = page.evaluate("window.__clicks.length")
                bytes_before = len(received)
                step_button.click()
                page.wait_for_function(
                    """([n, labels]) => {
                        const seen = new Set(window.__imgChanges.slice(n).map(c => c.label));
                        return labels.every(l => seen.has(l));
                    }""",
                    arg=[changes_before, [ANNOTATED_LABEL, MAP_LABEL]],
                    timeout=30_000,
                )
                page.wait_for_function("() => !Array.from(document.querySelectorAll('button')).find("
                                       "b => b.innerText.trim() === 'Step' && b.disabled)", timeout=30_000)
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
                frame_bytes.append(sum(received[bytes_before:]))
    finally:
        app.close()
    camera = app.session.env.camera if app.session.env is not None else None
    return {
        "steps": steps,
        "scene": app.session.scene_name,
        "camera": f"{camera.width}x{camera.height}" if camera else "default",
        "click_to_images_ms_median": statistics.median(latencies),
        "click_to_images_ms_p90": _percentile(latencies, 0.9),
        "click_to_images_ms_all": [round(v, 1) for v in latencies],
        "bytes_per_step_median": statistics.median(frame_bytes),
        "bytes_per_step_all": frame_bytes,
    }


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
    print(f"  websocket bytes received per step: median {figures['bytes_per_step_median'] / 1024:.1f} KiB")
    if json_path:
        json_path.write_text(json.dumps(figures, indent=2))
    return 0
