"""One numbering in the confirmation stage (issue 27): after the model's first yes it chose among
the confirmation moves, so a suggest page shows that drawing, its buttons are that drawing's
numbers with the model's marked, and the number a person clicks is the move executed and
recorded. Every number is clicked, in a real browser, on the oracle inside the sofa's success
region (it answers yes there); a blind block at the same place keeps the proposal's numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vlmnav_app.testing.browser import chromium_path, headless_browser, new_page, wait_connected
from vlmnav_app.core.recorder import DECISIONS_FILE, read_jsonl
from vlmnav_app.web.episode_session import candidate_views

from tests.conftest import wait_until
from tests.studies.conftest import enter_code_and_start, study_url

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]

NEAR_SOFA = {"scene": "family_flat", "goal": "sofa", "start": [1.4, 1.75, -45.0]}  # inside its success region
CONFIRMATION_MOVES = 3  # the oracle's first yes there redraws 0, 1, 2
PROTOCOL = {
    "title": "Numbering", "decisions_per_episode": 1,
    "blocks": [{"name": "S", "condition": "suggest", "episodes": [NEAR_SOFA] * CONFIRMATION_MOVES},
               {"name": "B", "condition": "blind", "reveal": False, "episodes": [NEAR_SOFA]}],
}


def click_number(page, participant, number: int) -> None:
    label = next(label for label in participant.widgets["choices"].options if label.split(" ")[0] == str(number))
    steps = participant.app.session.counters.steps
    page.get_by_role("button", name=label, exact=True).click()
    wait_until(lambda: participant.app.session.counters.steps == steps + 1, f"the step of {number}", timeout_s=120)


def next_episode(page, participant) -> None:
    position = participant.position
    page.get_by_role("button", name=participant.widgets["next"].label, exact=True).click()
    wait_until(lambda: participant.position == position + 1, "the next episode", timeout_s=60)


def ready(participant) -> bool:
    return participant.widgets["choices"].visible and not participant.app.worker.busy \
        and participant.app.view is not None


def test_every_number_of_a_confirmation_stage_executes_the_move_drawn_with_it(make_study):
    host = make_study(PROTOCOL)
    expected = []
    with headless_browser() as browser:
        page = new_page(browser)
        page.goto(study_url(host), timeout=120_000)
        wait_connected(page)
        page.get_by_role("button", name="Start the study").wait_for(timeout=60_000)
        participant = host.participants()[0]
        enter_code_and_start(page, participant, "P-numbers")
        assert [it.block for it in participant.items] == ["S"] * CONFIRMATION_MOVES + ["B"]
        for index in range(CONFIRMATION_MOVES + 1):
            wait_until(lambda: ready(participant), "the decision", timeout_s=120)
            pending, view = participant.app.session.pending, participant.app.view
            decision = pending.decision
            assert decision.redraw is not None, "the oracle did not answer its first yes here"
            if index < CONFIRMATION_MOVES:  # suggest: the model's drawing, its numbers, its mark
                moves = {c.number: c for c in candidate_views(decision.candidates)}
                assert view.on_redraw and view.numbers == tuple(sorted(moves)) and len(moves) == CONFIRMATION_MOVES
                assert np.array_equal(view.image, decision.annotated_chosen)
                assert f"{decision.action} (VLM)" in participant.widgets["choices"].options
                number = sorted(moves)[index]
            else:  # blind: the proposal, whose numbers the buttons are; no mark
                moves = {c.number: c for c in pending.candidates}
                assert not view.on_redraw and view.numbers == tuple(sorted(moves))
                assert np.array_equal(view.image, pending.proposal.annotated)
                assert not any("VLM" in label for label in participant.widgets["choices"].options)
                number = max(moves)
            expected.append((number, moves[number]))
            click_number(page, participant, number)
            executed = participant.app.session.stepper.last_event.executed
            assert executed.number == number and executed.chooser == "human"
            assert math.isclose(executed.theta, moves[number].theta, abs_tol=1e-9)
            assert math.isclose(executed.r, moves[number].r, abs_tol=1e-9)
            next_episode(page, participant)
    rows, _ = read_jsonl(participant.directory / DECISIONS_FILE)
    assert len(rows) == len(expected)
    for row, (number, move) in zip(rows, expected):
        assert row["human_choice"] == number
        assert math.isclose(row["human_theta"], move.theta, abs_tol=1e-9)
        assert any(c["number"] == number and math.isclose(c["theta"], move.theta, abs_tol=1e-9)
                   for c in row["candidates"])
    assert [row["human_chose_on"] for row in rows] == ["confirmation"] * CONFIRMATION_MOVES + ["proposal"]
