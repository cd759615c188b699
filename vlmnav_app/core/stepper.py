"""The one episode stepper under every front end.

    stepper = EpisodeStepper(env, agent, backend, max_steps=40)
    stepper.reset(goal, seed=seed, start=None)      # a new episode (env.reset, agent.reset)
    result = stepper.step()                         # headless: propose -> decide -> commit -> move
    ...or in parts (the console):
    proposal = stepper.propose()                    # pure, cached until the next move
    decision = stepper.decide()                     # the VLM, once per observation
    result = stepper.commit(chosen=n, chooser="human")  # a human's choice overrides the VLM's
    stepper.next_subtask(goal)                      # GOAT: the next goal from where it stands

Every step returns one `StepResult`: the `StepEvent` (built once, after the move), the proposal
and decision it was made from, the observation it arrived at and the subtask's measures after it.
A writer (`core/replay_log.py`, in the format of `core/run_format.py`) needs nothing else: it never
reads the live stepper.
The measures (`MeasureSet`, one per subtask) are updated here and nowhere else. A stop does not step the simulator (it does not move; no extra render). A
subtask is over at a stop or when its step budget is used up; `done` says so.

The goal's geodesic field reaches a privileged backend (the oracle) through `_inform_backend`,
the only place that knows backends may read ground truth. A goal that matches no object of the
scene ("not located": an uploaded image, say) still reaches the agent; distance, region and
success are then unknown (None).
"""

from __future__ import annotations

import time
from contextlib import nullcontext
from dataclasses import dataclass
from functools import partial
from typing import Any, Callable, ContextManager

from ..errors import UserError
from ..types import Goal, Observation, PolarAction, Pose2D
from .events import (
    CandidateSummary,
    DecisionSummary,
    ExecutedAction,
    Outcome,
    ProposalSummary,
    StepEvent,
    finite_or_none,
    step_usage,
)
from .measures import MeasureSet, SubtaskStart


@dataclass
class PendingStep:
    """The one pending state of a step: the current observation's proposal and, once asked, the
    VLM's decision (the console's panels read it through `stepper.pending`, never a copy)."""

    proposal: Any
    started: float = 0.0  # monotonic time the step's work began (its wall time counts from here)
    decision: Any = None


@dataclass(frozen=True)
class StepResult:
    """What one step returns: the event and the live objects it was made from. The proposal,
    decision and `map_image` belong to this step (the next step makes new ones)."""

    event: StepEvent
    proposal: Any  # vlmnav_app.method.Proposal; None for a teleop move
    decision: Any  # vlmnav_app.method.Decision; None when nobody asked the VLM
    observation: Observation  # where the step arrived (a stop: where it was called)
    measures: dict[str, Any]  # the subtask's measures after this step (MeasureSet.values())
    map_image: Callable[[], Any] | None = None  # the explored map with this step's candidates

    def chosen_number(self) -> int | None:
        """The candidate drawn as executed: the executed number, else the VLM's (a stop draws none)."""
        if self.event.executed.stop:
            return None
        number = self.event.executed.number
        if number is None and self.decision is not None:
            number = self.decision.action
        return number


