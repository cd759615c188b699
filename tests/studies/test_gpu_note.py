"""The "No GPU for the 3D view" note (web/browser_notes.py) on a study page: a study whose blocks
never show the 3D view has none to lag, so viser's software-WebGL toast is closed unsaid; a study
with a `show = ["3d"]` block says the note as the console does. Headless Chromium renders WebGL
in software (SwiftShader), so viser raises its toast here."""

from __future__ import annotations

import pytest

from vlmnav_app.testing.browser import chromium_path, headless_browser, new_page, wait_connected
from vlmnav_app.web.browser_notes import TITLE, VISER_TITLE

from tests.conftest import wait_until
from tests.studies.conftest import study_url

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]

TOASTS = '[class*="Notification-root"]'


def protocol(show: list[str]) -> dict:
    return {"title": "Note", "instructions": "Pick a number.", "decisions_per_episode": 1,
            "blocks": [{"name": "only", "condition": "blind", "show": show,
                        "episodes": [{"scene": "family_flat", "goal": "sofa", "seed": 3}]}]}


def open_welcome_page(browser, host):
    page = new_page(browser)
    logs: list[str] = []
    page.on("console", lambda message: logs.append(message.text))
    page.goto(study_url(host))
    wait_connected(page)
    page.get_by_role("button", name="Start the study").wait_for(timeout=60_000)
    wait_until(lambda: any("WebGL support: true" in line for line in logs), "viser's WebGL check")
    return page


def test_a_study_without_the_3d_view_says_nothing_of_it(make_study):
    host = make_study(protocol([]))
    with headless_browser() as browser:
        page = open_welcome_page(browser, host)
        page.wait_for_timeout(1500)  # the toast is shown right after the check; the script closes it
        assert page.locator(TOASTS, has_text=VISER_TITLE).count() == 0
        assert page.locator(TOASTS, has_text=TITLE).count() == 0


def test_a_study_that_shows_the_3d_view_says_the_note(make_study):
    host = make_study(protocol(["3d"]))
    with headless_browser() as browser:
        page = open_welcome_page(browser, host)
        page.locator(TOASTS, has_text=TITLE).first.wait_for(timeout=30_000)
        assert page.locator(TOASTS, has_text=VISER_TITLE).count() == 0
