"""The agent contract shared by VLMnav and its baselines (docs/ARCHITECTURE.md, "Method").

    agent.reset(goal)
    proposal = agent.propose(obs)        # no backend call, no change to the agent's state
    decision = agent.decide(proposal)    # action + stop calls, concurrently; parsing; fallback
    action = agent.commit(proposal, decision, chosen=None | int, chooser="vlm" | "human")

An invalid action answer (backend error, unparseable, out of range) executes a NAMED fallback,
recorded as `fallback` in the step record (MethodSettings.fallback, default
"longest_unexplored": the longest unexplored move - the move the explore bias would favour -
else the longest move, else turn-around, else no motion). An invalid stop answer counts as no.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Sequence

import numpy as np

from vlmnav_app.errors import UserError
from vlmnav_app.types import Goal, Observation, PolarAction
from vlmnav_app.vlm.protocol import CallContext, VLMBackend, VLMResponse
from vlmnav_app.vlm.redact import redact

from .. import prompts, projection
from ..explored_map import ExploredMap, MapPatch
from ..navigability import Navigability
from ..parsing import CALL_FAILED, ParseResult, parse_action, parse_stop
from ..proposer import Candidate
from ..records import FALLBACK_NONE, CallRecord, StepRecord
from ..settings import MethodSettings
from .calls import call_pool
from ..termination import StopTracker

STOP_CHOICE = -1  # commit(..., chosen=STOP_CHOICE) stops the episode by hand
Chooser = str  # "vlm" | "human"


@dataclass
class Proposal:
    """Everything `propose` computed for one observation: the candidates, what each call will
    send, and the pipeline's intermediate results for the console."""

    step: int
    method: str
    obs: Observation
    goal: Goal
    phase: str  # "explore", or "confirm" after a first stop yes
    candidates: tuple[Candidate, ...]
    system_prompt: str
    action_prompt: str
    action_images: tuple[np.ndarray, ...]
    action_image_roles: tuple[str, ...]
    stop_prompt: str
    stop_images: tuple[np.ndarray, ...]
    stop_image_roles: tuple[str, ...]
    annotated: np.ndarray  # the current view as the model sees it
    foot_pixel: np.ndarray
    record: StepRecord
    navigability: Navigability | None = None
    map_patch: MapPatch | None = None
    timings_ms: dict[str, float] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    _redraw: Callable[[int | None], np.ndarray] | None = field(default=None, repr=False)
    _map: ExploredMap | None = field(default=None, repr=False)

    @property
    def valid_actions(self) -> tuple[int, ...]:
        return tuple(sorted(c.number for c in self.candidates))

    def candidate(self, number: int) -> Candidate | None:
        return next((c for c in self.candidates if c.number == number), None)

    def annotated_with(self, chosen: int | None) -> np.ndarray:
        """The annotated view with the chosen action's circle green (for logs and the console)."""
        return self._redraw(chosen) if self._redraw is not None else self.annotated

    def action_context(self) -> CallContext:
        return CallContext(
            kind="action",
            valid_actions=self.valid_actions,
            endpoints={c.number: c.endpoint for c in self.candidates},
            pose=self.obs.pose.as_tuple(),
            turns={c.number: (math.pi if c.kind == "turn_around" else c.theta) for c in self.candidates if c.turns_in_place},
        )

    def stop_context(self) -> CallContext:
        return CallContext(kind="stop", pose=self.obs.pose.as_tuple())

    def pipeline_images(self, map_size_m: float = 8.0, map_pixels: int = 400, with_map: bool = True) -> dict[str, np.ndarray]:
        """The stage images (the one builder; the console shows them): annotated view, floor
        mask, initial rays, top-down grid and, `with_map`, the explored map (20 ms)."""
        rgb = self.obs.rgb
        images: dict[str, np.ndarray] = {"annotated": self.annotated}
        nav = self.navigability
        if nav is not None:
            images["navigability"] = projection.floor_overlay(rgb, nav.floor_mask)
            images["rays"] = projection.draw_rays(images["navigability"], nav.ray_pixels)
            if nav.grid is not None:
                images["grid"] = nav.grid.image()
        if with_map and self._map is not None:
            pose = self.obs.pose
            endpoints = [(c.number, *c.endpoint) for c in self.candidates if c.endpoint is not None]
            images["map"] = self._map.render(
                (pose.x, pose.y), map_size_m, map_pixels, patch=self.map_patch, pose=pose, candidates=endpoints
            )
        return images


