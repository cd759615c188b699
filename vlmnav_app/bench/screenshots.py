"""Regenerate the console screenshots in docs/ (headless Chromium, the oracle, a bundled scene).

    python -m vlmnav_app.bench.screenshots [OUT_DIR]     # default: docs/

console_auto.png      auto mode mid-episode, goal revealed in the 3D view
console_suggest.png   suggest mode after a human override, the next suggestion highlighted
console_pipeline.png  the Pipeline tab: depth, floor mask, rays, grid, final proposals, prompt, answer
console_image_goal.png  an uploaded goal image located by the object picked for it
"""

from __future__ import annotations

import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from vlmnav_app.console.app import ConsoleApp
from vlmnav_app.web.server_pieces import quiet_server
from vlmnav_app.web.static_files import static_dir
from vlmnav_app.web.serve_settings import console_settings
from vlmnav_app.scenes.goals import object_choices
from vlmnav_app.testing.browser import headless_chromium, wait_connected

VIEWPORT = (1600, 900)


def _close_notifications(page) -> None:
    """Software WebGL warnings and the like: not part of what a user with a GPU sees."""
    for button in page.locator(".mantine-Notification-closeButton").all():
        try:
            button.click(timeout=2000)
        except Exception:
            pass


def _settle(page, app, ms: int = 1200) -> None:
    while app.worker.busy:
        page.wait_for_timeout(50)
    page.wait_for_timeout(ms)


def snap(page, app, path: Path) -> Path:
    """The page as it settles, without viser's notifications, into `path`."""
    _close_notifications(page)
    _settle(page, app)
    page.screenshot(path=str(path))
    return path


@contextmanager
def stepped_console(seed: int = 0, steps: int = 2, viewport=VIEWPORT) -> Iterator[tuple]:
    """(app, page): an oracle console on a free port, open in headless Chromium, `steps` steps
    into its episode; closed afterwards. The console's and the lab's screenshots start here."""
    app = ConsoleApp(console_settings(port=0, vlm="oracle", seed=seed), server=quiet_server("127.0.0.1", 0))
    try:
        with headless_chromium(viewport=viewport) as page:
            page.goto(f"http://127.0.0.1:{app.server.get_port()}")
            wait_connected(page)
            step = page.get_by_role("button", name="Step", exact=True)
            step.wait_for()
            for _ in range(steps):
                step.click()
                _settle(page, app, 300)
            yield app, page
    finally:
        app.close()


def take(out_dir: Path, seed: int = 0) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    with stepped_console(seed) as (app, page):
        page.get_by_role("tab", name="Goal").click()
        page.get_by_text("Reveal goal in 3D view").click()
        page.get_by_role("tab", name="Control").click()
        written.append(snap(page, app, out_dir / "console_auto.png"))

        page.get_by_label("Mode", exact=True).first.click()
        page.get_by_role("option", name="Suggest (VLM proposes, you decide)").click()
        _settle(page, app, 300)
        pending = app.session.pending
        other = next((c.number for c in pending.candidates if c.number != pending.vlm_choice), None)
        if other is not None:
            page.get_by_role("button", name=str(other), exact=True).click()
            _settle(page, app, 300)
        written.append(snap(page, app, out_dir / "console_suggest.png"))

        page.get_by_role("tab", name="Pipeline").click()
        page.get_by_text("Raw VLM answer").first.wait_for()
        page.get_by_text("Prompt sent to the VLM").first.click()  # open: the whole prompt, wrapped
        _settle(page, app)
        page.get_by_text("Parsed action:").first.scroll_into_view_if_needed()
        page.mouse.move(250, 500)
        page.mouse.wheel(0, 420)  # the prompt, not the stage images, fills the left panel
        _settle(page, app, 400)
        written.append(out_dir / "console_pipeline.png")
        page.screenshot(path=str(written[-1]))

        written.append(_located_upload(page, app, out_dir))
    return written


def _located_upload(page, app, out_dir: Path) -> Path:
    """An uploaded view of an object (a bundled example image, uploaded as a user would), then
    the object it shows picked: a located image goal."""
    page.get_by_role("tab", name="Agent view").click()
    page.get_by_role("tab", name="Goal").click()
    example = next(iter(app._examples.values()))
    if example.scene != app.session.scene_name:
        return out_dir / "console_image_goal.png"
    page.set_input_files("input[type=file]", str(static_dir() / "goals" / example.path.name))
    page.get_by_text("Image goal not located.").first.wait_for()
    _settle(page, app, 300)
    page.get_by_label("Pick an object of this scene").first.click()

    label = next(t for t, obj in object_choices(app.session.scene).items() if obj.id == example.instance_id)
    page.get_by_role("option", name=label).click()
    page.get_by_role("button", name="Use picked object").click()
    _settle(page, app)
    _close_notifications(page)
    page.wait_for_timeout(600)
    path = out_dir / "console_image_goal.png"
    page.screenshot(path=str(path))
    return path


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out_dir = Path(argv[0]) if argv else Path(__file__).resolve().parents[2] / "docs"
    for path in take(out_dir):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