class EpisodeStepper:
    """One environment + agent + backend; see the module docstring."""

    def __init__(self, env: Any, agent: Any, backend: Any, max_steps: int,
                 waiting: Callable[[], ContextManager[Any]] = nullcontext):
        """`waiting`: entered while the VLM is asked (eval's episodes in flight give up their
        turn at the CPU then: `evaluation/cpu_turns.py`)."""
        if max_steps < 1:
            raise UserError(f"max_steps must be at least 1, got {max_steps}")
        self.env, self.agent, self.backend, self.max_steps = env, agent, backend, max_steps
        self._waiting = waiting
        self.goal: Goal | None = None
        self.field = None
        self.observation: Observation | None = None
        self.pose: Pose2D | None = None
        self.start_pose: Pose2D | None = None
        self.subtask = -1
        self.measures = MeasureSet()
        self.trajectory: list[Pose2D] = []
        self.last_event: StepEvent | None = None  # what the console's status line words
        self._pending: PendingStep | None = None
        self._ended = False

    # -- episodes and subtasks ------------------------------------------------------------

    def reset(self, goal: Goal, *, seed: int, start: Pose2D | None = None) -> Observation:
        """A new episode: the simulator from `start` (None: a seeded random start), the agent and
        the backend restarted."""
        field = self.locate(goal)
        self.observation, info = self.env.reset(seed=seed, start=start, goal=goal if field else None)
        self.pose = self.start_pose = info["pose"]
        self.trajectory = [self.pose]
        _restart_backend(self.backend, seed)
        self.agent.reset(goal)
        self.subtask = -1
        self._begin_subtask(goal, field)
        return self.observation

    def next_subtask(self, goal: Goal, *, keep_map: bool = False) -> None:
        """GOAT: the next goal from where the last subtask ended (the pose is kept). The agent
        restarts for the goal; `keep_map=True` keeps its explored map (`agent.reset_goal`)."""
        field = self.locate(goal)
        self.env.set_goal(goal if field else None)
        self.agent.reset_goal(goal, keep_map=keep_map)
        self._begin_subtask(goal, field)

    def locate(self, goal: Goal):
        """The goal's geodesic field, or None when no object of the scene is known to match."""
        try:
            return self.env.goal_field(goal)
        except UserError:
            return None

    def _begin_subtask(self, goal: Goal, field: Any) -> None:
        assert self.pose is not None  # reset() placed the body
        self.goal, self.field = goal, field
        self.subtask += 1
        self._pending, self._ended, self.last_event = None, False, None
        _inform_backend(self.backend, self.env, field)
        self.measures = MeasureSet()
        self.measures.reset(SubtaskStart(
            start=self.pose,
            shortest_path_m=self._distance(self.pose) if field is not None else float("inf"),
            max_steps=self.max_steps,
            goal_kind=goal.kind,
        ))

    # -- one step -------------------------------------------------------------------------

    def propose(self) -> Any:
        """The method's proposal for the current observation (pure; cached until the next move)."""
        return self._pending_step().proposal

    def _pending_step(self) -> PendingStep:
        self.require_running()
        if self._pending is None:
            started = time.monotonic()
            self._pending = PendingStep(self.agent.propose(self.observation), started)
        return self._pending

    @property
    def pending(self) -> PendingStep:
        """The pending step of the current observation (proposed on first use)."""
        return self._pending_step()

    def decide(self) -> Any:
        """The VLM's decision on the current proposal (asked once per observation)."""
        pending = self._pending_step()
        if pending.decision is None:
            with self._waiting():
                pending.decision = self.agent.decide(pending.proposal)
        return pending.decision

    @property
    def decision(self) -> Any:
        """The decision on the pending proposal, None when the VLM was not asked yet."""
        return self._pending.decision if self._pending is not None else None

    def step(self) -> StepResult:
        """Headless: the VLM decides and its action runs."""
        self.decide()
        return self.commit()

    def commit(self, chosen: int | None = None, chooser: str = "vlm", on_redraw: bool = False) -> StepResult:
        """Execute `chosen` (None: the VLM's decision as it stands; STOP_CHOICE: stop), move the
        simulator and update the measures. `on_redraw`: `chosen` numbers the first-yes redraw's
        confirmation moves (agent.commit)."""
        pending = self._pending_step()
        proposal, decision = pending.proposal, pending.decision
        action: PolarAction = self.agent.commit(proposal, decision, chosen=chosen, chooser=chooser,
                                                on_redraw=on_redraw)
        number = decision.action if chosen is None and decision is not None else chosen
        executed = ExecutedAction(action.theta, action.r, action.stop, None if action.stop else number, chooser)
        vlm_choice = _vlm_choice(decision)
        return self._move(action, executed, proposal, decision, pending.started,
                          vlm_choice if vlm_choice != _choice_of(executed, number) else None)

    def teleop(self, action: PolarAction) -> StepResult:
        """A free move that is not a candidate: it moves the body (path length, collisions) but
        is not a step of the budget (`teleop_moves` counts it) and is not committed to the agent
        (its map and history see only chosen actions)."""
        self.require_running()
        executed = ExecutedAction(action.theta, action.r, action.stop, None, "teleop")
        return self._move(action, executed, None, None, time.monotonic(), None)

    def _move(self, action, executed, proposal, decision, started, vlm_choice) -> StepResult:
        assert self.observation is not None and self.pose is not None and self.goal is not None  # require_running
        pose_seen, pose_before = self.observation.pose, self.pose
        collided, travelled = False, 0.0
        if not action.stop:  # a stop does not move; the simulator is not stepped
            self.observation, _reward, _terminated, _truncated, info = self.env.step(action)
            self.pose = info["pose"]
            collided, travelled = bool(info.get("collided")), float(info.get("distance_travelled", 0.0))
        self.trajectory.append(self.pose)  # one pose per step (a stop repeats the last)
        self._pending = None
        # The method's record of the step (the same object as decision.record when the VLM was
        # asked; a manual choice has one too); a teleop move has none.
        record = None if executed.chooser == "teleop" else self.agent.last_record
        event = StepEvent(
            subtask=self.subtask,
            index=self.steps,
            goal_kind=self.goal.kind,
            pose_seen=pose_seen,
            proposal=_proposal_summary(proposal),
            decision=_decision_summary(decision),
            executed=executed,
            outcome=Outcome(
                pose_before=pose_before,
                pose=self.pose,
                collided=collided,
                distance_travelled_m=travelled,
                in_region=self.in_region(),
                distance_to_goal_m=self.distance_to_goal(),
            ),
            usage=step_usage(record),
            wall_time_s=time.monotonic() - started,
            vlm_choice=vlm_choice,
            record=record.to_dict() if record is not None else None,
        )
        self.measures.update(event)
        self._ended = action.stop or self.steps >= self.max_steps
        self.last_event = event
        render_map = getattr(self.agent, "render_map", None)
        map_image = partial(render_map, proposal) if proposal is not None and callable(render_map) else None
        return StepResult(event, proposal, decision, self.observation, self.values(), map_image)

    # -- state ----------------------------------------------------------------------------

    @property
    def steps(self) -> int:
        """Actions of the budget taken in this subtask (teleop moves are not among them)."""
        return self.measures.value("steps") if self.subtask >= 0 else 0

    @property
    def teleop_moves(self) -> int:
        return self.measures.value("teleop_moves") if self.subtask >= 0 else 0

    @property
    def done(self) -> bool:
        """The subtask is over: a stop, or the step budget used up."""
        return self._ended

    @property
    def stopped(self) -> bool:
        return self.measures.value("stopped")

    @property
    def end_reason(self) -> str | None:
        if not self._ended:
            return None
        return "stop" if self.stopped else "max_steps"

    @property
    def located(self) -> bool:
        return self.field is not None

    @property
    def success(self) -> bool | None:
        """None while running or when the goal is not located; else the Success measure."""
        if not self._ended or self.field is None:
            return None
        return bool(self.measures.value("success"))

    def values(self) -> dict[str, Any]:
        """The subtask's measures (success, spl, path_length_m, steps, collisions, usage...)."""
        return self.measures.values()

    def in_region(self) -> bool | None:
        if self.field is None:
            return None
        return bool(self.field.in_region(self.pose.x, self.pose.y))

    def distance_to_goal(self) -> float | None:
        """Geodesic metres to the goal's success region, not to the object (inf: unreachable;
        None: not located)."""
        return None if self.field is None else self._distance(self.pose)

    def distance_to_object(self) -> float | None:
        """Straight-line metres to the nearest goal object's footprint (what the success region
        is measured from: within `success_distance` and in view counts); None: not located."""
        if self.field is None:
            return None
        return float(self.env.object_distance(self.goal, self.pose.x, self.pose.y))

    @property
    def success_distance(self) -> float:
        return float(self.env.regions.config.success_distance_m)

    def _distance(self, pose: Pose2D) -> float:
        assert self.field is not None  # callers ask only when the goal is located
        return float(self.field.distance(pose.x, pose.y))

    def require_running(self) -> None:
        """Refuse a step (one line, for the console's user) after reset is missing or the
        subtask has ended."""
        if self.observation is None:
            raise RuntimeError("call reset() before stepping")
        if self._ended:
            if self.stopped:
                raise UserError("the episode has ended: press New episode or Reset")
            raise UserError(f"the step budget ({self.max_steps}) is used up: press New episode or Reset")