@dataclass
class Decision:
    """What `decide` concluded. `action` is the number to execute (the model's, or the
    fallback's; None for "no motion"); `stop` is True when this step ends the episode."""

    action: int | None
    valid: bool
    reason: str
    fallback: str
    stop_answer: bool | None
    stop: bool
    record: StepRecord
    candidates: tuple[Candidate, ...] | None = None  # PIVOT: its final samples; a first-yes redraw's moves
    redraw: "Proposal | None" = field(default=None, repr=False)  # the first-yes redraw (stop.first_yes_redraw)
    annotated_chosen: np.ndarray | None = field(default=None, repr=False)  # the view, choice in green

    @property
    def answer_text(self) -> str:
        """The model's raw answer to the action question (PIVOT: its last iteration's answers)."""
        calls = [c for c in self.record.calls if c.kind in ("action", "pivot")]
        if calls and calls[-1].kind == "pivot":
            last = calls[-1].iteration
            return "\n\n".join(c.raw_text for c in calls if c.iteration == last)
        return calls[-1].raw_text if calls else ""


class BaseAgent:
    """Shared machinery; subclasses implement `_build(obs)` (candidates, images, prompts)."""

    name = "base"

    def __init__(self, settings: MethodSettings, backend: VLMBackend):
        self.settings = settings
        self.backend = backend
        self.map = ExploredMap(settings.map)
        self.stop_tracker = StopTracker(settings.stop)
        self.goal: Goal | None = None
        self.step_index = 0
        self.last_turn_around_step: int | None = None
        self.last_action_turned_in_place = False  # side turns are offered only after one
        self.path: list[tuple[float, float]] = []
        self.history: deque[tuple[np.ndarray, str]] = deque(maxlen=max(settings.history.frames, 0) or 1)
        self.last_proposal: Proposal | None = None
        self.last_decision: Decision | None = None
        self.last_record: StepRecord | None = None

    # ------------------------------------------------------------------ contract

    def reset(self, goal: Goal) -> None:
        """Start a new episode (or a new GOAT subtask: the map is kept only if `keep_map`)."""
        self.reset_goal(goal, keep_map=False)

    def reset_goal(self, goal: Goal, keep_map: bool) -> None:
        self.goal = goal
        self.step_index = 0
        self.last_turn_around_step = None
        self.last_action_turned_in_place = False
        self.stop_tracker.reset()
        self.history.clear()
        self.last_proposal = self.last_decision = self.last_record = None
        if not keep_map:
            self.map.reset()
            self.path = []

    def adopt(self, source: "BaseAgent") -> None:
        """Stand where `source` stands (its explored map, path, turn and stop history), so that
        this agent's next proposal is the one its method would make at that step; the source is
        never changed. The teaching lab's views of other methods use it."""
        self.map.copy_from(source.map)
        self.path = list(source.path)
        self.step_index = source.step_index
        self.last_turn_around_step = source.last_turn_around_step
        self.last_action_turned_in_place = source.last_action_turned_in_place
        self.stop_tracker.consecutive_yes = source.stop_tracker.consecutive_yes

    def propose(self, obs: Observation) -> Proposal:
        self._require_goal()
        proposal = self._build(obs)
        self.last_proposal = proposal
        return proposal

    def _require_goal(self) -> Goal:
        """The goal; propose() refuses to build without one, so what it calls may take it from here."""
        if self.goal is None:
            raise UserError("the agent has no goal: call reset(goal) first")
        return self.goal

    def decide(self, proposal: Proposal) -> Decision:
        started = time.perf_counter()
        record = _copy_record(proposal.record)
        pool = call_pool()
        action_future = pool.submit(self._call, proposal.action_images, proposal.action_prompt, proposal.system_prompt, proposal.action_context())
        stop_future = pool.submit(self._call, proposal.stop_images, proposal.stop_prompt, "", proposal.stop_context())
        action_response, stop_response = action_future.result(), stop_future.result()
        decision = self._conclude(proposal, record, action_response, stop_response)
        decision.annotated_chosen = (decision.redraw or proposal).annotated_with(decision.action)
        record.latency_s = time.perf_counter() - started
        self.last_decision = decision
        return decision

    def commit(
        self,
        proposal: Proposal,
        decision: Decision | None = None,
        chosen: int | None = None,
        chooser: Chooser = "vlm",
        on_redraw: bool = False,
    ) -> PolarAction:
        """Execute: returns the PolarAction for env.step and updates the agent's state (stop
        counter, turn-around history, explored map, path, history, step index). `on_redraw`: a
        human's `chosen` is a number of the first-yes redraw (the drawing the person was shown
        with the VLM's choice on it), not of the proposal."""
        if proposal.step != self.step_index:
            raise UserError(f"step {proposal.step} was already committed (the agent is at step {self.step_index}); propose again")
        record = decision.record if decision is not None else _copy_record(proposal.record)
        pool: Sequence[Candidate] = proposal.candidates
        decisions_pool = False  # pool is the decision's own (PIVOT's samples, a first-yes redraw's moves)
        if decision is not None and decision.candidates and (chosen is None or chooser == "vlm"):
            pool, decisions_pool = decision.candidates, True  # PIVOT: the final iteration's samples
        elif on_redraw:
            if decision is None or decision.redraw is None:
                raise UserError("there are no confirmation moves to choose from at this step")
            # a redraw without moves leaves candidates None: its numbers are refused below as not offered
            pool, decisions_pool = decision.candidates or (), True
        if chosen is None:
            number = decision.action if decision is not None else None
            stop = decision is not None and decision.stop
        else:
            number, stop = (None, True) if chosen == STOP_CHOICE else (chosen, False)
        candidate = next((c for c in pool if c.number == number), None) if number is not None else None
        if number is not None and candidate is None:
            valid = ", ".join(str(c.number) for c in pool)
            raise UserError(f"action {number} is not offered this step (valid: {valid})")

        if decision is not None:
            self.stop_tracker.update(decision.stop_answer)
        record.consecutive_yes = self.stop_tracker.consecutive_yes
        if stop:
            action = PolarAction.stop_action()
        else:
            action = candidate.action() if candidate is not None else PolarAction()
        record.executed = {
            "number": number,
            "chooser": chooser if chosen is not None else "vlm",
            "kind": "stop" if stop else (candidate.kind if candidate is not None else "none"),
            "theta": action.theta,
            "r": action.r,
            "stop": action.stop,
        }
        redraw = decision.redraw if decision is not None and decisions_pool else None
        self._advance(proposal, number, action, candidate, view=redraw if redraw is not None else proposal)
        self.last_record = record
        return action

    def render_map(self, proposal: Proposal | None = None, size_m: float = 8.0, pixels: int = 400) -> np.ndarray:
        """The explored map around the agent (with the proposal's pending paint and candidates)."""
        proposal = proposal or self.last_proposal
        if proposal is None:
            return self.map.render((0.0, 0.0), size_m, pixels, path=self.path)
        pose = proposal.obs.pose
        endpoints = [(c.number, *c.endpoint) for c in proposal.candidates if c.endpoint is not None]
        return self.map.render(
            (pose.x, pose.y), size_m, pixels, patch=proposal.map_patch, pose=pose, path=[*self.path, (pose.x, pose.y)], candidates=endpoints
        )

    def step(self, obs: Observation) -> PolarAction:
        """propose -> decide -> commit; the record is `agent.last_record`."""
        proposal = self.propose(obs)
        decision = self.decide(proposal)
        return self.commit(proposal, decision)

    # ------------------------------------------------------------------ pieces

    def _advance(self, proposal: Proposal, number: int | None, action: PolarAction, candidate: Candidate | None, view: Proposal | None = None) -> None:
        """`view`: the proposal whose drawing the executed number refers to (a first-yes redraw's)."""
        if proposal.map_patch is not None:
            self.map.apply(proposal.map_patch)
        pose = proposal.obs.pose
        if not self.path or self.path[-1] != (pose.x, pose.y):
            self.path.append((pose.x, pose.y))
        if candidate is not None and candidate.kind == "turn_around":
            self.last_turn_around_step = proposal.step
        self.last_action_turned_in_place = candidate is not None and candidate.turns_in_place and not action.stop
        if self.settings.history.frames > 0:
            text = prompts.describe_action(number, action.theta, action.r, candidate is not None and candidate.kind == "turn_around", action.stop)
            self.history.append(((view or proposal).annotated_with(number), text))
        self.step_index += 1

    def _call(self, images: Sequence[np.ndarray], prompt: str, system: str, context: CallContext) -> VLMResponse:
        """One backend call; a backend that raises (it should not) becomes an error response."""
        started = time.monotonic()
        try:
            return self.backend.generate(list(images), prompt, system=system, context=context)
        except Exception as error:  # a backend bug must not end the episode
            message = redact(f"backend raised {type(error).__name__}: {error}")[:300]
            return VLMResponse(text="", error=message, error_kind="backend_crash", latency_s=time.monotonic() - started)

    def _conclude(self, proposal: Proposal, record: StepRecord, action_response: VLMResponse, stop_response: VLMResponse) -> Decision:
        parsed = self._parse_action_response(action_response, proposal.valid_actions)
        record.add_call(self._call_record("action", proposal.action_prompt, proposal.system_prompt, proposal.action_images, proposal.action_image_roles, action_response, parsed))
        stop_parsed = self._parse_stop_response(stop_response)
        record.add_call(self._call_record("stop", proposal.stop_prompt, "", proposal.stop_images, proposal.stop_image_roles, stop_response, stop_parsed))
        redraw = self._first_yes_redraw(proposal, stop_parsed)
        if redraw is None:
            return self._finish(proposal, record, parsed, stop_parsed)
        response = self._call(redraw.action_images, redraw.action_prompt, redraw.system_prompt, redraw.action_context())
        parsed = self._parse_action_response(response, redraw.valid_actions)
        record.add_call(self._call_record("action", redraw.action_prompt, redraw.system_prompt, redraw.action_images, redraw.action_image_roles, response, parsed))
        record.details["first_yes_redraw"] = True
        # The executed move is one of the confirmation moves: the step's record is in the
        # confirm phase (it said "explore", the proposal's phase, though the choice was not).
        record.phase = redraw.phase
        decision = self._finish(proposal, record, parsed, stop_parsed, list(redraw.candidates))
        decision.redraw = redraw
        return decision

    def _first_yes_redraw(self, proposal: Proposal, stop_parsed: ParseResult) -> Proposal | None:
        """The same step redrawn with the confirmation moves, when this stop answer is a first
        yes that does not stop yet (stop.first_yes_redraw: the public code's order)."""
        first_yes = stop_parsed.valid and bool(stop_parsed.value) and not self.stop_tracker.confirming
        if not (self.settings.stop.first_yes_redraw and first_yes and proposal.phase == "explore"):
            return None
        if self.stop_tracker.would_stop(True):
            return None
        return self._confirmation_proposal(proposal.obs)

    def _confirmation_proposal(self, obs: Observation) -> Proposal | None:
        """The confirm phase's proposal for `obs`; None where the method has no separate one."""
        return None

    def _finish(self, proposal: Proposal, record: StepRecord, parsed: ParseResult, stop_parsed: ParseResult, candidates=None) -> Decision:
        pool = candidates or proposal.candidates
        number: int | None  # None: the fallback is no motion
        if parsed.valid:
            number, fallback = int(parsed.value), FALLBACK_NONE
        else:
            number, fallback = choose_fallback(pool, self.settings.fallback)
        stop_answer = bool(stop_parsed.value) if stop_parsed.valid else None
        stop = self.stop_tracker.would_stop(stop_answer)
        record.action, record.action_valid, record.action_reason, record.fallback = number, parsed.valid, parsed.reason, fallback
        record.stop_answer, record.stop_valid, record.stop_reason = stop_answer, stop_parsed.valid, stop_parsed.reason
        record.stop = stop
        if candidates:
            record.details["final_candidates"] = [c.to_json() for c in candidates]
        return Decision(number, parsed.valid, parsed.reason, fallback, stop_answer, stop, record, tuple(candidates) if candidates else None)

    @staticmethod
    def _parse_action_response(response: VLMResponse, valid: Sequence[int]) -> ParseResult:
        if response.error:
            return ParseResult(False, reason=f"call failed: {response.error}", kind=CALL_FAILED)
        return parse_action(response.text, valid)

    @staticmethod
    def _parse_stop_response(response: VLMResponse) -> ParseResult:
        if response.error:
            return ParseResult(False, reason=f"call failed: {response.error}", kind=CALL_FAILED)
        return parse_stop(response.text)

    @staticmethod
    def _call_record(kind, prompt, system, images, roles, response: VLMResponse, parsed: ParseResult, iteration=None) -> CallRecord:
        call = CallRecord.from_response(kind, prompt, system, images, roles, response, iteration)
        call.parsed = parsed.to_json()
        return call

    def _steps_since_turn_around(self) -> int | None:
        if self.last_turn_around_step is None:
            return None
        return self.step_index - self.last_turn_around_step

    def _history_inputs(self) -> tuple[list[np.ndarray], list[str], str]:
        """Images, roles and preamble text for the K most recent steps (empty when K = 0)."""
        if self.settings.history.frames <= 0 or not self.history:
            return [], [], ""
        entries = list(self.history)
        images = [image for image, _ in entries]
        roles = [f"history-{len(entries) - i}" for i in range(len(entries))]
        return images, roles, prompts.history_text([text for _, text in entries])

    def _goal_inputs(self) -> tuple[list[np.ndarray], list[str]]:
        goal = self.goal
        if goal is not None and goal.kind == "image" and goal.image is not None:
            return [goal.image], ["goal"]
        return [], []

    def _stop_inputs(self, obs: Observation) -> tuple[str, tuple[np.ndarray, ...], tuple[str, ...]]:
        goal_images, goal_roles = self._goal_inputs()
        return prompts.stop_prompt(self._require_goal(), self._image_goal_category()), (obs.rgb, *goal_images), ("current-raw", *goal_roles)

    def _image_goal_category(self) -> str | None:
        """The category named beside an image goal (prompt.image_goal_names_object), else None."""
        goal = self.goal
        if self.settings.prompt.image_goal_names_object and goal is not None and goal.kind == "image":
            return goal.category or None
        return None

    def _layout(self, history: int, goal_images) -> prompts.ImageLayout:
        return prompts.ImageLayout(history=history, goal_image=bool(goal_images), goal_category=self._image_goal_category())

    def _new_record(self, obs: Observation, phase: str, candidates: Sequence[Candidate], nav: Navigability | None, timings: dict) -> StepRecord:
        goal = self._require_goal()
        return StepRecord(
            step=self.step_index,
            method=self.name,
            goal={"kind": goal.kind, "label": goal.label() if goal.kind != "image" else "goal image"},
            pose=list(obs.pose.as_tuple()),
            phase=phase,
            candidates=[c.to_json() for c in candidates],
            valid_actions=sorted(c.number for c in candidates),
            navigability=_navigability_summary(nav),
            timings_ms=dict(timings),
        )

    def _build(self, obs: Observation) -> Proposal:  # pragma: no cover - abstract
        raise NotImplementedError


