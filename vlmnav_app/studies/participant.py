"""One participant's run of a study, on a per-client console session.

The participant's state (code, items, position) lives here and survives reloads: each new
connection gets a new `StudyPage` (page.py: the participant's page, never the console) on the
same `EpisodeSession`, and `show(page)` draws the study on it again. The participant sees the
instructions, enters a code, then picks actions until the completion code. The episode loop is
the session's (and so the core's): this file only configures each episode (scene, goal, start,
condition, what the block shows) and records who decided under what.

A code and its folder are the roster's (roster.py): a code in use is refused, the same browser
coming back with its code resumes at the decision it left (resume.py), after a restart too.

An episode block (`kind = "episode"`, baseline.py) is a human baseline: no model is asked; the
person presses the candidate numbers, Stop here and (with `teleop = true`) teleop moves until Stop
or the step budget; every step and the episode's measures are recorded, and a returning
participant resumes at the step they left (the inputs pressed again).
"""

from __future__ import annotations

import math
import secrets
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from vlmnav_app.core.recorder import DECISIONS_FILE, EPISODES_FILE, STEPS_FILE, read_jsonl
from vlmnav_app.web.episode_session import last_step_text
from vlmnav_app.errors import UserError
from vlmnav_app.scenes.goals import resolve_goal
from vlmnav_app.types import Pose2D
from vlmnav_app.web import safe_text
from vlmnav_app.web.safe_text import markdown
from vlmnav_app.web.widgets import ChoiceOptions

from . import baseline
from .baseline import StudyRecorder
from .page import StudyPage, decision_view
from .protocol import CODE_PATTERN, StudyItem, StudyProtocol
from .resume import replay
from .roster import PARTICIPANT_FILE, Claim, Roster, write_participant

__all__ = ["PARTICIPANT_FILE", "Participant"]


