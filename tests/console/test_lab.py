"""The teaching lab in a real console (viser server on a free port, pybullet world, the oracle):
Compare's four images are each method's own propose on the current observation, outcomes are
the oracle's dry run, What if's controls re-propose and Paper defaults restores exactly."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from vlmnav_app.web.widgets import wrap_lines
from vlmnav_app.web.safe_text import code_block
from vlmnav_app.core.build import method_settings
from vlmnav_app.errors import UserError
from vlmnav_app.lab.outcomes import best_numbers
from vlmnav_app.lab.settings import WhatIf
from vlmnav_app.method import make_agent
from vlmnav_app.plugins import METHODS

from tests.conftest import wait_until


def settled(app) -> None:
    wait_until(lambda: not app.worker.busy, "the console's worker to finish")


def own_proposal(app, method):
    """What `method`'s registered agent proposes for the session's observation, built here."""
    session = app.session
    settings = session.episode_settings.with_(method=method)
    agent = make_agent(method, method_settings(settings, session.settings.seed), session.backend)
    agent.reset(session.goal)
    return agent.propose(session.stepper.observation)


def test_compare_shows_each_methods_own_image(make_app):
    app = make_app()
    settled(app)
    rows = app.lab.compare.rows
    assert tuple(rows) == METHODS.names() and len(rows) == 4
    for method, (title, image, _, prompt) in rows.items():
        proposal = own_proposal(app, method)
        assert np.array_equal(image.image, proposal.annotated), method
        sent = f"[system]\n{proposal.system_prompt}\n\n[action question]\n{proposal.action_prompt}"
        assert prompt.content == code_block(wrap_lines(sent)), method  # the method's own words, wrapped
    glance = app.lab.compare.glance.image  # the four side by side, two per row
    assert glance.shape[1] == app.settings.sidebar_image_width and glance.shape[0] >= 2 * ((glance.shape[1] // 2) * 9 // 16)  # two rows
    # prompt-only sends the raw camera image; the arrow methods draw on it
    assert np.array_equal(rows["prompt_only"][1].image, app.session.stepper.observation.rgb)
    assert not np.array_equal(rows["vlmnav"][1].image, app.session.stepper.observation.rgb)


def test_after_steps_compare_stands_where_the_episode_stands(make_app):
    app = make_app()
    for _ in range(2):
        app.step().result()
    app.lab.refresh_all().result()
    assert app.lab.compare.shown_step == 2
    # the session's own method: the lab's proposal equals the episode's pending one (same map, history)
    assert np.array_equal(app.lab.compare.rows["vlmnav"][1].image, app.session.pending.proposal.annotated)


def test_ask_all_and_reveal_outcomes_agree_with_the_oracle(make_app):
    app = make_app()
    settled(app)
    compare = app.lab.compare
    assert app.lab.run(compare._ask_all).result() and app.lab.run(compare._reveal).result()
    assert "Outcomes revealed" in compare.outcome_note.content and "privileged" in compare.outcome_note.content
    for view in compare.views:
        assert view.decision is not None and [o.number for o in view.outcomes] == list(view.proposal.valid_actions)
        if view.method != "pivot":  # the oracle picks an action that really ends closest (PIVOT: its own final samples)
            assert view.decision.action in best_numbers(view.outcomes), view.method
        image = compare.rows[view.method][1].image
        assert not np.array_equal(image, view.proposal.annotated)  # the outcomes are drawn on it
    # the episode did not move
    assert app.session.counters.steps == 0


def test_outcomes_are_the_dry_run_and_the_geodesic(make_app):
    app = make_app()
    settled(app)
    compare = app.lab.compare
    app.lab.run(compare._reveal).result()
    env, session = app.session.env, app.session
    field = env.goal_field(session.goal)
    pose = session.stepper.observation.pose
    view = compare.views[0]
    for outcome in view.outcomes:
        candidate = view.proposal.candidate(outcome.number)
        if candidate.kind != "move":
            continue
        dx, dy = candidate.endpoint[0] - pose.x, candidate.endpoint[1] - pose.y
        moved = env.dry_run_move(pose, math.atan2(dy, dx) - pose.yaw, math.hypot(dx, dy))
        gained = field.distance(pose.x, pose.y) - field.distance(moved.pose.x, moved.pose.y)
        assert outcome.gained_m == pytest.approx(gained) and outcome.collided == moved.collided


CONTROL_VALUES = {
    "hfov_deg": 90.0, "resolution": "640x360", "r_max": 1.0, "theta_delta_deg": 40.0, "clip_fraction": 0.4,
    "navigability": "ray", "history": 0, "arrow_scale": 2.0, "arrow_colour": "blue", "label_position": "half way",
}


def test_what_if_controls_repropose_and_paper_defaults_restore_exactly(make_app):
    app = make_app()
    settled(app)
    whatif = app.lab.whatif
    first = whatif.result
    assert whatif.whatif() == WhatIf.defaults()
    for name, value in CONTROL_VALUES.items():
        if name == "history":
            continue  # no step has been executed: K has nothing to send (test_whatif.py covers it)
        previous = whatif.result
        whatif.controls[name].value = value  # as a browser's update would (the same callback runs)
        wait_until(lambda: whatif.result is not previous, f"{name} to re-propose")  # a slider settles first
        settled(app)
        assert whatif.result is not first and not np.array_equal(whatif.result.image, first.image), name
    assert "--navigability ray" in whatif.command.content
    whatif.paper_defaults().result()
    settled(app)
    assert whatif.whatif() == WhatIf.defaults()
    assert whatif.result.proposal.candidates == first.proposal.candidates
    assert np.array_equal(whatif.result.image, first.image)
    assert whatif.result.command == "vlmnav-app serve --method vlmnav"
    assert app.session.counters.steps == 0 and app.session.stepper.observation is first.observation


def test_explain_walks_the_nine_stages(make_app):
    app = make_app()
    settled(app)
    explain = app.lab.explain
    assert [s.key for s in explain.stages][:3] == ["depth", "navigability", "explored map"]
    assert explain.back.disabled and "1/9 depth" in explain.sentence.content
    assert app.lab.run(explain._ask).result()
    settled(app)
    assert app.session.pending.decision is not None  # the episode's own question: Step executes this answer
    stages = {s.key: s for s in explain.stages}
    assert stages["answer"].text and stages["parse"].image is not None and "Action" in stages["move"].text
    for _ in range(8):
        app.lab.run(lambda: explain.go(+1)).result()
    assert "9/9 move" in explain.sentence.content and explain.next.disabled
    assert app.session.counters.steps == 0  # the move was a dry run


def test_be_the_vlm_round_in_the_console(make_app):
    app = make_app()
    settled(app)
    quiz = app.lab.quiz
    assert app.lab.run(quiz.start_round).result()
    round_ = quiz.book.current
    assert np.array_equal(quiz.image.image, app.session.pending.proposal.annotated)  # only what the model sees
    assert quiz.choices.options == tuple(str(n) for n in round_.offered)
    assert "You chose" not in quiz.result.content
    pick = str(min(round_.best))
    assert app.lab.run(lambda: quiz.pick(pick)).result()
    assert "You chose" in quiz.result.content and "privileged" in quiz.result.content
    assert "1/1 rounds picked a best move" in quiz.score.content
    assert not app.lab.run(lambda: quiz.pick(pick)).result()  # one answer per round
    assert app.session.counters.steps == 0 and app.session.pending.decision is None  # the episode untouched


def test_a_teleop_move_marks_the_lab_views_as_behind(make_app):
    app = make_app()
    settled(app)
    assert "moved on" not in app.lab.compare.header.content
    app.lab.refresh_quiet_s = 3600.0  # the views would follow the episode a second later: not here
    app.teleop("left").result()  # no step of the budget, but a new view
    settled(app)
    assert app.session.counters.steps == 0
    for tab in (app.lab.compare, app.lab.explain):
        assert "moved on" in tab.header.content
    assert "moved on" in app.lab.whatif.header.content
    assert app.lab.run(app.lab.compare._reveal).result()  # acting on a stale view proposes afresh first
    assert app.lab.compare.shown_observation is app.session.stepper.observation


class NoteTaker:
    """Stands for a browser tab: what `add_notification` was told."""

    def __init__(self):
        self.notes: list[tuple[str, str, str]] = []

    def add_notification(self, title, body, auto_close_seconds=None, color=None):
        self.notes.append((title, body, color))


def test_a_lab_job_tells_its_failure_to_the_clicking_tab_and_logs_it(make_app, caplog):
    app = make_app()
    settled(app)
    tab = NoteTaker()

    def refused() -> None:
        raise UserError("that value is not offered")

    def broken() -> None:
        raise RuntimeError("boom\nsecond line")

    assert app.lab.run(refused, client=tab).result(timeout=30) is False
    with caplog.at_level(logging.ERROR):
        assert app.lab.run(broken, client=tab).result(timeout=30) is False
    assert tab.notes == [("Not done", "that value is not offered", "yellow"),
                         ("Internal error", "RuntimeError: boom", "red")]
    assert any("lab job failed" in r.getMessage() and "Traceback" in r.getMessage() for r in caplog.records)
    assert app.lab.run(lambda: None, client=tab).result(timeout=30) is True
