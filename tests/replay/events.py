"""A teleop step's StepResult built by hand, for the writer's failure test (no simulator needed there)."""

import numpy as np

from vlmnav_app.core.events import ExecutedAction, Outcome, StepEvent, Usage
from vlmnav_app.core.stepper import StepResult
from vlmnav_app.types import Pose2D


def teleop_event() -> StepEvent:
    pose = Pose2D(1.0, 2.0, 0.0)
    return StepEvent(subtask=0, index=0, goal_kind="object", pose_seen=pose, proposal=None, decision=None,
                     executed=ExecutedAction(0.5, 0.0, False, None, "teleop"),
                     outcome=Outcome(pose, pose, False, 0.0, None, None), usage=Usage(), wall_time_s=0.0)


def teleop_result() -> StepResult:
    observation = type("O", (), {"rgb": np.full((24, 32, 3), 90, np.uint8)})()
    return StepResult(teleop_event(), None, None, observation, {"steps": 0})