def choose_fallback(candidates: Sequence[Candidate], policy: str) -> tuple[int | None, str]:
    """The named fallback for an invalid answer: (number or None for no motion, name). With no
    move, a side turn comes before turn-around: side turns are offered only after an in-place
    turn that led to no move either, and turning around again would undo it."""
    moves = [c for c in candidates if c.kind == "move"]
    turn = next((c for c in candidates if c.kind == "turn_around"), None)
    side_turn = next((c for c in candidates if c.kind == "side_turn"), None)

    def longest(pool):
        return max(pool, key=lambda c: (round(c.r, 6), -abs(c.theta), -c.number))

    if policy == "stay":
        return None, "fallback:stay"
    if policy == "turn_around" and turn is not None:
        return turn.number, "fallback:turn_around"
    unexplored = [c for c in moves if c.explored is False]
    if policy == "longest_unexplored" and unexplored:
        return longest(unexplored).number, "fallback:longest_unexplored"
    if moves:
        return longest(moves).number, "fallback:longest"
    if side_turn is not None:
        return side_turn.number, "fallback:side_turn"
    if turn is not None:
        return turn.number, "fallback:turn_around"
    return None, "fallback:stay"


def _navigability_summary(nav: Navigability | None) -> dict:
    if nav is None:
        return {}
    r = nav.r[nav.usable]
    return {
        "mode": nav.mode,
        "directions": int(len(nav.thetas)),
        "usable": int(nav.usable.sum()),
        "r_max": float(r.max()) if len(r) else None,
        "r_median": float(np.median(r)) if len(r) else None,
    }


def _copy_record(record: StepRecord) -> StepRecord:
    """A fresh record per decision, so deciding twice on one proposal does not mix calls."""
    return replace(record, calls=[], errors=[], candidates=list(record.candidates), timings_ms=dict(record.timings_ms), details=dict(record.details))
