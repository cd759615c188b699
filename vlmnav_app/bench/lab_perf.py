"""`vlmnav-app lab-perf`: the time from a What-if change in the browser to the updated what-if
images on screen, with the oracle at the default camera resolution.

Same clocks as `console-perf` (bench/console_perf.py): the page's own; the change is stamped by a
capturing listener at the pointer press: on the FOV slider's track (alternately at 55% and 75%
of it, about 110 and 127 deg: a re-render of the same pose) or on a dropdown option
(navigability mode, arrow colour); the images are stamped once decoded and the next frame drawn. Latency = the later
of the what-if images the change alters (annotated view, and the explored map unless only the
arrows' style changed) on screen minus the input."""

from __future__ import annotations

import json
import statistics
from pathlib import Path

from vlmnav_app.console.app import ConsoleApp
from vlmnav_app.web.server_pieces import quiet_server
from vlmnav_app.web.serve_settings import console_settings
from vlmnav_app.lab.ui.whatif import ANNOTATED_LABEL, MAP_LABEL
from vlmnav_app.testing.browser import headless_chromium, wait_connected

INPUT_JS = """
(() => {
  window.__inputs = [];
  const stamp = (e) => window.__inputs.push({t: performance.now(), kind: e.type});
  document.addEventListener('pointerdown', (e) => {
    if (e.target.closest && e.target.closest('[role=option], [class*=Slider-root]')) stamp(e);
  }, true);
})();
"""
CONTROLS = ("fov", "navigability", "colour")
# The images each control changes (an arrow colour leaves the explored map as it was: not resent).
CHANGED = {"fov": (ANNOTATED_LABEL, MAP_LABEL), "navigability": (ANNOTATED_LABEL, MAP_LABEL), "colour": (ANNOTATED_LABEL,)}
PAUSE_MS = 400


def measure(changes: int = 20, control: str = "fov", scene: str | None = None) -> dict:
    app = ConsoleApp(console_settings(port=0, vlm="oracle", scene=scene), server=quiet_server("127.0.0.1", 0))
    rows = []
    try:
        with headless_chromium() as page:
            page.add_init_script(INPUT_JS)
            page.goto(f"http://127.0.0.1:{app.server.get_port()}")
            wait_connected(page)
            page.get_by_role("button", name="Step", exact=True).wait_for()
            page.get_by_role("tab", name="What if").click()
            page.wait_for_timeout(1500)
            for index in range(changes):
                marks = page.evaluate("[window.__imgChanges.length, window.__inputs.length]")
                _change(page, control, index)
                _wait_drawn(page, marks, CHANGED[control])
                rows.append(page.evaluate(
                    """([[n, i], labels]) => {
                        const input = window.__inputs[i].t;
                        const images = labels.map(l => window.__imgChanges.slice(n).find(x => x.label === l));
                        return {images: Math.max(...images.map(x => x.painted)) - input,
                                src: Math.max(...images.map(x => x.t)) - input};
                    }""", [marks, list(CHANGED[control])]))
                page.wait_for_timeout(PAUSE_MS)
        camera = f"{app.session.env.camera.width}x{app.session.env.camera.height}"
    finally:
        app.close()
    images = [r["images"] for r in rows]
    return {"control": control, "changes": changes, "scene": app.session.scene_name, "camera": camera,
            "change_to_images_ms_median": statistics.median(images),
            "change_to_images_ms_p90": sorted(images)[min(len(images) - 1, int(0.9 * len(images)))],
            "change_to_src_ms_median": statistics.median(r["src"] for r in rows),
            "change_to_images_ms_all": [round(v, 1) for v in images]}


def _change(page, control: str, index: int) -> None:
    if control == "fov":
        # A click on the slider's track (arrow keys would also move viser's 3D camera).
        thumb = next(s for s in page.get_by_role("slider").all() if s.get_attribute("aria-valuemax") == "150")
        track = thumb.locator("xpath=ancestor::*[contains(@class, 'Slider-root')][1]")
        box = track.bounding_box()
        page.mouse.click(box["x"] + box["width"] * (0.55 if index % 2 == 0 else 0.75), box["y"] + box["height"] / 2)
        return
    label, options = {"navigability": ("Navigability mode", ("ray", "footprint")),
                      "colour": ("Arrow colour", ("blue", "red (paper)"))}[control]
    page.get_by_label(label, exact=True).first.click()
    page.get_by_role("option", name=options[index % 2], exact=True).click()


def _wait_drawn(page, marks, labels) -> None:
    page.wait_for_function(
        """([[n, i], labels]) => window.__inputs.length > i && labels.every(
            l => window.__imgChanges.slice(n).some(x => x.label === l && x.painted !== null))""",
        arg=[marks, list(labels)], timeout=30_000)


def main(changes: int, controls: tuple[str, ...], json_path: Path | None = None, scene: str | None = None) -> int:
    results = []
    for control in controls:
        figures = measure(changes, control, scene)
        results.append(figures)
        print(f"lab perf: {control}, {changes} changes, scene {figures['scene']}, camera {figures['camera']}, oracle: "
              f"change -> both what-if images on screen median {figures['change_to_images_ms_median']:.0f} ms, "
              f"p90 {figures['change_to_images_ms_p90']:.0f} ms (new src set: {figures['change_to_src_ms_median']:.0f} ms)")
    if json_path:
        json_path.write_text(json.dumps(results, indent=2))
    return 0
