"""What measures see: one `SubtaskStart`, then one `StepEvent` per agent step (habitat-lab style:
`reset` at the start of a subtask, `update` after every step, `value` at the end).

A subtask is one goal: an ObjectNav episode is one subtask, a GOAT episode 5-10 of them in a row.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from ...types import Pose2D


@dataclass(frozen=True)
class SubtaskStart:
    start: Pose2D
    shortest_path_m: float  # l: geodesic from `start` to the nearest success region (inf: none)
    max_steps: int  # the step budget; a stop on a later step earns nothing
    goal_kind: str  # "object" | "description" | "image"


@dataclass(frozen=True)
class StepEvent:
    """One agent step. A stop step does not move: `pose` is where the stop was called."""

    index: int  # 0-based step number within the subtask
    pose: Pose2D  # pose after the step
    stopped: bool  # the agent called stop on this step
    in_region: bool  # `pose` lies in the goal's success region
    distance_travelled: float = 0.0  # metres actually moved this step, slides included
    collided: bool = False
    vlm_calls: int = 0
    invalid_answers: int = 0  # answers that could not be parsed into a valid action / stop
    vlm_errors: int = 0  # calls the backend reported as failed (timeouts, HTTP errors)
    input_tokens: int = 0
    output_tokens: int = 0
    cost_usd: float = 0.0


class Measure(Protocol):
    uuid: str  # the key in the per-subtask record

    def reset(self, start: SubtaskStart) -> None: ...

    def update(self, event: StepEvent) -> None: ...

    def value(self) -> Any: ...
