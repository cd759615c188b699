"""One interactive episode: the core's stepper (simulator, agent, backend), one action at a time.
The console (console/app.py) and a study's participant (studies/) both drive it, so it is
here on the web shell under both.

The session knows nothing about viser. Every public method takes `self.lock` (re-entrant), so
two browser tabs pressing buttons at once cannot interleave half-steps; the app runs them on
one worker thread anyway.

The stepping, the goal's field for the oracle, the counters and success are the core's
(`vlmnav_app.core.stepper.EpisodeStepper`, built by `vlmnav_app.core.build`); this session adds
what only an interactive front end has: modes (auto, suggest, manual), the human's choice, teleop, the
agreement tally and recording. After every change the session shows a *pending* proposal for
the current observation (the method's `propose` is pure and cheap); a step asks the VLM,
optionally lets a human override, and the stepper commits, moves and measures.

Choices are action numbers; STOP (-1, the method's STOP_CHOICE) ends the episode.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any, Callable

import numpy as np

from vlmnav_app.core.build import EpisodeParts, backend_label, build_episode, resolve_scene
from vlmnav_app.core.events import StepEvent, finite_or_none
from vlmnav_app.core.recorder import Recorder, RecordingError
from vlmnav_app.core.stepper import EpisodeStepper, PendingStep, StepResult
from vlmnav_app.core.settings import EpisodeSettings
from vlmnav_app.errors import UserError
from vlmnav_app.scenes.catalog import list_scenes
from vlmnav_app.scenes.goals import goal_instances
from vlmnav_app.scenes.schema import OBJECTNAV_CATEGORIES, Scene
from vlmnav_app.types import Goal, Observation, PolarAction, Pose2D
from vlmnav_app.vlm import default_backend_name
from vlmnav_app.web.step_views import pipeline_images, proposal_prompt
from vlmnav_app.web.view_state import UNLOCATED_ORACLE_NOTE, CandidateView, Status, ViewState

from .agent_view import agent_view_image
from .agreement import AgreementTally, angle_difference_deg
from .map_view import explored_map_image
from .model_wait import watch_queue
from .serve_settings import MODES, ConsoleSettings, Mode, TeleopSettings

STOP = -1  # = vlmnav_app.method.STOP_CHOICE


@dataclass
class Pending:
    """What the panels show of the current observation: the stepper's pending step (its proposal
    and, once asked, the VLM's decision: read through, not copied) as candidate views."""

    observation: Observation
    step: PendingStep  # the stepper's; after the episode's last move, the last one's proposal
    candidates: tuple[CandidateView, ...]
    distance_to_goal: float | None = None  # geodesic, to the success region (not to the object)
    in_region: bool | None = None  # inside the goal's success region (None: goal not located)
    distance_to_object: float | None = None  # straight line to the nearest goal object
    vlm_action: CandidateView | None = None  # the VLM's choice (PIVOT: one of its final samples)

    @property
    def proposal(self) -> Any:  # vlmnav_app.method.Proposal
        return self.step.proposal

    @property
    def decision(self) -> Any:  # vlmnav_app.method.Decision, None until the VLM is asked
        return self.step.decision

    @property
    def vlm_choice(self) -> int | None:
        """The VLM's number, STOP, or None (not asked / no usable answer and no motion)."""
        if self.decision is None:
            return None
        if self.decision.stop:
            return STOP
        return self.decision.action


@dataclass
class LastExchange:
    """What the pipeline panel shows: the most recent VLM exchange, in the words sent."""

    prompt: str = ""
    answer: str = ""
    parsed: str = ""
    latency_s: float | None = None
    tokens: tuple[int, int] | None = None
    cost_usd: float | None = None


@dataclass(frozen=True)
class EpisodeProgress:
    """The stepper's state as the console reads it (counted by the core, never here)."""

    episode: int
    steps: int  # of the step budget (teleop moves are not among them)
    teleop_moves: int
    collisions: int
    path_length: float
    done: bool
    success: bool | None
    trajectory: tuple[tuple[float, float], ...] = field(default=())