# -- the one place that knows what backends may be told -------------------------------------


def _inform_backend(backend: Any, env: Any, field: Any) -> None:
    """Hand the ground truth to a privileged backend (the oracle): the goal's geodesic field and
    the simulator's dry-run move (where the body would really end, sliding as the episode does),
    both None when the goal is not located. Non-privileged backends never see ground truth."""
    if backend.privileged:  # part of the VLMBackend protocol
        backend.set_ground_truth(field, env.dry_run_move if field is not None else None)


def _restart_backend(backend: Any, seed: int) -> None:
    """Seeded policies (the random one) restart per episode, so an episode replays alone."""
    reset = getattr(backend, "reset", None)
    if callable(reset):
        reset(seed)


# -- summaries of the method's objects -------------------------------------------------------


def _vlm_choice(decision: Any) -> int | None:
    if decision is None:
        return None
    return -1 if decision.stop else decision.action


def _choice_of(executed: ExecutedAction, number: int | None) -> int | None:
    return -1 if executed.stop else number


def _proposal_summary(proposal: Any) -> ProposalSummary | None:
    if proposal is None:
        return None
    return ProposalSummary(
        phase=proposal.phase,
        candidates=tuple(CandidateSummary(c.number, c.kind, float(c.theta), float(c.r), c.label)
                         for c in proposal.candidates),
    )


def _decision_summary(decision: Any) -> DecisionSummary | None:
    if decision is None:
        return None
    return DecisionSummary(
        action=decision.action, valid=bool(decision.valid), stop=bool(decision.stop),
        reason=decision.reason or "", fallback=decision.fallback, stop_answer=decision.stop_answer,
    )


__all__ = ["EpisodeStepper", "PendingStep", "StepResult", "finite_or_none"]
