"""The console in real headless Chromium (Debian's chromium + the Playwright package)."""

from __future__ import annotations

import io
import shutil

import numpy as np
import pytest
from PIL import Image

from vlmnav_app.testing.browser import chromium_path, headless_chromium, image_srcs, wait_connected
from vlmnav_app.bench.console_perf import ANNOTATED_LABEL, MAP_LABEL
from vlmnav_app.core.recorder import DECISIONS_FILE, read_jsonl

from tests.conftest import wait_until

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]
TIMEOUT_S = 60


def wait_images_changed(page, before: dict[str, str]) -> None:
    page.wait_for_function(
        """([labels, before]) => {
            const now = {};
            document.querySelectorAll('img').forEach((img) => {
                const p = img.parentElement && img.parentElement.previousElementSibling;
                if (p) now[(p.innerText || '').trim()] = img.getAttribute('src');
            });
            return labels.every((l) => now[l] && now[l] !== before[l]);
        }""",
        arg=[[ANNOTATED_LABEL, MAP_LABEL], before],
        timeout=TIMEOUT_S * 1000,
    )


def idle(app) -> None:
    wait_until(lambda: not app.worker.busy, "the console to finish its job")


def open_console(page, app) -> None:
    """The console of `app` open in `page`, its controls drawn and its start-up job done."""
    page.goto(f"http://127.0.0.1:{app.server.get_port()}")
    wait_connected(page)
    page.get_by_role("button", name="Step", exact=True).wait_for()
    idle(app)


def text_input(page, label: str):
    """viser's text inputs are not linked to their <label>: find the input beside it."""
    return page.locator(f"xpath=//label[normalize-space(text())='{label}']"
                        "/ancestor::div[contains(@class, 'mantine-Flex-root')][1]//input")


def open_tab(page, name: str) -> None:
    page.get_by_role("tab", name=name).click()


def png_file(path, value=(200, 60, 60)):
    image = np.zeros((120, 160, 3), np.uint8)
    image[:] = value
    image[30:90, 40:120] = (250, 250, 250)
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG")
    path.write_bytes(buffer.getvalue())
    return path


def test_console_in_headless_chromium(make_app, tmp_path, output_dir):
    app = make_app(record_dir=tmp_path / "rec")
    with headless_chromium() as page:
        page.goto(f"http://127.0.0.1:{app.server.get_port()}")
        wait_connected(page)
        page.get_by_role("button", name="Step", exact=True).wait_for()
        assert "oracle (privileged, not a VLM)" in page.inner_text("body")

        # Set a goal: type (fires per keystroke, nothing happens), then the button.
        category = next(o.category for o in app.session.scene.objects if o.category != app.session.goal.category)
        open_tab(page, "Goal")
        goal_box = text_input(page, "Goal")
        goal_box.click()
        goal_box.press_sequentially("1 n")  # real key presses: hotkeys must not fire in a text box
        page.wait_for_timeout(500)
        goal_box.fill(category)
        assert app.session.counters.steps == 0 and not app.worker.busy and app.session.goal.category != category
        page.get_by_role("button", name="Set goal").click()
        wait_until(lambda: app.session.goal.category == category, "the goal to be set")
        idle(app)

        # Three steps from the Step button: both images change each time.
        open_tab(page, "Control")
        for index in range(3):
            before = image_srcs(page)
            page.get_by_role("button", name="Step", exact=True).click()
            wait_images_changed(page, before)
            wait_until(lambda: app.session.counters.steps == index + 1, f"step {index + 1}")
            idle(app)
        assert len(app.session.counters.trajectory) == 4

        # Suggest mode: the VLM proposes, the human overrides with another number.
        page.get_by_label("Mode", exact=True).first.click()
        page.get_by_role("option", name="Suggest (VLM proposes, you decide)").click()
        wait_until(lambda: app.session.mode == "suggest" and app.session.pending.vlm_choice is not None,
                   "a suggestion")
        idle(app)
        pending = app.session.pending
        other = next(c.number for c in pending.candidates if c.number != pending.vlm_choice)
        if pending.vlm_action in pending.candidates:
            page.get_by_role("button", name=f"{pending.vlm_choice} (VLM)").wait_for()
        else:  # a first yes: the VLM chose among the redrawn confirmation moves (stop.first_yes_redraw)
            assert pending.decision.redraw is not None
            page.get_by_text("shown the confirmation moves").first.wait_for()
        steps_before = app.session.counters.steps
        page.screenshot(path=str(tmp_path / "suggest.png"))
        page.get_by_role("button", name=str(other), exact=True).click()
        wait_until(lambda: app.session.counters.steps == steps_before + 1, "the override to execute")
        idle(app)
        rows, _ = read_jsonl(tmp_path / "rec" / DECISIONS_FILE)
        assert rows and rows[-1]["human_choice"] == other and rows[-1]["vlm_choice"] == pending.vlm_choice

        # Y accepts the next suggestion (a hotkey; recorded as an agreement).
        if not app.session.counters.done:
            steps_before = app.session.counters.steps
            page.keyboard.press("y")
            wait_until(lambda: app.session.counters.steps == steps_before + 1, "Y to accept the suggestion")
            idle(app)
            rows, _ = read_jsonl(tmp_path / "rec" / DECISIONS_FILE)
            assert rows[-1]["agreed"] is True

        # A hotkey (J: teleop turn left) with the focus on the page, not in a text box.
        page.mouse.click(800, 600)
        yaw_before = app.session.view().pose[2]
        page.keyboard.press("j")
        wait_until(lambda: app.session.view().pose[2] != yaw_before, "the J hotkey to turn the agent")
        idle(app)

        # Upload: a bad file is refused with a notification; a PNG becomes the goal.
        open_tab(page, "Goal")
        bad = tmp_path / "bad.png"
        bad.write_bytes(b"definitely not a PNG")
        page.set_input_files("input[type=file]", str(bad))
        page.get_by_text("not a readable PNG or JPEG image").first.wait_for(timeout=TIMEOUT_S * 1000)
        assert app.session.goal.category == category
        page.set_input_files("input[type=file]", str(png_file(tmp_path / "goal.png")))
        wait_until(lambda: app.session.goal.kind == "image", "the uploaded goal image")
        idle(app)
        page.get_by_text("Goal image").first.wait_for()

        # A second tab watches the same episode: same step counter, same goal.
        second = page.context.browser.new_page()
        second.goto(page.url)
        wait_connected(second)
        steps = app.session.counters.steps
        second.get_by_text(f"Step {steps}/").first.wait_for()
        assert f"Step {steps}/" in page.inner_text("body")

        page.wait_for_timeout(500)
        screenshot = tmp_path / "console.png"
        page.screenshot(path=str(screenshot))
    assert screenshot.stat().st_size > 10_000
    shutil.copy(screenshot, output_dir / "browser_test_console.png")
    shutil.copy(tmp_path / "suggest.png", output_dir / "browser_test_suggest.png")