class EpisodeSession:
    """The console's episode over the core's stepper. See the module docstring."""

    def __init__(self, settings: ConsoleSettings, recorder: Recorder | None = None,
                 teleop: TeleopSettings = TeleopSettings()):
        self.settings = settings
        self.episode_settings: EpisodeSettings = settings.episode
        self.teleop_settings = teleop
        self.lock = threading.RLock()
        self.recorder = recorder
        self.recording = recorder is not None
        self.mode: Mode = settings.mode
        self.ask_vlm_in_manual = True
        self.tally = AgreementTally()  # every decision of this console (recorded or not)
        self.recorded_tally = AgreementTally()  # only those written to the current recorder
        self.status: Status = "idle"
        self.message = ""
        self.goal: Goal | None = None
        self.pending: Pending | None = None
        self.last = LastExchange()
        self.episode_number = 0
        self._logged = False  # the episode's summary line was written
        self.seed = settings.seed
        self.parts: EpisodeParts | None = None  # load() builds them (the app loads before drawing)
        self.stepper: EpisodeStepper | None = None
        self.scene: Scene | None = None
        self.scene_name = ""
        self.backend_name = ""
        self.on_status: Callable[[Status, str], None] | None = None  # set by the app
        self.recording_problem = ""  # why the last write failed (a full disk): shown until one works again
        self.unrecorded = 0  # decisions that could not be written
        # A study's blind condition (studies/): the VLM is asked before the human chooses, in
        # manual mode, so its answer exists but is not shown; `reveal_vlm` False hides it
        # after the choice too. `record_extra` goes into every decision row (participant, block).
        self.precompute_vlm = False
        self.reveal_vlm = True
        self.record_extra: dict = {}
        # The lab's Be-the-VLM round on the current view is unanswered: the VLM's answer for this
        # view is not shown (suggest mode would give the quiz away) and cannot be accepted.
        self.quiz_open = False

    # the parts, as the app and tests read them
    env = property(lambda self: self.parts.env if self.parts else None)
    agent = property(lambda self: self.parts.agent if self.parts else None)
    backend = property(lambda self: self.parts.backend if self.parts else None)
    method = property(lambda self: self.episode_settings.method)
    model_id = property(lambda self: self.episode_settings.model or "")  # "" = the backend's default
    start_pose = property(lambda self: self.stepper.start_pose if self.stepper else None)

    @property
    def loaded_stepper(self) -> EpisodeStepper:
        """The episode's stepper, for what only runs on a loaded session (every step, the view)."""
        if self.stepper is None:
            raise RuntimeError("load() the session first: it has no episode yet")
        return self.stepper

    @property
    def loaded_scene(self) -> Scene:
        """The loaded scene, for what only runs on a loaded session (goals, the 3D view)."""
        if self.scene is None:
            raise RuntimeError("load() the session first: it has no scene yet")
        return self.scene

    # -- loading ---------------------------------------------------------------------------

    def load(self, scene: str | None = None, method: str | None = None, backend: str | None = None,
             model: str | None = None, base_url: str | None = None, settings: EpisodeSettings | None = None) -> None:
        """(Re)build scene, simulator, backend and agent (the core's composition root), then
        start a new episode. Anything that fails (unknown scene or method, missing API key, a
        bad camera) raises UserError before anything changes."""
        with self.lock:
            base = settings or self.episode_settings
            backend_name = backend or self.backend_name or base.vlm or default_backend_name()
            new_settings = base.with_(
                method=method or base.method,
                vlm=backend_name,
                model=(base.model if model is None else model) or None,
                base_url=base_url or base.base_url,
            )
            new_scene = resolve_scene(scene or self.scene_name or self.settings.scene or list_scenes()[0])
            parts = build_episode(new_settings, new_scene, seed=self.settings.seed)
            if self.parts is not None:
                self._finish_episode("abandoned")
                self.parts.close()
            self.parts, self.stepper, self.episode_settings = parts, parts.stepper, new_settings
            self.scene, self.scene_name, self.backend_name = new_scene, new_scene.name, backend_name
            self.goal = self._goal_for_scene()
            self.new_episode()

    def _goal_for_scene(self) -> Goal:
        """Keep the current goal when the new scene has it; else its first ObjectNav category."""
        scene = self.loaded_scene
        if self.goal is not None and goal_instances(scene, self.goal):
            return self.goal
        present = [c for c in OBJECTNAV_CATEGORIES if any(o.category == c for o in scene.objects)]
        category = present[0] if present else scene.objects[0].category
        return Goal.of_category(category)

    @property
    def privileged(self) -> bool:
        """The backend reads ground truth (the oracle): it is not a VLM."""
        return bool(getattr(self.backend, "privileged", False))

    @property
    def backend_label(self) -> str:
        return backend_label(self.backend) if self.backend is not None else ""

    # -- episodes --------------------------------------------------------------------------

    def new_episode(self, seed: int | None = None) -> None:
        """A new random start (the seed advances each time) with the current goal."""
        with self.lock:
            self._finish_episode("abandoned")
            if seed is not None:
                self.seed = seed
            elif self.episode_number:
                self.seed += 1
            self._begin(start=None)

    def reset(self) -> None:
        """Back to this episode's start pose, same goal."""
        with self.lock:
            self._finish_episode("abandoned")
            self._begin(start=self.start_pose)

    def set_goal(self, goal: Goal) -> None:
        """A new goal from where the agent stands: a new episode with a fresh agent state."""
        with self.lock:
            self._finish_episode("abandoned")
            pose = self.pending.observation.pose if self.pending else self.start_pose
            self.goal = goal
            self._begin(start=pose)

    def start_episode(self, goal: Goal, seed: int, start: Pose2D | None = None, max_steps: int | None = None) -> None:
        """An episode with this goal, from `start` (None: the random start of `seed`), with its
        own step budget when given (a study's decisions per episode)."""
        with self.lock:
            self._finish_episode("abandoned")
            if max_steps is not None:
                self.loaded_stepper.max_steps = max_steps
            self.goal, self.seed = goal, seed
            self._begin(start=start)

    def _begin(self, start: Pose2D | None) -> None:
        stepper = self.loaded_stepper
        assert self.goal is not None  # load() and every caller set one before a new episode
        stepper.reset(self.goal, seed=self.seed, start=start)
        self.episode_number += 1
        self._logged = False
        self.last = LastExchange()
        message = "" if stepper.located else "goal not located in this scene: distance and success are unknown"
        self.status, self.message = ("idle" if self.mode == "auto" else "awaiting_human"), message
        self._propose()
        if self.mode == "suggest" or self.precompute_vlm:
            self.ask_vlm()
            self.message = " · ".join(m for m in (message, self.message) if m)
            self.status = "awaiting_human"  # ask_vlm left "thinking"

    @property
    def counters(self) -> EpisodeProgress:
        stepper = self.loaded_stepper
        return EpisodeProgress(
            episode=self.episode_number,
            steps=stepper.steps,
            teleop_moves=stepper.teleop_moves,
            collisions=stepper.measures.value("collisions"),
            path_length=stepper.measures.value("path_length_m"),
            done=stepper.done,
            success=stepper.success,
            trajectory=tuple((pose.x, pose.y) for pose in stepper.trajectory),
        )

    def _finish_episode(self, outcome: str) -> None:
        """One summary line per episode that took at least one step (when recording)."""
        if self.recorder is None or not self.recording or self._logged or self.stepper is None \
                or self.stepper.steps == 0:
            return
        self._logged = True
        try:
            self._write_episode_line(self.recorder, outcome)
        except RecordingError as error:
            self._recording_failed(error)

    def _write_episode_line(self, recorder: Recorder, outcome: str) -> None:
        counters = self.counters
        recorder.record_episode({
            "episode": counters.episode, "scene": self.scene_name, "method": self.method,
            "backend": self.backend_name, "backend_label": self.backend_label, "goal": goal_json(self.goal),
            "outcome": outcome,
            "success": counters.success, "steps": counters.steps,
            "collisions": counters.collisions, "path_length": counters.path_length,
        })

    # -- proposing and deciding -------------------------------------------------------------

    def _propose(self) -> None:
        stepper = self.loaded_stepper
        step = stepper.pending
        assert stepper.observation is not None  # the pending step above refuses before reset()
        self.pending = Pending(observation=stepper.observation, step=step,
                               candidates=candidate_views(step.proposal.candidates),
                               distance_to_goal=finite_or_none(stepper.distance_to_goal()),
                               in_region=stepper.in_region(),
                               distance_to_object=stepper.distance_to_object())

    def ask_vlm(self) -> None:
        """Ask the VLM about the pending proposal (no-op when already asked)."""
        with self.lock:
            pending = self._require_pending()
            if pending.decision is not None:
                return
            self._set_status("thinking", f"asking {self.backend_label}")
            with watch_queue(self.backend, lambda text: self._set_status("thinking", text)):
                decision = self.loaded_stepper.decide()  # the shared limiter may queue it behind other sessions
            pool = candidate_views(decision.candidates) if decision.candidates else pending.candidates
            # A STOP has no arrow: the action question's number (asked before the stop question)
            # must not be highlighted anywhere beside "the VLM says STOP".
            pending.vlm_action = None if decision.stop else next((c for c in pool if c.number == decision.action), None)
            self.last = exchange(pending.proposal, decision)
            self.message = suggestion_text(pending, self.privileged and not self.loaded_stepper.located) if self.mode == "suggest" else ""

    def _require_pending(self) -> Pending:
        self.loaded_stepper.require_running()  # the one check of "ended / budget used up"
        assert self.pending is not None  # every reset() of a loaded session proposes
        return self.pending

    # -- acting ----------------------------------------------------------------------------

    def auto_step(self) -> None:
        """Auto mode: the VLM decides and its action runs."""
        with self.lock:
            self.ask_vlm()
            pending = self.pending
            assert pending is not None  # ask_vlm() refuses without one
            self._execute(pending, None, "vlm")

    def prepare_suggestion(self) -> None:
        """Suggest mode: ask the VLM and wait for the human (nothing moves)."""
        with self.lock:
            self.ask_vlm()
            self._set_status("awaiting_human", self.message)

    def human_choice(self, number: int, on_redraw: bool = False) -> None:
        """The human picks a number (or STOP). The VLM is asked first when it has not answered
        yet (suggest mode, or manual mode with the comparison on), so both choices exist.
        `on_redraw`: the number is one of the confirmation moves the VLM was shown after a
        first yes (a study shows the person that drawing: one numbering)."""
        with self.lock:
            pending = self._require_pending()
            offered = [c.number for c in shown_pool(pending, on_redraw)]
            if number != STOP and number not in offered:
                raise UserError(f"action {number} is not offered now (offered: {', '.join(map(str, offered))})")
            if pending.decision is None and (self.mode == "suggest" or self.ask_vlm_in_manual):
                self.ask_vlm()
            self._execute(pending, number, "human", on_redraw)

    def accept(self) -> None:
        """The human accepts the VLM's suggestion as it stands (a move, or a stop)."""
        with self.lock:
            pending = self._require_pending()
            if pending.decision is None:
                raise UserError("there is no VLM suggestion to accept: press Step for one, or pick a number")
            if self.quiz_open:
                raise UserError("answer the Be the VLM round first: accepting would show the VLM's choice")
            # After a first yes the VLM's number is one of the confirmation moves: recorded as such.
            self._execute(pending, None, "human", on_redraw=getattr(pending.decision, "redraw", None) is not None)

    def stop_here(self) -> None:
        """The human declares arrival: the episode ends (success only inside the goal's region)."""
        self.human_choice(STOP)

    def _execute(self, pending: Pending, chosen: int | None, chooser: str, on_redraw: bool = False) -> None:
        """Commit `chosen` (None: the VLM's decision as it stands); the stepper moves and measures."""
        self._set_status("moving", "")
        stepper = self.loaded_stepper
        result = stepper.commit(chosen=chosen, chooser=chooser, on_redraw=on_redraw)
        event = result.event
        step_images = self._record_step(result)
        self._after_move(result)
        if chooser == "human" and pending.decision is not None:
            human = pending.vlm_choice if chosen is None else chosen
            self._record(pending, human, event, step_images, on_redraw=on_redraw)
        if stepper.done:
            return
        if self.mode == "suggest" or self.precompute_vlm:
            self.ask_vlm()
        self._set_status("idle" if self.mode == "auto" else "awaiting_human", self.message)

    def teleop(self, kind: str) -> None:
        """A free move that is not a candidate: "left", "right", "forward", "turn_around".
        Not recorded as a decision and not committed to the agent (its map and history see
        only chosen actions); the next proposal starts from the new pose."""
        settings = self.teleop_settings
        actions = {
            "left": PolarAction.turn(math.radians(settings.turn_deg)),
            "right": PolarAction.turn(-math.radians(settings.turn_deg)),
            "forward": PolarAction(theta=0.0, r=settings.forward_m),
            "turn_around": PolarAction.turn(math.pi),
        }
        if kind not in actions:
            raise UserError(f"unknown teleop move {kind!r}")
        with self.lock:
            self._require_pending()
            stepper = self.loaded_stepper
            result = stepper.teleop(actions[kind])
            self._record_step(result)
            self._after_move(result)
            if not stepper.done:
                self._set_status("idle" if self.mode == "auto" else "awaiting_human", f"teleop: {kind}")

    def _after_move(self, result: StepResult) -> None:
        """Show the new observation; when the step ended the episode, say how."""
        stepper, event = self.loaded_stepper, result.event
        if not stepper.done:
            self._propose()
            return
        if result.proposal is not None:
            last = result.proposal
        else:  # a teleop move has none: the one shown before it (moves start from a pending step)
            assert self.pending is not None
            last = self.pending.proposal
        self.pending = Pending(observation=result.observation, step=PendingStep(last), candidates=(),
                               distance_to_goal=finite_or_none(event.outcome.distance_to_goal_m),
                               in_region=event.outcome.in_region,
                               distance_to_object=stepper.distance_to_object())
        success = stepper.success
        verdict = {True: "SUCCESS", False: "failure", None: "goal not located, success unknown"}[success]
        reason = "stop called" if stepper.stopped else f"step budget ({stepper.max_steps}) used up"
        self._set_status("stopped", f"{reason}: {verdict}")
        self._finish_episode("success" if success else ("stopped" if stepper.stopped else "budget"))

    # -- recording -------------------------------------------------------------------------

    def _record_step(self, result: StepResult) -> dict[str, str] | None:
        """Every step goes to steps.jsonl when recording (what a replay plays back); returns
        its images' names, None when nothing was written."""
        if self.recorder is None or not self.recording:
            return None
        extras = {"scene_name": self.scene_name, "method": self.method, "backend": self.backend_name,
                  "backend_label": self.backend_label, "mode": self.mode, "goal": goal_json(self.goal),
                  "max_steps": self.loaded_stepper.max_steps}
        try:
            return self.recorder.record_step(self.env, result, self.episode_number, extras)
        except RecordingError as error:
            self._recording_failed(error)
            return None

    def _record(self, pending: Pending, human: int | None, event: StepEvent,
                step_images: dict[str, str] | None = None, on_redraw: bool = False) -> None:
        row = decision_row(self, pending, human, event, on_redraw)
        self.tally.add(row)
        if self.recorder is None or not self.recording:
            return
        images = {"annotated": pending.proposal.annotated, "raw": pending.observation.rgb}
        try:
            self.recorder.record_decision(row, self.episode_number, event.index, images, step_images)
        except RecordingError as error:
            self._recording_failed(error, decision=True)
        else:
            self.recorded_tally.add(row)
            self._recording_worked()

    def _recording_failed(self, error: RecordingError, decision: bool = False) -> None:
        """A write failed (nothing half-written is left): the episode goes on, this decision
        is not recorded, the status line says so, and the next one is tried again (recording
        picks up by itself once there is space). Only a decision line's failure counts as a
        decision not recorded: a chosen step fails twice on a full disk (its steps.jsonl line,
        then its decision line), and counting both doubled the count."""
        if decision:
            self.unrecorded += 1
        written = self.recorder.decisions_written if self.recorder is not None else 0
        self.recording_problem = (f"recording paused: {error}; {written} decision(s) saved, "
                                  f"{self.unrecorded} not; retried at the next step")

    def _recording_worked(self) -> None:
        if self.recording_problem:
            self.recording_problem = ""
            self.message = f"recording resumed ({self.unrecorded} decision(s) were not recorded)"

    def _message_for_view(self, pending: Pending) -> str:
        """The status line; while a quiz round is open, without the suggestion it would spoil."""
        if not self.quiz_open or pending.decision is None:
            return self.message
        return " · ".join(m for m in (self._message_without_suggestion(pending),
                                      "the VLM's answer is hidden until the Be the VLM round is answered") if m)

    def _message_without_suggestion(self, pending: Pending) -> str:
        """The status line without suggest mode's line about `pending`'s decision."""
        suggestion = suggestion_text(pending, self.privileged and not self.loaded_stepper.located)
        return " · ".join(m for m in self.message.split(" · ") if m and m != suggestion)

    def _with_problem(self, message: str) -> str:
        if not self.recording or not self.recording_problem or self.recording_problem in message:
            return message
        return " · ".join(m for m in (self.recording_problem, message) if m)

    def set_recorder(self, recorder: Recorder | None) -> None:
        with self.lock:
            if recorder is not self.recorder:
                self.recorded_tally = AgreementTally()  # the Record tab counts what this directory got
            self.recorder = recorder
            self.recording = recorder is not None

    # -- mode ------------------------------------------------------------------------------

    def set_mode(self, mode: Mode) -> None:
        if mode not in MODES:
            raise UserError(f"unknown mode {mode!r}")
        with self.lock:
            self.mode = mode
            pending = self.pending
            if mode != "suggest" and pending is not None and pending.decision is not None:
                # The suggestion's "Enter / Y accepts" is suggest mode's; it must not outlive it.
                self.message = self._message_without_suggestion(pending)
            if self.status in ("idle", "awaiting_human"):
                self.status = "idle" if mode == "auto" else "awaiting_human"

    def _set_status(self, status: Status, message: str) -> None:
        self.status, self.message = status, self._with_problem(message)
        if self.on_status is not None:
            self.on_status(status, self.message)

    # -- what to show ----------------------------------------------------------------------

    def view(self) -> ViewState:
        with self.lock:
            pending, stepper = self.pending, self.loaded_stepper
            if pending is None:  # a loaded session has proposed (load() begins an episode)
                raise RuntimeError("load() the session first: it has nothing to show yet")
            counters = self.counters
            observation = pending.observation
            intrinsics = observation.intrinsics
            show_vlm = self.mode != "manual" and not self.quiz_open  # manual: the human chooses first
            decision = pending.decision
            # An answer that exists but must not be seen yet (blind: asked beforehand), or at all.
            hide_answer = (not show_vlm and decision is not None) or not self.reveal_vlm
            last = LastExchange(prompt=self.last.prompt) if hide_answer else self.last
            annotated = agent_view_image(pending, show_vlm=show_vlm and not hide_answer,
                                         awaiting_human=self.mode != "auto" and not counters.done)
            return ViewState(
                status=self.status,
                message=self._with_problem(self._message_for_view(pending)),
                episode=counters.episode,
                step=counters.steps,
                max_steps=stepper.max_steps,
                teleop_moves=counters.teleop_moves,
                pose=observation.pose.as_tuple(),
                cam_to_world=observation.cam_to_world,
                vfov=intrinsics.vfov_rad,
                aspect=intrinsics.width / intrinsics.height,
                trajectory=counters.trajectory,
                candidates=pending.candidates,
                vlm_choice=pending.vlm_choice if show_vlm else None,
                vlm_action=pending.vlm_action if show_vlm else None,
                vlm_asked=show_vlm and decision is not None,
                vlm_redrawn=show_vlm and getattr(decision, "redraw", None) is not None,
                awaiting_human=self.mode != "auto" and not counters.done,
                privileged=self.privileged,
                goal_located=bool(stepper.located),
                distance_to_goal=pending.distance_to_goal,
                in_region=pending.in_region,
                distance_to_object=pending.distance_to_object,
                success_distance=stepper.success_distance,
                last_step=last_step_text(stepper.last_event, with_vlm=self.reveal_vlm),
                collisions=counters.collisions,
                success=counters.success,
                goal_label=self.goal.label() if self.goal else "",
                raw_image=observation.rgb,
                annotated_image=annotated,
                map_image=explored_map_image(self.agent, pending.proposal if pending.candidates else None,
                                             ended_at=observation.pose if counters.done else None),
                # made when the Pipeline tab is drawn, after the sidebar images have gone (publish)
                pipeline_images=LazyImages(partial(pipeline_images, replace(pending, step=replace(pending.step)),
                                                   with_choice=not hide_answer)),
                prompt=last.prompt or proposal_prompt(pending.proposal),
                answer=last.answer,
                parsed=last.parsed,
                latency_s=last.latency_s,
                tokens=last.tokens,
                cost_usd=last.cost_usd,
                agreement=self.tally.summary_line() if self.reveal_vlm else "",
                recorded_agreement=self._recorded_summary() if self.reveal_vlm else "",
                mode=self.mode,
                recording=self.recording and self.recorder is not None,
            )

    def _recorded_summary(self) -> str:
        """The Record tab's figure: only what went to the recorder's directory."""
        if self.recorder is None:
            return "not recording"
        tally = self.recorded_tally
        steps = self.recorder.steps_written  # every step is kept for replay, decisions or not
        count = f"{tally.decisions} decision{'' if tally.decisions == 1 else 's'} recorded" + \
            (f" ({steps} step{'' if steps == 1 else 's'} kept for replay)" if steps else "")
        state = "" if self.recording else " (recording is off)"
        return count + state + (f": {tally.summary_line()}" if tally.decisions else "")

    def close(self) -> None:
        with self.lock:
            self._finish_episode("abandoned")
            if self.parts is not None:
                self.parts.close()
                self.parts = None


