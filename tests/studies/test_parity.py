"""Information parity (issue 27): a participant's page is sent what the model receives for the
decision and nothing else - no scene mesh or GLB, no explored map, no distance or success-region
text - from the welcome page through the first decision; a block with `show = ["3d", "map",
"distance"]` does get them. Every websocket frame the page received is decoded (viser's wire
format, tests/studies/conftest.py) and searched; every decision row says what was shown."""

from __future__ import annotations

import json
import re

import pytest

from vlmnav_app.testing.browser import chromium_path, headless_browser
from vlmnav_app.core.recorder import DECISIONS_FILE, read_jsonl
from vlmnav_app.studies.page import HISTORY_LABEL, IMAGE_LABEL

from tests.conftest import wait_until
from tests.studies.conftest import start_recorded_participant

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]

PROTOCOL = {
    "title": "Parity", "instructions": "Pick a number.", "decisions_per_episode": 1,
    "blocks": [
        {"name": "plain", "condition": "suggest", "episodes": [{"scene": "family_flat", "goal": "sofa", "seed": 3}]},
        {"name": "more", "condition": "blind", "reveal": False, "show": ["3d", "map", "distance"],
         "episodes": [{"scene": "family_flat", "goal": "sofa", "seed": 4}]},
    ],
}
SCENE_MESSAGES = {"GlbMessage", "MeshMessage", "SkinnedMeshMessage", "BatchedMeshesMessage", "BatchedGlbMessage",
                  "PointCloudMessage", "BoxMessage"}
DISTANCE_TEXT = re.compile(r"m to walk|Success region|Stop here|\d\.\d\d m\b")
PARITY_IMAGES = {IMAGE_LABEL, HISTORY_LABEL, "The goal (the image the model is given)"}


def sent(frames) -> dict[str, set]:
    """What the frames carried: scene messages, GLB bytes, image labels, distance texts."""
    found = {"scene": set(), "glb": False, "images": set(), "distance": set()}
    for text, binary in frames:
        messages = json.loads(text) if text.startswith("[") else []
        for message in messages:
            if message.get("type") in SCENE_MESSAGES:
                found["scene"].add(message["type"])
            if message.get("type") == "GuiImageMessage" or "GuiImage" in str(message.get("type")):
                found["images"].add((message.get("props") or {}).get("label"))
        found["glb"] = found["glb"] or b"glTF" in binary
        found["distance"].update(DISTANCE_TEXT.findall(text))
    return found


def decide(page, participant) -> None:
    """Click the first offered number and wait for the step."""
    session = participant.app.session
    wait_until(lambda: participant.widgets["choices"].visible and not participant.app.worker.busy,
               "the decision", timeout_s=120)
    label = participant.widgets["choices"].options[0]
    steps = session.counters.steps
    page.get_by_role("button", name=label, exact=True).click()
    wait_until(lambda: session.counters.steps == steps + 1, "the step", timeout_s=120)


def test_a_participant_page_is_sent_only_what_the_model_receives_unless_the_block_opts_in(make_study):
    host = make_study(PROTOCOL)
    with headless_browser() as browser:
        page, frames, participant = start_recorded_participant(browser, host, "P-parity")
        assert [it.block for it in participant.items] == ["plain", "more"]
        wait_until(lambda: participant.widgets["choices"].visible and not participant.app.worker.busy,
                   "the first decision", timeout_s=120)
        page.get_by_text("What the model is shown").first.wait_for(timeout=30_000)
        first = sent(list(frames))
        assert first["scene"] == set() and not first["glb"], first
        assert first["images"] <= PARITY_IMAGES and IMAGE_LABEL in first["images"], first["images"]
        assert first["distance"] == set(), first["distance"]
        assert "Explored map" not in page.inner_text("body")

        decide(page, participant)
        page.get_by_role("button", name="Next episode").click()
        wait_until(lambda: participant.position == 1 and participant.widgets["choices"].visible
                   and not participant.app.worker.busy, "the block that shows more", timeout_s=120)
        page.get_by_text("Success region").first.wait_for(timeout=30_000)
        more = sent(list(frames))
        assert "GlbMessage" in more["scene"] or more["glb"], more["scene"]
        assert "Explored map (top-down)" in more["images"], more["images"]
        assert more["distance"], "no distance text in the block with show = ['distance']"
        assert "Stop here" not in more["distance"]  # the page has no Stop here (K): not offered
        decide(page, participant)
    rows, _ = read_jsonl(participant.directory / DECISIONS_FILE)
    assert [row["shown"] for row in rows] == [["annotated_image", "goal", "vlm_choice"],
                                              ["annotated_image", "goal", "3d", "distance", "map"]]
