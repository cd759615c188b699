"""What a replay shows of a step (core/replay_log.step_images) is what was executed: a move's
image highlights the executed arrow; a STOP's highlights none (its action question's number is
not what was done - the replay showed that arrow in green beside "Chosen: STOP")."""

import numpy as np

from vlmnav_app.core.build import build_episode
from vlmnav_app.core.replay_log import step_images
from vlmnav_app.core.settings import EpisodeSettings
from vlmnav_app.types import Goal


def test_a_stop_step_highlights_no_arrow_a_move_step_its_own():
    parts = build_episode(EpisodeSettings(method="vlmnav", vlm="oracle"), "compact_flat", seed=0)
    try:
        stepper = parts.stepper
        stepper.reset(Goal.of_category("sofa"), seed=0)
        moves, stops = 0, 0
        while not stepper.done:
            result = stepper.step()
            event, proposal, decision = result.event, result.proposal, result.decision
            images = step_images(result)
            if event.executed.stop:
                stops += 1
                assert decision.action is not None  # the action question's number exists...
                assert np.array_equal(images["annotated"], proposal.annotated)  # ...and is not drawn
            else:
                moves += 1
                assert np.array_equal(images["annotated"], proposal.annotated_with(event.executed.number))
        assert stops == 1 and moves > 0 and stepper.success
    finally:
        parts.close()