# -- reading the method's objects (the one place that knows their fields) -----------------------


def candidate_views(candidates) -> tuple[CandidateView, ...]:
    return tuple(CandidateView(number=c.number, theta=float(c.theta), r=float(c.r), label=c.label)
                 for c in candidates)


def exchange(proposal, decision) -> LastExchange:
    record = decision.record
    answers = []
    for call in record.calls:
        title = call.kind + (f" (iteration {call.iteration + 1})" if call.iteration is not None else "")
        text = call.raw_text or f"(no answer: {call.error})"
        answers.append(f"[{title}]\n{text}")
    if decision.stop:
        parsed = "STOP (the stop question said yes twice in a row)"
    elif decision.action is None:
        parsed = f"no motion ({decision.reason or decision.fallback})"
    else:
        parsed = f"action {decision.action}" + ("" if decision.valid else f" (fallback: {decision.reason})")
    if decision.stop_answer is not None and not decision.stop:
        parsed += f"; stop question: {'yes' if decision.stop_answer else 'no'}"
    prompt = proposal_prompt(proposal)
    redraw = getattr(decision, "redraw", None)
    if redraw is not None:  # the first yes: a second action question, on the confirmation moves
        prompt += (f"\n\n[action question after the first yes, with {len(redraw.action_images)} image(s): "
                   f"{', '.join(redraw.action_image_roles)}]\n{redraw.action_prompt}")
    return LastExchange(
        prompt=prompt,
        answer="\n\n".join(answers),
        parsed=parsed,
        latency_s=record.latency_s,
        tokens=(record.input_tokens, record.output_tokens),
        cost_usd=record.cost_usd,
    )


