"""The console application: a viser server, one `EpisodeSession`, the 3D view and the panels.

Public controller API (what the buttons and hotkeys call, and what tests drive directly): every
method returns the `Future` of the job it started, or None when another job was running (the
click is refused and the clicking tab is told). Jobs run one at a time on the worker thread;
callbacks never block on the VLM or the simulator.
"""

from __future__ import annotations

import logging
import threading
import time
from concurrent.futures import Future
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Callable, Literal

import viser

from vlmnav_app.core.recorder import Recorder
from vlmnav_app.errors import UserError
from vlmnav_app.lab.ui.tabs import LabTabs
from vlmnav_app.plugins import BACKENDS, METHODS
from vlmnav_app.scenes.catalog import list_scenes
from vlmnav_app.scenes.goals import (example_descriptions, goal_for_object, goal_instances, image_goal_for_object,
                                     resolve_goal)
from vlmnav_app.scenes.schema import OBJECTNAV_CATEGORIES
from vlmnav_app.types import Goal
from vlmnav_app.web.episode_session import EpisodeSession
from vlmnav_app.web.limits import UploadLimits
from vlmnav_app.web.safe_text import EMPTY
from vlmnav_app.web.scene_view import SceneView
from vlmnav_app.web.server_pieces import install_server_pieces, quiet_server
from vlmnav_app.web.serve_settings import MODES, ConsoleSettings, Mode
from vlmnav_app.web.uploads import check_declared_size, decode_goal_image
from vlmnav_app.web.view_state import Status
from vlmnav_app.web.ui_calls import NoteColor, UiCalls
from vlmnav_app.web.widgets import ChoiceOptions
from vlmnav_app.web.worker import Worker

from . import goals
from .goal_feedback import goal_feedback_markdown
from .panels import MODE_LABELS, Panels, backend_markdown, record_dir_markdown
from .record_share import RecordShare

log = logging.getLogger(__name__)

# The keys the console binds, of those viser's add_command takes.
HotkeyKey = Literal["0", "1", "2", "3", "4", "5", "6", "7", "8", "9", "N", "P", "enter", "Y", "J", "L", "I", "U", "K"]
DIGIT_KEYS: tuple[HotkeyKey, ...] = ("0", "1", "2", "3", "4", "5", "6", "7", "8", "9")  # action numbers
HOTKEYS: tuple[tuple[HotkeyKey, str, str], ...] = (
    # key, label, controller action
    ("N", "Step (one action)", "step"),
    ("P", "Run / Pause", "toggle_run"),
    ("enter", "Accept the VLM's choice", "accept"),
    # Enter is ignored while a button or tab has the focus (the browser activates it): Y works always.
    ("Y", "Accept the VLM's choice (yes)", "accept"),
    ("J", "Teleop: turn left", "teleop_left"),
    ("L", "Teleop: turn right", "teleop_right"),
    ("I", "Teleop: forward", "teleop_forward"),
    ("U", "Turn around", "turn_around"),
    ("K", "Stop here (declare arrival)", "stop_here"),
)


