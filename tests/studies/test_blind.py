"""In a blind block the VLM's choice is computed before the human chooses but never reaches the
participant's browser until the human has chosen: every websocket frame the page received is
decoded and searched (texts, the button labels, the annotated image's pixels)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from vlmnav_app.testing.browser import chromium_path, headless_browser
from vlmnav_app.core.recorder import DECISIONS_FILE, read_jsonl

from tests.conftest import wait_until
from tests.studies.conftest import start_recorded_participant

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]

SHOTS = Path(__file__).resolve().parents[2] / "test-output" / "studies"
SHOTS.mkdir(parents=True, exist_ok=True)

PROTOCOL = {
    "title": "Blind test", "instructions": "Pick a number.", "decisions_per_episode": 2,
    "blocks": [{"name": "blindA", "condition": "blind", "reveal": True,
                "episodes": [{"scene": "family_flat", "goal": "sofa", "seed": 3}]}],
}


def jpegs(binary: bytes) -> list[np.ndarray]:
    """Every JPEG inside a frame's binary part."""
    out, start = [], binary.find(b"\xff\xd8\xff")
    while start >= 0:
        end = binary.find(b"\xff\xd9", start)
        try:
            out.append(np.asarray(Image.open(io.BytesIO(binary[start:end + 2])).convert("RGB"), dtype=np.int16))
        except Exception:
            pass
        start = binary.find(b"\xff\xd8\xff", start + 3)
    return out


def closer_to(image: np.ndarray, a: np.ndarray, b: np.ndarray) -> str:
    """Which of a, b the (JPEG-blurred) image is, judged on the pixels where a and b differ."""
    where = np.abs(a - b).sum(axis=-1) > 60
    da, db = np.abs(image - a)[where].mean(), np.abs(image - b)[where].mean()
    return "a" if da < db else "b"


def test_the_vlm_choice_never_reaches_the_browser_before_the_human_chooses(make_study):
    host = make_study(PROTOCOL)
    with headless_browser() as browser:
        page, frames, participant = start_recorded_participant(browser, host, "P-blind-1")
        session = participant.app.session
        wait_until(lambda: session.pending is not None and session.pending.decision is not None
                   and session.mode == "manual" and not participant.app.worker.busy, "the VLM's answer, beforehand")
        page.get_by_text("Your choice (or keys 0-9)").wait_for()
        page.wait_for_timeout(1500)  # everything the server sent for this observation has arrived
        pending = session.pending
        decision = pending.decision
        action_call = next(c for c in decision.record.calls if c.kind == "action")
        vlm_number = decision.action
        assert vlm_number is not None and action_call.raw_text
        before = list(frames)
        text_before = "\n".join(text for text, _ in before)
        page.screenshot(path=str(SHOTS / "study_blind.png"))
        # No teaching lab in a study: its Ask all, Explain and Reveal outcomes would show the
        # VLM's answer and the ground truth.
        assert participant.app.lab is None
        for tab in ("Compare", "What if", "Explain", "Be the VLM"):
            assert page.get_by_role("tab", name=tab, exact=True).count() == 0, tab
        assert "Reveal outcomes" not in text_before and "Ask all" not in text_before

        # The answer exists on the server but none of its traces is in what the page received.
        assert action_call.raw_text.splitlines()[0] not in text_before
        assert "(VLM)" not in text_before and "the VLM chose" not in text_before
        assert "VLM suggests" not in text_before
        plain = pending.proposal.annotated.astype(np.int16)
        green = decision.annotated_chosen.astype(np.int16)
        assert (np.abs(plain - green).sum(axis=-1) > 60).sum() > 200  # the green choice is visible
        sent = [image for _, binary in before for image in jpegs(binary) if image.shape == plain.shape]
        assert sent, "the annotated image was sent"
        assert all(closer_to(image, plain, green) == "a" for image in sent)
        assert closer_to(green, plain, green) == "b"  # the check can tell them apart

        # The human chooses another number than the VLM did; only then does its choice appear.
        offered = [c.number for c in pending.candidates]
        human = next(n for n in offered if n != vlm_number)
        page.get_by_role("button", name=str(human), exact=True).click()
        wait_until(lambda: session.counters.steps == 1 and not participant.app.worker.busy, "the human's step")
        page.get_by_text(f"the VLM chose {vlm_number}").first.wait_for(timeout=30_000)
        after = "\n".join(text for text, _ in frames[len(before):])
        assert f"the VLM chose {vlm_number}" in after

    rows, _ = read_jsonl(participant.directory / DECISIONS_FILE)
    assert len(rows) == 1
    row = rows[0]
    assert row["human_choice"] == human and row["vlm_choice"] == vlm_number
    assert row["vlm_visible_before_choice"] is False
    assert (row["participant"], row["block"], row["condition"]) == ("P-blind-1", "blindA", "blind")