def last_step_text(event: StepEvent | None, with_vlm: bool = True) -> str:
    """What the last step executed and who chose it, and the VLM's choice when it differed
    (`with_vlm` False: not the VLM's choice, for a study block that never reveals it)."""
    if event is None:
        return ""
    executed = event.executed
    if executed.chooser == "teleop":
        return "a teleop move (not a step of the budget)"
    what = "STOP" if executed.stop else ("no motion" if executed.number is None else f"action {executed.number}")
    who = {"vlm": "the VLM's choice", "human": "your choice"}.get(executed.chooser, executed.chooser)
    text = f"executed {what} ({who})"
    if not with_vlm:
        return text
    if event.vlm_choice is not None:
        text += f"; the VLM chose {'STOP' if event.vlm_choice == STOP else event.vlm_choice}"
    elif executed.chooser == "human":
        text += "; the VLM was not asked" if event.decision is None else "; the VLM chose the same"
    return text


def suggestion_text(pending: Pending, oracle_unlocated: bool = False) -> str:
    """Suggest mode's line. `oracle_unlocated`: an oracle without a located goal has no goal
    field, so what it suggests only explores; the line says so."""
    text = _suggestion(pending)
    return f"{text} ({UNLOCATED_ORACLE_NOTE})" if oracle_unlocated and pending.vlm_choice is not None else text


