"""A returning participant resumes at the decision they left (issue 27), after a restart too.

The episode is rebuilt, not restored from a pose: the same start, then every recorded decision of
that episode again, in order, with the model's recorded answers (each decision row keeps the
method's step record, whose calls hold the exact prompts and raw answers) and the person's
recorded choice. The simulator and the method are deterministic, so the agent reaches the same
pose with the same explored map, stop counter and history, and the next decision's image is the
one the person would have seen; no model call is repeated (a real VLM is neither paid twice nor
asked something it might answer differently). Nothing of the replay is recorded again.
"""

from __future__ import annotations

import contextlib
import logging
import math
from typing import Iterator

from vlmnav_app.vlm.protocol import VLMResponse

log = logging.getLogger(__name__)

POSE_TOLERANCE_M = 0.01


class RecordedAnswers:
    """A backend in front of the real one: the answers of decision `index` of `rows` by prompt
    (action, stop, the action question after a first yes); past the rows, the real backend."""

    def __init__(self, real, rows: list[dict]):
        self.real, self.rows, self.index = real, rows, 0

    def __getattr__(self, name):  # model, privileged, ...: the real backend's
        return getattr(self.real, name)

    def generate(self, images, prompt, system="", context=None, **kwargs) -> VLMResponse:
        if self.index >= len(self.rows):
            return self.real.generate(images, prompt, system=system, context=context, **kwargs)
        calls = (self.rows[self.index].get("step_record") or {}).get("calls") or []
        call = next((c for c in calls if c.get("prompt") == prompt), None)
        if call is None:  # the episode went another way than recorded: ask the model after all
            log.warning("resume: no recorded answer for a prompt of decision %d; asking the model", self.index)
            return self.real.generate(images, prompt, system=system, context=context, **kwargs)
        return VLMResponse(text=call.get("raw_text") or "", error=call.get("error"), error_kind=call.get("error_kind"))


@contextlib.contextmanager
def recorded_answers(agent, rows: list[dict]) -> Iterator[RecordedAnswers]:
    real = agent.backend
    answers = agent.backend = RecordedAnswers(real, rows)
    try:
        yield answers
    finally:
        agent.backend = real


def replay(session, rows: list[dict], begin) -> bool:
    """Start the episode with `begin()` and redo `rows` (this episode's decision rows, in order)
    with recording off; returns whether the agent ended where the last row says."""
    recording = session.recording
    session.recording = False
    try:
        with recorded_answers(session.agent, rows) as answers:
            begin()
            for number, row in enumerate(rows):
                answers.index = number + 1  # the answers for the next decision, asked after this move
                choice = row.get("human_choice")
                if choice is None:  # accepted a decision of no motion
                    session.accept()
                else:
                    session.human_choice(int(choice), on_redraw=row.get("human_chose_on") == "confirmation")
    finally:
        session.recording = recording
    return _same_pose(session.stepper.pose, rows[-1] if rows else None)


def _same_pose(pose, row: dict | None) -> bool:
    if row is None:
        return True
    recorded = (row.get("outcome") or {}).get("pose")
    if not recorded:
        return False
    same = math.hypot(pose.x - recorded[0], pose.y - recorded[1]) <= POSE_TOLERANCE_M
    if not same:
        log.warning("resume: the rebuilt episode is at (%.2f, %.2f), the record says (%.2f, %.2f)",
                    pose.x, pose.y, recorded[0], recorded[1])
    return same
