"""Be the VLM is not spoiled (issue 27): while a quiz round on the current view is unanswered,
nothing of the model's answer for that view is on the console - in suggest mode neither "the
VLM suggests N", nor an "N (VLM)" button, nor the green arrow, nor the 3D view's choice, nor the
answer text - and the class summary does not credit the model for rounds nobody answered. After
the answer, suggest mode shows the model's choice again. A real console (viser server, pybullet
world, the oracle)."""

from __future__ import annotations

import numpy as np
import pytest

from vlmnav_app.web.images import fit_width
from vlmnav_app.errors import UserError

from tests.conftest import wait_until


def settled(app) -> None:
    wait_until(lambda: not app.worker.busy, "the console's worker to finish")


def test_an_open_quiz_round_hides_the_models_answer_until_answered(make_app):
    app = make_app(mode="suggest")
    settled(app)
    wait_until(lambda: app.session.pending.vlm_choice is not None, "a suggestion")
    settled(app)
    shown = app.session.view()
    assert shown.vlm_choice is not None and "(VLM)" in " ".join(app.panels.choices.options)  # suggest shows it

    quiz = app.lab.quiz
    assert app.lab.run(quiz.start_round).result()
    settled(app)
    view = app.session.view()
    assert view.vlm_choice is None and view.vlm_action is None and not view.vlm_asked
    assert "suggests" not in view.message and "VLM chose" not in view.message, view.message
    assert not any("(VLM)" in label for label in app.panels.choices.options), app.panels.choices.options
    assert np.array_equal(app.panels.annotated.image, fit_width(app.session.pending.proposal.annotated,
                                                                app.settings.sidebar_image_width))  # no green arrow
    assert view.answer == ""
    summary = [s for s in app.lab.quiz.seat.klass.class_summary() if s.participant == "the model"][0]
    assert summary.answered == 0  # the model is not credited before anyone answered
    with pytest.raises(UserError, match="Be the VLM"):  # accepting would show the model's move
        app.session.accept()

    pick = int(quiz.choices.options[0])
    assert app.lab.run(lambda: quiz.pick(str(pick))).result()
    settled(app)
    after = app.session.view()
    assert after.vlm_choice == shown.vlm_choice and "(VLM)" in " ".join(app.panels.choices.options)
    summary = [s for s in app.lab.quiz.seat.klass.class_summary() if s.participant == "the model"][0]
    assert summary.answered == 1