def _suggestion(pending: Pending) -> str:
    choice = pending.vlm_choice
    if choice == STOP:
        return "the VLM wants to STOP here: Enter / Y accepts, or pick a number to keep going"
    if choice is None:
        return "the VLM gave no usable answer: pick a number"
    if pending.vlm_action is not None and pending.vlm_action not in pending.candidates \
            and getattr(pending.decision, "redraw", None) is not None:
        return (f"after a first yes the VLM was shown the confirmation moves and chose one (heading "
                f"{math.degrees(pending.vlm_action.theta):+.0f} deg): Enter / Y accepts it, or pick a number")
    if pending.vlm_action is not None and pending.vlm_action not in pending.candidates:
        return (f"the VLM chose a point of its own final samples (heading "
                f"{math.degrees(pending.vlm_action.theta):+.0f} deg): Enter / Y accepts it")
    return f"the VLM suggests {choice}: Enter / Y accepts, or pick another number"


class LazyImages(Mapping):
    """Images made on first use, once: the Pipeline tab's (13 ms of stage images and mosaic a
    step at 512x288) are made after the sidebar's annotated view and map have been sent, so those
    reach the browser first. Made from a copy of the step's `Pending` taken by `view`."""

    def __init__(self, make: Callable[[], dict[str, np.ndarray]]):
        self._make: Callable[[], dict[str, np.ndarray]] | None = make
        self._images: dict[str, np.ndarray] | None = None

    def _made(self) -> dict[str, np.ndarray]:
        if self._images is None:
            make = self._make
            assert make is not None  # dropped only once the images are made
            self._images = make()
            self._make = None
        return self._images

    def __getitem__(self, key: str) -> np.ndarray:
        return self._made()[key]

    def __iter__(self):
        return iter(self._made())

    def __len__(self) -> int:
        return len(self._made())