class ConsoleApp:
    """`ConsoleApp(settings)`: the shared console (every tab drives one episode). With `scope`
    (a `client_scope.ClientScope`) and `session`, the same panels, 3D view and controller for
    one client only, over that client's own session (per-client sessions, sessions.py); the
    server-level pieces (guards, theme) are then the host's, installed once."""

    # The teaching lab's tabs: built last in __init__ (None until then, and without the lab).
    lab: LabTabs | None = None

    def __init__(self, settings: ConsoleSettings, server: viser.ViserServer | None = None, *,
                 session: EpisodeSession | None = None, scope=None, quiz_seat=None, with_lab: bool = True):
        self.settings = settings
        self.quiz_seat = quiz_seat  # the lab's quiz: whose answers (None: the shared console's one)
        self.upload_limits = UploadLimits()
        if session is None:
            # Everything that can fail on bad settings (scene, backend key, record directory)
            # before a server starts listening.
            recorder = Recorder(settings.record_dir) if settings.record_dir else None
            session = EpisodeSession(settings, recorder)
            session.load()
        self.session = session
        self.owns_server = scope is None
        self.on_activity: Callable[[], None] | None = None  # per-client sessions: the idle clock
        self.after_publish: Callable[[], None] | None = None
        if scope is None:
            self.server = server or quiet_server(settings.host, settings.port)
            self.gui_guard = install_server_pieces(self.server, settings, self.upload_limits)
        else:
            self.server = scope
        self.worker = Worker(on_busy=self._on_busy)
        self.calls = UiCalls(self.worker, self.notify_all, log, "console")  # clicks and jobs (web/ui_calls.py)
        self._teleop_lock = threading.Lock()
        self._teleop_waiting = 0  # teleop presses queued and not started (app.teleop)
        self._running = threading.Event()
        self._run_thread: threading.Thread | None = None
        self.follow = False
        self.reveal_goal = False
        self._mode_requested: Mode = settings.mode
        self.job_times_ms: list[tuple[float, float]] = []
        # The last 100 jobs' moments (time.time(): the browser's clock is the same one), for the
        # parts of console-perf's click-to-images: job start, action done, panels drawn, sent.
        self.job_marks: list[dict[str, float]] = []
        self._marks: dict[str, float] | None = None
        self.scene_view = SceneView(self.server)
        self.scene_view.cast_rays = lambda starts, ends: self.session.loaded_stepper.env.world.cast_rays(starts, ends)
        self.scene_view.show_scene(self.session.loaded_scene)
        self._examples = {e.name: e for e in goals.example_goals()}
        self.panels = Panels(
            self.server, settings, scenes=_scene_names(self.session.scene_name), methods=METHODS.names(),
            backends=_backend_choices(self.session.backend_name), backend_label=self.session.backend_label,
            example_goals=tuple(self._examples),
        )
        self.session.on_status = self._show_transient_status
        self.panels.scene.value = self.session.scene_name  # type: ignore[misc]  # viser's value setter, hidden from mypy by its props' field
        self.panels.backend.value = self.session.backend_name  # type: ignore[misc]  # viser's value setter, hidden from mypy by its props' field
        self._wire()
        self.record_share = RecordShare(self)  # the Record tab's Download / Open in replay
        self._refresh_goal()  # the goal box, the category and description choices
        self._register_hotkeys()
        # The teaching lab's tabs (lab/ui/tabs.py); never in a study: Ask all, Explain and
        # Reveal outcomes would show a participant the VLM's answer and the ground truth.
        self.lab = LabTabs(self) if with_lab else None
        self.publish()

    # -- set-up ----------------------------------------------------------------------------

    def _wire(self) -> None:
        p = self.panels
        p.step.on_click(lambda e: self._from_ui(e, self.step))
        p.run.on_click(lambda e: self._from_ui(e, self.toggle_run))
        p.rate.on_update(lambda e: None)  # read when the run loop sleeps
        p.choices.on_click(lambda e: self._from_ui(e, lambda: self._choose_label(e.target.value)))
        p.accept.on_click(lambda e: self._from_ui(e, self.accept))
        p.mode.on_update(lambda e: self._from_ui(e, lambda: self._mode_from_ui(e.target.value)))
        p.ask_vlm_in_manual.on_update(lambda e: setattr(self.session, "ask_vlm_in_manual", e.target.value))
        p.teleop_left.on_click(lambda e: self._from_ui(e, lambda: self.teleop("left")))
        p.teleop_right.on_click(lambda e: self._from_ui(e, lambda: self.teleop("right")))
        p.teleop_forward.on_click(lambda e: self._from_ui(e, lambda: self.teleop("forward")))
        p.turn_around.on_click(lambda e: self._from_ui(e, self.turn_around))
        p.stop_here.on_click(lambda e: self._from_ui(e, self.stop_here))
        p.set_goal.on_click(lambda e: self._from_ui(e, lambda: self.set_goal_text(p.goal_text.value)))
        p.goal_categories.on_click(lambda e: self._from_ui(e, lambda: self.use_goal_category(e.target.value)))
        p.goal_descriptions.on_click(lambda e: self._from_ui(e, lambda: self.use_goal_description(e.target.value)))
        p.goal_picker.use.on_click(lambda e: self._from_ui(e, lambda: self.pick_goal_object(p.goal_picker.objects.value)))
        p.upload.on_upload(lambda e: self._from_ui(e, lambda: self.upload_goal(e.target.value.content)))
        p.use_example.on_click(lambda e: self._from_ui(e, lambda: self.use_example_goal(p.example_goal.value)))
        p.reveal_goal.on_update(lambda e: self.set_reveal_goal(e.target.value))
        p.follow.on_update(lambda e: self.set_follow(e.target.value))
        p.new_episode.on_click(lambda e: self._from_ui(e, lambda: self.new_episode(
            scene=p.scene.value, method=p.method.value, backend=p.backend.value, model=p.model.value.strip())))
        p.reset.on_click(lambda e: self._from_ui(e, self.reset))
        p.recording.on_update(lambda e: self._from_ui(e, lambda: self.set_recording(e.target.value)))
        p.record_dir.on_update(lambda e: setattr(p.record_dir_full, "content", record_dir_markdown(e.target.value)))

    def _register_hotkeys(self) -> None:
        gui = self.server.gui
        for number, digit in enumerate(DIGIT_KEYS):
            command = gui.add_command(f"Choose action {number}", hotkey=digit)
            command.on_trigger(partial(self._from_ui, call=partial(self.choose, number)))
        for key, label, action in HOTKEYS:
            command = gui.add_command(label, hotkey=key)
            command.on_trigger(partial(self._hotkey, action=action))

    def _hotkey(self, event, action: str) -> None:
        """A hotkey of HOTKEYS: its controller action, looked up when the key is pressed."""
        self._from_ui(event, getattr(self, action))

    # -- controller API --------------------------------------------------------------------

    def step(self) -> Future | None:
        """Step: in auto mode the VLM acts; in suggest mode the VLM proposes (nothing moves);
        in manual mode this does nothing but remind the user to pick a number."""
        mode = self.session.mode
        if mode == "auto":
            return self._submit(self.session.auto_step)
        if mode == "suggest":
            return self._submit(self.session.prepare_suggestion)
        raise UserError("manual mode: pick an action number (buttons or keys 0-9)")

    def choose(self, number: int) -> Future | None:
        return self._submit(lambda: self.session.human_choice(number))

    def accept(self) -> Future | None:
        return self._submit(self.session.accept)

    def teleop(self, kind: str) -> Future | None:
        """Teleop keys wait their turn (up to `teleop_settings.queue_max` behind the running
        job) instead of being refused as busy: two quick presses of J are two turns. Beyond that
        a press is refused (the caller says Busy), so holding a key down cannot pile up moves."""
        with self._teleop_lock:
            if self._teleop_waiting >= self.session.teleop_settings.queue_max:
                self.calls.mark_refused()
                return None
            self._teleop_waiting += 1

        def move() -> None:
            with self._teleop_lock:
                self._teleop_waiting -= 1
            self.session.teleop(kind)

        return self._submit(move, queue=True)

    def teleop_left(self) -> Future | None:
        return self.teleop("left")

    def teleop_right(self) -> Future | None:
        return self.teleop("right")

    def teleop_forward(self) -> Future | None:
        return self.teleop("forward")

    def turn_around(self) -> Future | None:
        """Action 0 when the method offers it (a recorded choice), else a free 180 deg turn."""
        pending = self.session.pending
        if pending is not None and any(c.number == 0 for c in pending.candidates):
            return self.choose(0)
        return self.teleop("turn_around")

    def stop_here(self) -> Future | None:
        return self._submit(self.session.stop_here)

    def set_mode(self, mode: Mode) -> Future | None:
        if mode not in MODES:
            raise UserError(f"unknown mode {mode!r}; choose one of: {', '.join(MODES)}")
        if mode != "auto":
            self.pause()
        # Setting the dropdown from here fires its callback: remember the request first so that
        # the callback sees nothing new to do.
        self._mode_requested = mode

        def job() -> None:
            self.session.set_mode(mode)
            if mode == "suggest" and not self.session.counters.done:
                self.session.prepare_suggestion()

        self.panels.mode.value = MODE_LABELS[mode]  # type: ignore[misc]  # viser's value setter, hidden from mypy by its props' field
        return self._submit(job, queue=True)

    def set_goal_text(self, text: str) -> Future | None:
        """The shared resolver decides; a goal it cannot locate is said so before any step, and
        the scene's objects are offered to pick from."""
        scene = self.session.loaded_scene
        resolution = resolve_goal(scene, text)
        feedback = goal_feedback_markdown(scene, text, resolution)
        if resolution.located:
            self.panels.goal_picker.hide()
        else:
            self.panels.goal_picker.offer(scene, resolution.problem)
            self.notify_all("Goal not located in this scene",
                            f"{resolution.problem}. Pick an object in the Goal tab, or step anyway.", color="yellow")
        def job() -> None:
            self._set_goal(resolution.goal)
            self.panels.goal_feedback.content = feedback  # said where the text was typed

        return self._submit(job)

    def use_goal_category(self, label: str) -> Future | None:
        """One of the scene's goal categories, clicked: typed into the box and set."""
        if label not in goal_category_labels(self.session.loaded_scene):
            raise UserError("pick one of this scene's goal categories")
        self.panels.goal_text.value = label  # type: ignore[misc]  # viser's value setter, hidden from mypy by its props' field
        return self.set_goal_text(label)

    def use_goal_description(self, text: str) -> Future | None:
        """One of the scene's example descriptions, clicked: typed into the box and set."""
        if text not in example_descriptions(self.session.loaded_scene):
            raise UserError("pick one of this scene's example descriptions")
        self.panels.goal_text.value = text  # type: ignore[misc]  # viser's value setter, hidden from mypy by its props' field
        return self.set_goal_text(text)

    def _offer_goal_categories(self) -> None:
        scene = self.session.loaded_scene
        self.panels.goal_categories.options = goal_category_labels(scene) or ("-",)
        self.panels.goal_descriptions.options = example_descriptions(scene) or ("-",)

    def pick_goal_object(self, label: str) -> Future | None:
        """The picked object becomes the goal: the object's own description for a typed goal;
        for an unlocated image goal, the same image aimed at that object."""
        obj = self.panels.goal_picker.picked(self.session.loaded_scene, label)
        self.panels.goal_picker.hide()
        goal = self.session.goal
        if goal is not None and goal.kind == "image" and goal.image is not None and not self.session.loaded_stepper.located:
            return self._submit(lambda: self._set_goal(image_goal_for_object(goal.image, obj)))
        return self._submit(lambda: self._set_goal(goal_for_object(obj)))

    def upload_goal(self, content: bytes) -> Future | None:
        """Decoded on the worker, like every job: one upload at a time, so concurrent uploads
        cannot each take a decoded image's memory (viser runs callbacks on 32 threads). A bad
        file raises UploadError there: the job fails, the user is told, nothing changes. An
        upload waits behind a running job instead of being refused as busy: a file someone
        chose is not a click to repeat (and the browser will not send it again by itself)."""
        check_declared_size(len(content), self.upload_limits)

        def job() -> None:
            image = decode_goal_image(content, self.upload_limits)
            self._set_goal(Goal(kind="image", image=image))
            self.panels.goal_picker.offer_for_image(self.session.loaded_scene)  # said before any step

        return self._submit(job, queue=True)

    def use_example_goal(self, name: str) -> Future | None:
        example = self._examples.get(name)
        if example is None:
            raise UserError(f"no example goal image named {name!r}")

        def job() -> None:
            if example.scene != self.session.scene_name:
                self.session.load(scene=example.scene)
                self.scene_view.show_scene(self.session.loaded_scene)
                self.panels.scene.value = self.session.scene_name  # type: ignore[misc]  # viser's value setter, hidden from mypy by its props' field
            self._set_goal(example.load())

        return self._submit(job)

    def _set_goal(self, goal) -> None:
        self.session.set_goal(goal)
        self.panels.goal_image.visible = goal.image is not None
        self.panels.goal_feedback.content = EMPTY  # a typed text's feedback is not another goal's
        if goal.image is not None:
            self.panels.goal_image.image = goal.image
            self.panels.goal_text.value = ""  # type: ignore[misc]  # viser's value setter, hidden from mypy by its props' field; the box must not show a text that is no longer the goal
        self._refresh_goal()
        unlocated = not goal_instances(self.session.loaded_scene, goal)
        # A typed goal that locates nothing is told by the goal picker (set_goal_text).
        if unlocated and goal.kind == "image" and self.session.backend is not None and getattr(self.session.backend, "privileged", False):
            self.notify_all("Goal not located in this scene",
                            "Pick the object the image shows in the Goal tab; until then the oracle "
                            "does not know where the goal is (its suggestions only explore), and "
                            "distance and success are unknown.")

    def new_episode(self, scene: str | None = None, method: str | None = None,
                    backend: str | None = None, model: str | None = None) -> Future | None:
        """A new random start; with a scene, method, backend or model that differs from the
        current one, those are loaded first (a failure changes nothing)."""
        self.pause()
        # Only what the Episode tab offers: a client could send any string, a path included.
        for value, dropdown, what in ((scene, self.panels.scene, "scene"), (method, self.panels.method, "method"),
                                      (backend, self.panels.backend, "backend")):
            if value and value not in dropdown.options:
                raise UserError(f"no {what} named {value[:80]!r} is offered")

        def job() -> None:
            session = self.session
            changed = (scene and scene != session.scene_name) or (method and method != session.method) \
                or (backend and backend != session.backend_name) or (model is not None and model != session.model_id)
            if changed:
                old_scene = session.scene_name
                session.load(scene=scene, method=method, backend=backend, model=model)
                if self.session.scene_name != old_scene:
                    self.scene_view.show_scene(self.session.loaded_scene)
                self.panels.backend_note.content = backend_markdown(self.session.backend_label)
            else:
                self.session.new_episode()
            self._refresh_goal()

        return self._submit(job)

    def reset(self) -> Future | None:
        self.pause()
        return self._submit(self.session.reset)

    def set_recording(self, on: bool) -> Future | None:
        """Recording on/off. The directory comes from the Record tab's text box; a browser may
        only choose a directory inside the server's working directory, the per-user recordings
        folder or the one given with --record: the page has no login, so it must not pick
        arbitrary places to write."""
        try:
            directory = self._record_directory() if on else None
        except UserError:
            self.panels.recording.value = self.session.recording  # type: ignore[misc]  # viser's value setter, hidden from mypy by its props' field; the box shows what is true
            raise

        def job() -> None:
            if not on:
                self.session.recording = False  # keep the recorder: toggling back on continues its files
                return
            assert directory is not None  # chosen above when switching on
            recorder = self.session.recorder
            if recorder is None or recorder.directory != directory:
                recorder = Recorder(directory)
                self.session.set_recorder(recorder)
            self.session.recording = True
            self.notify_all("Recording", f"Decisions go to {recorder.directory}")

        return self._submit(job, announce=False, queue=True)

    def _record_directory(self) -> Path:
        text = (self.panels.record_dir.value or "").strip() or str(self.settings.recordings_home)
        directory = Path(text).expanduser()
        base = Path.cwd().resolve()
        directory = (directory if directory.is_absolute() else base / directory).resolve()
        allowed = [base, self.settings.recordings_home.expanduser().resolve()] + \
            ([self.settings.record_dir.resolve()] if self.settings.record_dir else [])
        if not any(directory == root or root in directory.parents for root in allowed):
            raise UserError(f"the record directory must be inside {base} or "
                            f"{self.settings.recordings_home} (start the console with --record DIR "
                            "for another place)")
        return directory

    def set_follow(self, on: bool) -> None:
        self.follow = on
        if on:
            self.scene_view.follow_agent(self.session.view().pose)

    def set_reveal_goal(self, on: bool) -> None:
        self.reveal_goal = on
        self._refresh_goal()

    def _refresh_goal(self) -> None:
        session = self.session
        self._offer_goal_categories()  # the scene may have changed
        scene = session.loaded_scene
        if session.goal is not None and session.goal.kind != "image":
            self.panels.goal_text.value = session.goal.text  # type: ignore[misc]  # viser's value setter, hidden from mypy by its props' field; the box shows the goal in force
        if goal_instances(scene, session.goal):
            self.panels.goal_picker.hide()  # only an unlocated goal keeps it (a new scene's goal is located)
        boxes = goals.goal_boxes(scene, session.goal) if self.reveal_goal else []
        self.scene_view.show_goal(boxes, session.goal.label() if session.goal else "")
        if self.reveal_goal and not boxes:
            self.notify_all("Goal not located", "No object of this scene is known to match the goal.")

    # -- running ---------------------------------------------------------------------------

    def toggle_run(self) -> None:
        if self._running.is_set():
            self.pause()
        else:
            self.run()

    def run(self) -> None:
        if self.session.mode != "auto":
            raise UserError("Run works in Auto mode; in Suggest and Manual mode you choose each action")
        if self._running.is_set():
            return
        self._running.set()
        self.panels.set_running(True)
        self.panels.set_busy(True)  # only Pause (and the mode) stay active while running
        self._run_thread = threading.Thread(target=self._run_loop, name="console-run", daemon=True)
        self._run_thread.start()

    def pause(self) -> None:
        was_running = self._running.is_set()
        self._running.clear()
        self.panels.set_running(False)
        if was_running and not self.worker.busy:
            self.panels.set_busy(False)

    @property
    def running(self) -> bool:
        return self._running.is_set()

    def _run_loop(self) -> None:
        while self._running.is_set():
            started = time.monotonic()
            future = self._submit(self.session.auto_step, announce=False)
            if future is None:
                time.sleep(0.05)
                continue
            ok = future.result()
            if not ok or self.session.counters.done:
                break
            period = 1.0 / max(0.05, float(self.panels.rate.value))
            while self._running.is_set() and time.monotonic() - started < period:
                time.sleep(0.02)  # short naps: Pause takes effect at once
        self._running.clear()
        self.panels.set_running(False)
        self.panels.set_busy(False)  # the last step has finished: buttons back on
        # Redraw from the session once more: a step that published while Run was still on
        # must not leave "Running" as the headline.
        self._submit(lambda: None, announce=False, queue=True)

    # -- jobs ------------------------------------------------------------------------------

    def _submit(self, action: Callable[[], object], *, announce: bool = True, queue: bool = False) -> Future | None:
        """Run `action` then publish, on the worker. Returns a future resolving to True when
        the action succeeded, False when it raised (the user was told); None when busy."""

        def job() -> bool:
            started, cpu_started = time.perf_counter(), time.thread_time()
            self._marks = {"job_start": time.time()}
            ok = self.calls.attempt(action)
            self._marks["action_end"] = time.time()
            self.publish()
            # The last 100 jobs' wall and worker-thread CPU times, for `vlmnav-app console-perf`.
            self.job_times_ms.append((1000 * (time.perf_counter() - started), 1000 * (time.thread_time() - cpu_started)))
            del self.job_times_ms[:-100]
            self.job_marks.append(self._marks)
            del self.job_marks[:-100]
            self._marks = None
            return ok

        # None when busy: the caller says so (_from_ui tells the clicking tab only; telling every
        # tab made five clicking tabs bury each other's controls under "Busy" notices).
        return self.calls.submit(job, announce=announce, queue=queue)

    def _from_ui(self, event, call: Callable[[], object]) -> None:
        """Run a controller call from a widget or hotkey; UserErrors go to the clicking tab."""
        self.calls.from_ui(event, call, self.on_activity)

    def _tell(self, client, title: str, body: str, color: NoteColor) -> None:
        self.calls.tell(client, title, body, color)

    def _mode_from_ui(self, label: str) -> Future | None:
        mode = _mode_from_label(label)
        return None if mode == self._mode_requested else self.set_mode(mode)

    def _choose_label(self, label: str) -> Future | None:
        number = ChoiceOptions.parse(label)
        if number is None:
            raise UserError("no action is offered right now")
        return self.choose(number)

    def notify_all(self, title: str, body: str, color: NoteColor | None = None) -> None:
        for client in self.server.get_clients().values():
            client.add_notification(title, body, auto_close_seconds=6.0, color=color)

    # -- drawing ---------------------------------------------------------------------------

    def publish(self) -> None:
        """Every panel, then the 3D view, from one snapshot of the session's state.

        Two batches: viser's client applies a GUI-only batch at once but holds a batch that
        touches the 3D scene for its next frame, and a browser without a GPU spends 70-150 ms
        drawing that frame. So the panels (what the VLM sees, the map, the status) go first,
        and the 3D view follows `scene_after_panels_s` later, after the browser has painted
        them (docs/BENCHMARKS.md, "Console"). The Pipeline tab's images are made and sent in
        that pause too, not before the panels (13 ms a step at 512x288) nor right after them:
        making them then held the GIL while viser's event loop was sending the panels, and
        the browser took both batches at once (10-20 ms later on screen)."""
        view = replace(self.session.view(), running=self.running)
        marks = self._marks if self._marks is not None else {}
        marks["view"] = time.time()
        with self.server.atomic():
            self.panels.draw(view, pipeline=False)
        marks["panels_drawn"] = time.time()
        self.server.flush()
        marks["panels_sent"] = time.time()
        self._let_the_browser_paint()
        with self.server.atomic():  # the Pipeline tab's images after the sidebar's (LazyImages)
            self.panels.draw_pipeline(view)
        self.server.flush()
        with self.server.atomic():
            self.scene_view.show_agent(view.pose, view.cam_to_world, view.vfov, view.aspect, view.raw_image)
            self.scene_view.show_trajectory(view.trajectory)
            self.scene_view.show_candidates(view.pose, view.candidates, view.vlm_action)
            if self.follow:
                self.scene_view.follow_agent(view.pose)
        if self.lab is not None:
            self.lab.after_publish()
        if self.after_publish is not None:
            self.after_publish()  # a study's own widgets follow the session

    def _let_the_browser_paint(self) -> None:
        """The pause between the panels and the rest of a step's drawing (`publish`)."""
        if self.settings.scene_after_panels_s > 0:
            time.sleep(self.settings.scene_after_panels_s)

    def _show_transient_status(self, status: Status, message: str) -> None:
        """Called by the session mid-job (thinking, moving): update the headline only."""
        if status in ("thinking", "moving"):
            self.panels.show_transient(status, message)

    def _on_busy(self, busy: bool) -> None:
        if not self._running.is_set():
            self.panels.set_busy(busy)

    def close(self) -> None:
        self.pause()
        if self.lab is not None:
            self.lab.close()
        self.record_share.close()
        self.worker.shutdown()
        self.session.close()
        if self.owns_server:
            self.server.stop()


def goal_category_labels(scene) -> tuple[str, ...]:
    """The ObjectNav categories this scene has, as a person would type them."""
    present = {o.category for o in scene.objects}
    return tuple(c.replace("_", " ") for c in OBJECTNAV_CATEGORIES if c in present)


def _mode_from_label(label: str) -> Mode:
    for mode, text in MODE_LABELS.items():
        if text == label:
            return mode
    raise UserError(f"unknown mode {label!r}")


def _scene_names(current: str) -> list[str]:
    names = list(list_scenes())
    return names if current in names else [current, *names]


def _backend_choices(current: str) -> list[str]:
    return [current] + [name for name in BACKENDS.names() if name != current]
