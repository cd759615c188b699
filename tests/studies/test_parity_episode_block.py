"""Information parity in an episode block (the human baseline, issue 27): the person drives the
episode on what the model would be given and nothing else - no scene mesh or GLB, no explored
map, no distance or success-region text - and the model is never asked. Every websocket frame
the page received is decoded (tests/studies/conftest.py)."""

from __future__ import annotations

import pytest

from vlmnav_app.testing.browser import chromium_path, headless_browser
from vlmnav_app.studies.page import IMAGE_LABEL

from tests.conftest import wait_until
from tests.studies.conftest import start_recorded_participant
from tests.studies.test_parity import PARITY_IMAGES, sent

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]

PROTOCOL = {
    "title": "Parity, driving", "instructions": "Drive to the goal.",
    "blocks": [{"name": "drive", "kind": "episode", "episode_file": "episodes/objectnav_v1.json",
                "episode_ids": ["compact_flat-000"], "max_steps": 3}],
}


def test_an_episode_block_is_sent_only_what_the_model_would_receive(make_study):
    host = make_study(PROTOCOL)
    with headless_browser() as browser:
        page, frames, participant = start_recorded_participant(browser, host, "P-drive")
        session = participant.app.session
        wait_until(lambda: participant.widgets["choices"].visible and not participant.app.worker.busy,
                   "the first view", timeout_s=120)
        page.get_by_text("What the model is shown").first.wait_for(timeout=30_000)
        label = participant.widgets["choices"].options[0]
        page.get_by_role("button", name=label, exact=True).click()
        wait_until(lambda: session.counters.steps == 1 and not participant.app.worker.busy, "one step", timeout_s=120)
        assert session.pending is None or session.pending.decision is None  # the model was not asked
        found = sent(list(frames))
    assert found["scene"] == set() and not found["glb"], found
    assert found["images"] <= PARITY_IMAGES and IMAGE_LABEL in found["images"], found["images"]
    # "Stop here (I am at the goal)" is the page's own button here; nothing says how far the goal is.
    assert found["distance"] - {"Stop here"} == set(), found["distance"]