def shown_pool(pending: Pending, on_redraw: bool) -> tuple[CandidateView, ...]:
    """The candidates a human's number refers to: the proposal's, or (`on_redraw`) the
    confirmation moves the VLM chose among after a first yes."""
    decision = pending.decision
    if not on_redraw:
        return pending.candidates
    if decision is None or getattr(decision, "redraw", None) is None:
        raise UserError("there are no confirmation moves to choose from at this step")
    return candidate_views(decision.candidates)


def decision_row(session: EpisodeSession, pending: Pending, human: int | None, event: StepEvent,
                 on_redraw: bool = False) -> dict:
    """The recorded line for one step where the VLM and a human both chose (`on_redraw`: the
    human chose among the confirmation moves, the VLM's pool)."""
    vlm = pending.vlm_choice
    pool = shown_pool(pending, on_redraw)
    human_theta = _theta_of(pool, human)
    vlm_theta = pending.vlm_action.theta if pending.vlm_action is not None else None
    angle = angle_difference_deg(vlm_theta, human_theta) if vlm_theta is not None and human_theta is not None else None
    same_pool = pending.vlm_action is None or pending.vlm_action in pool
    agreed = (vlm == human) if same_pool else (angle is not None and angle < 1.0)
    record = pending.decision.record
    return {
        "time": time.time(),
        "scene": session.scene_name,
        "method": session.method,
        "backend": session.backend_name,
        "model": getattr(session.backend, "model", ""),
        "model_version": record.model,
        "mode": session.mode,
        # Could the human have seen the VLM's choice before choosing (anchoring)?
        "vlm_visible_before_choice": session.mode == "suggest",
        "goal": goal_json(session.goal),
        "pose": list(pending.observation.pose.as_tuple()),
        "candidates": [{"number": c.number, "theta": c.theta, "r": c.r, "label": c.label}
                       for c in pool],
        "human_chose_on": "confirmation" if on_redraw else "proposal",
        "vlm_candidates": None if same_pool else [{"number": c.number, "theta": c.theta, "r": c.r}
                                                  for c in candidate_views(pending.decision.candidates)],
        "prompt": session.last.prompt,
        "raw_answer": session.last.answer,
        "parsed": session.last.parsed,
        "vlm_choice": vlm,
        "human_choice": human,
        "vlm_theta": vlm_theta,
        "human_theta": human_theta,
        "agreed": agreed,
        "angle_difference_deg": angle,
        "distance_to_goal_before": pending.distance_to_goal,
        "latency_s": record.latency_s,
        "usage": {"input_tokens": record.input_tokens, "output_tokens": record.output_tokens,
                  "cost_usd": record.cost_usd},
        "outcome": {
            "pose": list(event.outcome.pose.as_tuple()),
            "collided": event.outcome.collided,
            "distance_to_goal": event.outcome.distance_to_goal_m,
            "in_success_region": event.outcome.in_region,
            "episode_done": session.counters.done,
            "success": session.counters.success,
        },
        "step_record": record.to_dict(),
        **session.record_extra,
    }


def _theta_of(candidates, number: int | None) -> float | None:
    return next((c.theta for c in candidates if c.number == number), None)


def goal_json(goal: Goal | None) -> dict | None:
    if goal is None:
        return None
    return {"kind": goal.kind, "text": goal.text, "category": goal.category, "instance_id": goal.instance_id}
