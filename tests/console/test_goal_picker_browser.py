"""The goal picker in real headless Chromium: type a goal the scene does not have, see why
before any step, pick one of the scene's objects from the dropdown, and the goal is located."""

from __future__ import annotations

import pytest

from vlmnav_app.testing.browser import chromium_path, headless_chromium, wait_connected

from tests.conftest import wait_until

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]
TIMEOUT_S = 60


def test_an_unlocated_goal_is_shown_and_an_object_picked_in_the_browser(make_app, output_dir):
    app = make_app(scene="compact_flat")
    with headless_chromium() as page:
        page.goto(f"http://127.0.0.1:{app.server.get_port()}")
        wait_connected(page)
        page.get_by_role("tab", name="Goal").click()
        goal_box = page.locator("xpath=//label[normalize-space(text())='Goal']"
                                "/ancestor::div[contains(@class, 'mantine-Flex-root')][1]//input")
        goal_box.fill("the green <b>bed</b>")
        page.get_by_role("button", name="Set goal").click()
        note = page.get_by_text("Goal not located.")
        note.wait_for(timeout=TIMEOUT_S * 1000)
        wait_until(lambda: not app.worker.busy, "the goal to be set")
        assert app.session.goal.category is None and app.session.view().step == 0
        text = page.locator("body").inner_text()
        assert "fits 'the green <b>bed</b>'; its beds: blue double bed (bedroom)" in text  # as typed, not as HTML
        assert page.locator("b", has_text="bed").count() == 0
        page.get_by_label("Pick an object of this scene").first.click()
        page.get_by_role("option", name="blue double bed (bedroom)").click()
        page.screenshot(path=str(output_dir / "goal_picker.png"))
        page.get_by_role("button", name="Use picked object").click()
        wait_until(lambda: app.session.goal.instance_id == "bed_1", "the picked goal")
        wait_until(lambda: not app.worker.busy, "the new episode")
        note.wait_for(state="hidden", timeout=TIMEOUT_S * 1000)
        assert app.session.view().distance_to_goal is not None