@dataclass
class Participant:
    protocol: StudyProtocol
    roster: Roster
    browser: str | None = None  # the digest of the browser's session cookie (roster.browser_digest)
    number: int = 0  # 1, 2, ... given at Start from the folders on disk (Latin-square row: number - 1)
    items: list[StudyItem] = field(default_factory=list)
    code: str = ""
    position: int = -1  # -1: instructions; len(items): finished
    completion_code: str = ""
    started_at: float | None = None
    finished_at: float | None = None
    directory: Path | None = None
    resumed: int = 0  # how many times this participant came back (after a restart, another tab)

    def __post_init__(self) -> None:
        self.app: StudyPage | None = None

    @property
    def widgets(self) -> dict:
        return self.app.widgets if self.app is not None else {}

    @property
    def _page(self) -> StudyPage:
        """The page the participant acts on (show() set it; its widgets call what needs it)."""
        assert self.app is not None, "show() first"
        return self.app

    @property
    def _directory(self) -> Path:
        """The participant's folder (given by the roster's claim at Start)."""
        assert self.directory is not None, "start() first"
        return self.directory

    @property
    def item(self) -> StudyItem | None:
        return self.items[self.position] if 0 <= self.position < len(self.items) else None

    @property
    def finished(self) -> bool:
        return bool(self.items) and self.position >= len(self.items)

    # -- the page ------------------------------------------------------------------------------

    def show(self, page: StudyPage) -> None:
        """Draw the study on a (new) connection's page."""
        self.app = page
        w = page.widgets
        w["intro"].content = safe_text.join([
            markdown("## {title}", title=self.protocol.title),
            markdown("{instructions}", instructions=self.protocol.instructions or "Follow the prompts below."),
        ])
        w["start"].on_click(lambda e: page.from_ui(e, lambda: self.start(w["code"].value)))
        w["choices"].on_click(lambda e: page.from_ui(e, lambda: self._choose_label(e.target.value)))
        w["accept"].on_click(lambda e: page.from_ui(e, self.accept))
        w["next"].on_click(lambda e: page.from_ui(e, self.next))
        page.hotkeys(self.choose, self.accept)
        page.after_publish = self.refresh
        page.session.on_status = self._status
        if self.item is not None:
            def again() -> None:
                item = self.item
                assert item is not None  # the item seen above: moving on is another job on the session
                page.show_block(item.show, page.session.scene)
                self._controls(item)

            page.submit(again, queue=True)
        else:
            self.refresh()

    def _status(self, status: str, message: str) -> None:
        """The session's mid-job status: only the model's queue is a participant's to know."""
        if status == "thinking" and "waiting for the model" in message and self.app is not None:
            self.app.widgets["wait"].content = markdown("*{message}*", message=message)

    def refresh(self) -> None:
        """The study's widgets from the participant's state and the session's view."""
        page = self.app
        if page is None:
            return
        w, item = page.widgets, self.item
        started = self.position >= 0
        session = page.session
        done = item is not None and session.stepper.done
        page.draw(show_model=item is not None and item.condition == "suggest", active=item is not None)
        w["intro"].visible = not started
        w["wait"].content = safe_text.EMPTY
        w["code"].visible = w["start"].visible = not started
        w["accept"].visible = item is not None and not done and item.condition == "suggest"
        w["accept"].disabled = session.pending is None or session.pending.decision is None
        w["next"].visible = done
        if "stop" in page.controls:
            page.controls["stop"].visible = item is not None and not done
        if "teleop" in page.controls:
            page.controls["teleop"].visible = item is not None and not done
        w["progress"].content = self._progress(done)
        last = last_step_text(session.stepper.last_event, with_vlm=session.reveal_vlm) if item is not None else ""
        w["last"].content = markdown("Last step: {last}", last=last) if last else safe_text.EMPTY
        if started and not self.finished:
            w["next"].label = "Next episode" if self.position + 1 < len(self.items) else "Finish"

    def _progress(self, done: bool):
        if self.position < 0:
            return markdown("Enter your participant code below, then press **Start the study**.")
        if self.finished:
            return markdown("## Thank you!\nYou have finished the study. Your completion code: **{code}**",
                            code=self.completion_code)
        item, session = self.item, self._page.session
        assert item is not None  # the position is past the instructions and not finished
        where = self._where(item)
        how = {"suggest": "the VLM's choice is shown first", "blind": "choose first",
               "human": "you drive the whole episode: pick numbers, press Stop here at the goal"}[item.condition]
        after = " · episode finished: press the button below" if done else ""
        if item.block_kind == baseline.KIND:
            step = min(session.stepper.steps + 1, session.stepper.max_steps)
            return markdown("**Episode {n} of {total}** ({where}; {how})  \nGoal: **{goal}** · step {d} of {m}"
                            "{after}", n=self.position + 1, total=len(self.items), where=where, how=how,
                            goal=goal_words(session.goal), d=step, m=session.stepper.max_steps, after=after)
        decision = min(session.stepper.steps + 1, session.stepper.max_steps)
        view = self._page.view
        stage = "  \nThe VLM said it may be at the goal; the numbers are its confirmation moves." \
            if view is not None and view.on_redraw else ""
        return markdown("**Episode {n} of {total}** ({where}; {how})  \nGoal: **{goal}** · decision {d} of {m}"
                        "{after}{stage}", n=self.position + 1, total=len(self.items), where=where, how=how,
                        goal=goal_words(session.goal), d=decision, m=session.stepper.max_steps, after=after,
                        stage=stage)

    def _where(self, item: StudyItem) -> str:
        if item.kind == "probe":
            assert item.probe is not None  # items_for numbers every probe it makes
            return "probe {n} of {total}".format(n=item.probe + 1, total=len(self.protocol.probes))
        return f"block {self._block_number(item)} of {len(self.protocol.blocks)}"

    def _block_number(self, item: StudyItem) -> int:
        order = []
        for it in self.items:
            if it.kind == "block" and it.block not in order:
                order.append(it.block)
        return order.index(item.block) + 1

    # -- the run -------------------------------------------------------------------------------

    def start(self, code: str) -> None:
        code = (code or "").strip()
        if self.position >= 0:
            raise UserError("the study has already started")
        if not CODE_PATTERN.fullmatch(code):
            raise UserError("enter the participant code you were given: 1-32 letters, digits, - or _")
        claim = self.roster.claim(code, self.browser, lambda c: self._first_save(code, c))
        self.code, self.number, self.directory = code, claim.number, claim.directory
        self.items = self.protocol.items_for(self.number - 1)
        if claim.saved is None:
            self._page.session.set_recorder(StudyRecorder(self.directory))
            self._begin(0)
            return
        self._resume(claim.saved)

    def _first_save(self, code: str, claim: Claim) -> None:
        self.code, self.number, self.directory = code, claim.number, claim.directory
        self.items = self.protocol.items_for(self.number - 1)
        self.completion_code = self.protocol.completion_code or f"C{secrets.token_hex(3).upper()}"
        self.started_at = time.time()
        self._save(position=0)

    def _resume(self, saved: dict) -> None:
        """The same browser with its code: back to the decision it left."""
        self.completion_code = str(saved.get("completion_code") or "")
        self.started_at, self.finished_at = saved.get("started_at"), saved.get("finished_at")
        self.resumed = int(saved.get("resumed") or 0) + 1
        position = int(saved.get("position") or 0)
        self._page.session.set_recorder(StudyRecorder(self.directory))
        if position >= len(self.items):
            self._begin(position)
            return
        if self.items[position].block_kind == baseline.KIND:  # back to the step they left
            lines, _ = read_jsonl(self._directory / STEPS_FILE) if (self._directory / STEPS_FILE).exists() \
                else ([], 0)
            extras = [(r, x if isinstance(x := r.get("extras"), dict) else {}) for r in lines]
            self._begin(position, [r for r, x in extras if x.get("kind") == baseline.KIND and x.get("item") == position])
            return
        rows, _ = read_jsonl(self._directory / DECISIONS_FILE) if (self._directory / DECISIONS_FILE).exists() \
            else ([], 0)
        self._begin(position, [r for r in rows if r.get("item") == position])

    def next(self) -> None:
        item = self.item
        if item is None or not self._page.session.stepper.done:
            raise UserError("finish this episode first: pick an action")
        self._begin(self.position + 1)

    def _begin(self, position: int, resume_rows: list[dict] | None = None) -> None:
        """Go to item `position`, on the worker: the position changes while the page is busy, and
        a second click of Next (queued behind the first) finds it changed and does nothing."""
        page = self._page

        def job() -> None:
            if self.position == position:
                return
            self.position = position
            if self.finished:
                self.finished_at = self.finished_at or time.time()
                self._save()
                page.session.recording = False
                page.show_block(frozenset(), page.session.scene)
                return
            self._save()
            item = self.item
            assert item is not None  # a position past the instructions and not finished
            self._start_item(item, resume_rows)

        page.submit(job, queue=True)

    def _start_item(self, item: StudyItem, resume_rows: list[dict] | None) -> None:
        session = self._page.session
        spec = item.episode
        if spec.scene != session.scene_name and spec.scene != str(getattr(session.scene, "source", "")):
            session.load(scene=spec.scene)
        self._page.show_block(item.show, session.scene)
        self._controls(item)
        if item.block_kind == baseline.KIND:
            self._start_episode_item(item, resume_rows)
            return
        session.ask_vlm_in_manual = True
        if isinstance(session.recorder, StudyRecorder):
            session.recorder.step_extra, session.recorder.outcome = {}, None
        session.mode = "suggest" if item.condition == "suggest" else "manual"
        session.precompute_vlm = item.condition == "blind"
        session.reveal_vlm = item.condition == "suggest" or item.reveal
        session.record_extra = {"participant": self.code, "participant_number": self.number,
                                "block": item.block, "condition": item.condition,
                                "item": item.index, "probe": item.probe, "shown": shown_list(item)}
        goal = resolve_goal(session.scene, spec.goal).goal
        start = Pose2D(spec.start[0], spec.start[1], math.radians(spec.start[2])) if spec.start else None

        def begin() -> None:
            session.start_episode(goal, seed=spec.seed, start=start,
                                  max_steps=item.decisions or self.protocol.decisions_per_episode)

        if resume_rows:
            replay(session, resume_rows, begin)
        else:
            begin()

    def _controls(self, item: StudyItem | None) -> None:
        """Stop here and the teleop moves exist on the page only in an episode block."""
        episode = item if item is not None and item.block_kind == baseline.KIND else None
        self._page.episode_controls(self.stop_here if episode is not None else None,
                                    self.teleop if episode is not None and episode.teleop else None)

    def _start_episode_item(self, item: StudyItem, resume_rows: list[dict] | None) -> None:
        """A human baseline episode: manual mode, the model never asked nor shown."""
        session, spec = self._page.session, item.episode
        session.mode = "manual"
        session.precompute_vlm = False
        session.ask_vlm_in_manual = False  # the human baseline: the model is not consulted
        session.reveal_vlm = False
        fields = {"participant": self.code, "participant_number": self.number, "block": item.block,
                  "kind": baseline.KIND, "item": item.index,
                  "eval_episode_id": spec.episode_id}
        session.record_extra = dict(fields)  # no decision rows are written; kept for symmetry
        if spec.source is not None:  # eval's episode: its goal and start pose exactly
            goal, start = spec.source.goals[0].to_goal(), spec.source.start
        else:
            goal = resolve_goal(session.scene, spec.goal).goal
            start = Pose2D(spec.start[0], spec.start[1], math.radians(spec.start[2])) if spec.start else None

        def begin() -> None:
            session.start_episode(goal, seed=spec.seed, start=start, max_steps=item.max_steps)

        if resume_rows:
            baseline.replay_inputs(session, resume_rows, begin)
        else:
            begin()
        # Only now: the previous episode's last line (written by start_episode) kept its own fields.
        recorder = session.recorder
        if isinstance(recorder, StudyRecorder):
            recorder.step_extra = dict(fields)
            stepper = session.stepper
            recorder.outcome = lambda: baseline.outcome_fields(stepper, fields)
        if resume_rows and session.stepper.done:
            self._finish_replayed(item)

    def _finish_replayed(self, item: StudyItem) -> None:
        """A resumed episode that had ended: its result line was written before (or, killed
        between the last step and that line, is written now); never an "abandoned" copy."""
        session = self._page.session
        path = self._directory / EPISODES_FILE
        lines = read_jsonl(path)[0] if path.exists() else []
        written = any(r.get("kind") == baseline.KIND and r.get("item") == item.index
                      and r.get("outcome") in baseline.FINISHED for r in lines)
        session._logged = written  # the session's own episode line (web/episode_session.py)
        if not written:
            stepper = session.stepper
            session._finish_episode("success" if stepper.success else ("stopped" if stepper.stopped else "budget"))

    def _drive(self, human_input, action):
        """An input of an episode block, recorded on its step line as `human_input`."""
        page = self._page

        def job() -> None:
            recorder = page.session.recorder
            if isinstance(recorder, StudyRecorder):
                recorder.step_extra = {**recorder.step_extra, "human_input": human_input}
            action()

        return page.submit(job)

    def stop_here(self):
        item = self.item
        if item is None or item.block_kind != baseline.KIND:
            raise UserError("there is no Stop here in this block: pick a number")
        return self._drive("stop", self._page.session.stop_here)

    def teleop(self, kind: str):
        item = self.item
        if item is None or item.block_kind != baseline.KIND or not item.teleop:
            raise UserError("teleop moves are not allowed in this block: pick a number")
        if kind not in baseline.TELEOP_MOVES:
            raise UserError("unknown teleop move")
        return self._drive(f"teleop:{kind}", lambda: self._page.session.teleop(kind))

    def choose(self, number: int):
        if self.item is None:
            raise UserError("press Start first" if self.position < 0 else "the study is finished")
        page = self._page
        if self.item.block_kind == baseline.KIND:
            return self._drive(int(number), lambda: page.session.human_choice(int(number)))
        show_model = self.item.condition == "suggest"

        def job() -> None:
            view = decision_view(page.session.pending, show_model)
            page.session.human_choice(number, on_redraw=view is not None and view.on_redraw)

        return page.submit(job)

    def _choose_label(self, label: str):
        number = ChoiceOptions.parse(label)
        if number is None:
            raise UserError("no action is offered right now")
        return self.choose(number)

    def accept(self):
        item = self.item
        if item is None or item.condition != "suggest":
            raise UserError("pick a number: the VLM's choice is not shown in this episode")
        return self._page.submit(self._page.session.accept)

    def _save(self, position: int | None = None) -> None:
        write_participant(self._directory, {
            "code": self.code, "number": self.number, "completion_code": self.completion_code,
            "order": [it.block for it in self.items], "started_at": self.started_at,
            "finished_at": self.finished_at, "started": iso(self.started_at), "finished": iso(self.finished_at),
            "study": self.protocol.title, "position": self.position if position is None else position, "browser": self.browser,
            "resumed": self.resumed,
        })


def shown_list(item: StudyItem) -> list[str]:
    """What the person was shown for each decision of this item (recorded in every row)."""
    shown = ["annotated_image", "goal"]
    if item.condition == "suggest":
        shown.append("vlm_choice")
    return shown + sorted(item.show)


def goal_words(goal) -> str:
    """The goal as the model gets it: its text; an image goal is the image (never its category)."""
    if goal is None:
        return "?"
    return "the image on the left" if goal.kind == "image" else goal.text or goal.label()


def iso(stamp: float | None) -> str | None:
    return datetime.fromtimestamp(stamp, timezone.utc).isoformat(timespec="seconds") if stamp else None
