"""What the console shows after each change: one immutable snapshot, built by the session (under
its lock) and drawn by the UI in one `server.atomic()` update. Plain data, no viser."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Mapping

import numpy as np

# An unlocated goal (an uploaded image nobody has pointed at an object yet) leaves the oracle
# without a goal field: what it suggests only explores. Said beside its choice, so that "the
# oracle cannot help" and "the VLM suggests 1" never stand side by side.
UNLOCATED_ORACLE_NOTE = "the oracle does not know where the goal is: it only explores"

Status = Literal["idle", "thinking", "awaiting_human", "moving", "stopped"]


@dataclass(frozen=True)
class CandidateView:
    """One numbered action offered to the chooser. theta: radians, + = left; r: metres
    (0 for turn-around)."""

    number: int
    theta: float
    r: float
    label: str = ""


@dataclass(frozen=True)
class ViewState:
    status: Status
    message: str  # one line for the status panel
    episode: int
    step: int  # actions of the step budget executed so far in this episode
    max_steps: int
    pose: tuple[float, float, float]
    cam_to_world: np.ndarray
    vfov: float
    aspect: float
    trajectory: tuple[tuple[float, float], ...]
    candidates: tuple[CandidateView, ...] = ()
    vlm_choice: int | None = None  # a number, -1 for STOP, None when not asked or unusable
    vlm_action: CandidateView | None = None  # the VLM's pick (PIVOT: from its own final samples)
    vlm_asked: bool = False  # the VLM has answered about the current candidates (and it is shown)
    vlm_redrawn: bool = False  # it answered on the first-yes redraw (the confirmation moves), shown above
    awaiting_human: bool = False
    privileged: bool = False  # the backend reads ground truth (the oracle, not a VLM)
    goal_located: bool = True  # False: the oracle has no goal to aim at (an unlocated image goal)
    teleop_moves: int = 0  # free moves, not steps of the budget
    distance_to_goal: float | None = None  # geodesic, to the success region
    in_region: bool | None = None
    distance_to_object: float | None = None  # straight line to the nearest goal object
    success_distance: float = 1.0  # what the success region is measured by (and the object in view)
    last_step: str = ""  # what the last step executed, by whom, and the VLM's choice if different
    running: bool = False  # Run is on (the app sets it)
    mode: str = "auto"  # who acts: the Control tab shows only what the mode uses
    recording: bool = False  # decisions are being recorded (shown in the status, not only the Record tab)
    collisions: int = 0
    success: bool | None = None
    goal_label: str = ""
    raw_image: np.ndarray | None = None
    annotated_image: np.ndarray | None = None
    map_image: np.ndarray | None = None
    pipeline_images: Mapping[str, np.ndarray] = field(default_factory=dict)
    prompt: str = ""
    answer: str = ""
    parsed: str = ""
    latency_s: float | None = None
    tokens: tuple[int, int] | None = None  # input, output
    cost_usd: float | None = None
    agreement: str = ""  # every decision this console saw
    recorded_agreement: str = ""  # only the decisions written to the record directory
