"""What a stored step says as plain values, for the dataset exports (LeRobot, Rerun): the pose,
the executed polar action, who chose it, the model's choice beside a human's, the goal as text,
and the episode's success. From the stored event only (reader.py's ReplayStep)."""

from __future__ import annotations

import math
from typing import Any

from .reader import ReplayEpisode, ReplayStep

CHOOSERS = {"vlm": "model", "human": "human", "teleop": "teleop"}  # the event's word -> the dataset's
NONE = -1  # no candidate number (a stop, a teleop move, a model not asked)


def _number(value: Any) -> int:
    return int(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else NONE


def _float(value: Any) -> float:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan


def pose(step: ReplayStep) -> tuple[float, float, float]:
    """Where the agent was when it saw the frame: x, y (metres), yaw (radians)."""
    seen = step.event.get("pose_seen") or (step.event.get("outcome") or {}).get("pose_before") or ()
    values = [_float(v) for v in list(seen)[:3]]
    return tuple(values + [math.nan] * (3 - len(values)))  # type: ignore[return-value]


def executed(step: ReplayStep) -> dict[str, Any]:
    return step.event.get("executed") or {}


def action(step: ReplayStep) -> tuple[float, float, float]:
    """The executed polar action: heading change theta (radians), distance r (metres), stop (0/1)."""
    done = executed(step)
    return _float(done.get("theta")), _float(done.get("r")), 1.0 if done.get("stop") else 0.0


def chooser(step: ReplayStep) -> str:
    word = str(executed(step).get("chooser", ""))
    return CHOOSERS.get(word, word or "unknown")


def candidate(step: ReplayStep) -> int:
    return _number(executed(step).get("number"))


def model_choice(step: ReplayStep) -> int:
    """The model's number: the executed one when it chose; its own pick beside a human's."""
    if chooser(step) == "model":
        return candidate(step)
    if step.event.get("vlm_choice") is not None:
        return _number(step.event["vlm_choice"])
    decision = step.event.get("decision")
    return _number(decision.get("action")) if isinstance(decision, dict) and chooser(step) == "human" else NONE


def human_choice(step: ReplayStep) -> int:
    return candidate(step) if chooser(step) == "human" else NONE


def collided(step: ReplayStep) -> bool:
    return bool((step.event.get("outcome") or {}).get("collided"))


def distance_to_goal(step: ReplayStep) -> float:
    return _float((step.event.get("outcome") or {}).get("distance_to_goal_m"))


def task(episode: ReplayEpisode, step: ReplayStep) -> str:
    """The goal of the step's subtask in words (a GOAT episode has several in a row)."""
    goals = episode.goals or [""]
    label = goals[step.subtask] if 0 <= step.subtask < len(goals) else goals[-1]
    return label or "navigate (no goal text recorded)"


def succeeded(episode: ReplayEpisode) -> bool:
    """The episode's success as stored (GOAT: every subtask; unknown counts as not)."""
    success = episode.result.get("success")
    if isinstance(success, bool):
        return success
    return isinstance(success, (int, float)) and success >= 1.0
