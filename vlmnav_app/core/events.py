"""What one step leaves behind: a typed, JSON-serialisable `StepEvent`.

A front end renders it (the console); every front end writes it in the one run format
(`core/run_format.py`: the event in a small envelope), which a replay plays back. It holds no images and no live objects; the method's full
`StepRecord` is kept as its dict.

Two kinds of "invalid", both counted here and nowhere else:
- an *invalid answer* is one model call whose text did not parse into an allowed value (a failed
  call is one too, and is also counted in `vlm_errors`); eval's `invalid_answers` counts these;
- an *invalid step* is a step whose action answer could not be used, so the method took its
  fallback (`StepRecord.fallback` is not "fallback:none"); `episode`'s `invalid_steps` counts these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from ..jsonsafe import json_safe
from ..types import Pose2D

FALLBACK_NONE = "fallback:none"


def pose_json(pose: Pose2D | None) -> list[float] | None:
    return None if pose is None else [round(pose.x, 4), round(pose.y, 4), round(pose.yaw, 4)]


@dataclass(frozen=True)
class Usage:
    """VLM usage of one step, from the method's StepRecord."""

    vlm_calls: int = 0
    vlm_errors: int = 0  # calls the backend reported failed (timeouts, HTTP errors, blocked)
    vlm_error_kinds: dict[str, int] = field(default_factory=dict)
    invalid_answers: int = 0  # calls whose answer did not parse (see the module docstring)
    invalid_step: bool = False  # the action answer was unusable: the fallback was taken
    input_tokens: int = 0
    output_tokens: int = 0
    cost_usd: float = 0.0
    images_sent: int = 0  # JPEGs actually sent (offline policies send none)
    image_bytes: int = 0
    models: tuple[str, ...] = ()  # model versions the server reported


def step_usage(record: Any) -> Usage:
    """The one definition of a step's usage; `record` is a StepRecord or None (no VLM asked)."""
    if record is None:
        return Usage()
    calls = list(record.calls)
    sent = [image for call in calls for image in call.images if image.get("encoding") == "jpeg"]
    kinds: dict[str, int] = {}
    for call in calls:
        if call.error:
            kind = call.error_kind or "unknown"
            kinds[kind] = kinds.get(kind, 0) + 1
    return Usage(
        vlm_calls=len(calls),
        vlm_errors=sum(1 for call in calls if call.error),
        vlm_error_kinds=kinds,
        invalid_answers=sum(1 for call in calls if not (call.parsed or {}).get("valid", False)),
        invalid_step=bool(record.fallback and record.fallback != FALLBACK_NONE),
        input_tokens=int(record.input_tokens),
        output_tokens=int(record.output_tokens),
        cost_usd=float(record.cost_usd),
        images_sent=len(sent),
        image_bytes=sum(int(image.get("nbytes", 0)) for image in sent),
        models=tuple(sorted({call.model for call in calls if call.model})),
    )


@dataclass(frozen=True)
class CandidateSummary:
    number: int
    kind: str  # "move" | "turn_around"
    theta: float
    r: float
    label: str = ""


@dataclass(frozen=True)
class ProposalSummary:
    """What the method offered on the observation (the numbers a chooser could pick)."""

    phase: str  # "explore" | "confirm"
    candidates: tuple[CandidateSummary, ...]


@dataclass(frozen=True)
class DecisionSummary:
    """What the VLM concluded (absent when nobody asked it: manual mode, teleop)."""

    action: int | None  # the number it chose (or its fallback's); None: no motion
    valid: bool
    stop: bool
    reason: str = ""
    fallback: str = FALLBACK_NONE
    stop_answer: bool | None = None


@dataclass(frozen=True)
class ExecutedAction:
    theta: float
    r: float
    stop: bool
    number: int | None  # the candidate executed (None: a stop, no motion, or a teleop move)
    chooser: str  # "vlm" | "human" | "teleop"


@dataclass(frozen=True)
class Outcome:
    pose_before: Pose2D
    pose: Pose2D  # after the step (a stop does not move: where it was called)
    collided: bool
    distance_travelled_m: float  # this step's (the path so far is the PathLength measure's)
    in_region: bool | None  # None: the goal is not located in the scene
    distance_to_goal_m: float | None  # geodesic; None: not located (inf: unreachable)


@dataclass(frozen=True)
class StepEvent:
    """One step of one subtask, as it ran."""

    subtask: int  # 0-based (GOAT: 5-10 subtasks in a row; ObjectNav: always 0)
    index: int  # 0-based step within the subtask
    goal_kind: str
    pose_seen: Pose2D  # the observation's pose (where the proposal was made)
    proposal: ProposalSummary | None  # None for a teleop move
    decision: DecisionSummary | None
    executed: ExecutedAction
    outcome: Outcome
    usage: Usage
    wall_time_s: float
    vlm_choice: int | None = None  # the VLM's choice when a human executed something else
    record: dict[str, Any] | None = None  # the method's StepRecord.to_dict()

    @property
    def stopped(self) -> bool:
        return self.executed.stop

    def to_json(self, with_record: bool = True) -> dict[str, Any]:
        # The record is already the method's JSON (StepRecord.to_dict): walking it again would
        # only copy its prompts and answers (3 ms a step).
        data = json_safe(replace(self, record=None))
        data["pose_seen"] = json_safe(pose_json(self.pose_seen))
        data["outcome"]["pose_before"] = json_safe(pose_json(self.outcome.pose_before))
        data["outcome"]["pose"] = json_safe(pose_json(self.outcome.pose))
        if with_record:
            data["record"] = self.record
        else:
            del data["record"]
        return data


def finite_or_none(value: float | None) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None
