"""The teaching lab's tabs in real headless Chromium: Compare shows four method images and
reveals outcomes, What if re-proposes from a dropdown and Paper defaults restores, Explain
steps through its stages with Next / Back."""

from __future__ import annotations

import numpy as np
import pytest

from vlmnav_app.testing.browser import chromium_path, headless_chromium, image_srcs
from vlmnav_app.lab.ui.compare import IMAGE_LABEL
from vlmnav_app.lab.ui.whatif import ANNOTATED_LABEL
from vlmnav_app.plugins import METHODS

from tests.conftest import wait_until
from tests.console.test_browser import idle, open_console, open_tab

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]


def labels_with_src(page) -> dict[str, str]:
    return {label: src for label, src in image_srcs(page).items() if src}


def test_compare_tab_in_the_browser(make_app):
    app = make_app()
    with headless_chromium(viewport=(1600, 2000)) as page:
        open_console(page, app)
        open_tab(page, "Compare")
        labels = [IMAGE_LABEL.format(method=m) for m in METHODS.names()]
        page.wait_for_function("(labels) => labels.every(l => document.body.innerText.includes(l))", arg=labels)
        before = labels_with_src(page)
        assert all(before.get(label) for label in labels), before.keys()
        # the server's four images are each method's own (tests/console/test_lab.py checks equality)
        shown = [app.lab.compare.rows[m][1].image for m in METHODS.names()]
        assert all(not np.array_equal(shown[0], other) for other in shown[1:])

        page.get_by_role("button", name="Reveal outcomes (privileged)").click()
        page.get_by_text("Outcomes revealed").first.wait_for(timeout=30_000)
        page.wait_for_function(
            """([labels, before]) => labels.every(l => {
                for (const img of document.querySelectorAll('img')) {
                  let node = img, label = '';
                  for (let d = 0; node && d < 6 && !label; d++, node = node.parentElement)
                    label = ((node.innerText || '').trim().split('\\n')[0]) || '';
                  if (label === l) return img.getAttribute('src') !== before[l];
                }
                return false; })""",
            arg=[labels, before], timeout=30_000)
        text = page.inner_text("body")
        assert "privileged" in text and "Best by ground truth" in text
        page.get_by_role("button", name="Ask all (each method's calls to the current backend)").click()
        page.get_by_text("Backend's answer").first.wait_for(timeout=30_000)
    assert app.session.counters.steps == 0


def test_what_if_and_explain_tabs_in_the_browser(make_app):
    app = make_app()
    with headless_chromium(viewport=(1600, 2000)) as page:
        open_console(page, app)
        open_tab(page, "What if")
        page.get_by_text("vlmnav-app serve --method vlmnav").first.wait_for()
        before = image_srcs(page)[ANNOTATED_LABEL]
        first = app.lab.whatif.result
        page.get_by_label("Navigability mode", exact=True).first.click()
        page.get_by_role("option", name="ray").click()
        page.get_by_text("--navigability ray").first.wait_for(timeout=30_000)
        wait_until(lambda: image_srcs(page)[ANNOTATED_LABEL] != before, "the what-if image to change")
        assert app.lab.whatif.result.proposal.candidates != first.proposal.candidates
        page.get_by_role("button", name="Paper defaults").click()
        wait_until(lambda: "--navigability" not in page.inner_text("body"), "the reset to show in the page")
        idle(app)
        assert app.lab.whatif.result.proposal.candidates == first.proposal.candidates

        open_tab(page, "Explain")
        page.get_by_text("1/9 depth").first.wait_for()
        page.get_by_role("button", name="Next").click()
        page.get_by_text("2/9 navigability").first.wait_for(timeout=30_000)
        page.get_by_role("button", name="Back").click()
        page.get_by_text("1/9 depth").first.wait_for(timeout=30_000)
        page.get_by_role("button", name="Ask the VLM for this step").click()
        idle(app)
        for _ in range(6):
            page.get_by_role("button", name="Next").click()
            page.wait_for_timeout(150)
        page.get_by_text("7/9 answer").first.wait_for(timeout=30_000)
        assert "Oracle (privileged)" in page.inner_text("body")
    assert app.session.counters.steps == 0


def test_be_the_vlm_tab_in_the_browser(make_app):
    app = make_app()
    with headless_chromium(viewport=(1600, 2000)) as page:
        open_console(page, app)
        open_tab(page, "Be the VLM")
        page.get_by_role("button", name="New round (the current view)").click()
        page.get_by_text("Round 1").first.wait_for(timeout=30_000)
        idle(app)
        pick = str(min(app.lab.quiz.book.current.best))
        left_panel_button(page, pick).click()  # not the Control tab's own "Choose action" buttons
        page.get_by_text("You chose").first.wait_for(timeout=30_000)
        assert "1/1 rounds picked a best move" in page.inner_text("body")


def left_panel_button(page, name: str):
    """The button of this name in the left (view) panel."""
    return next(b for b in page.get_by_role("button", name=name, exact=True).all()
                if b.is_visible() and b.bounding_box()["x"] < 560)
