"""`vlmnav-app replay DIR`: a stored run in the browser, read-only.

An episode picker, a timeline slider over the steps, Play / Pause with a speed, and the left /
right arrow keys for one step. Every panel shows the chosen step as it was stored: the JPEGs
are sent to the browser byte for byte (never decoded and re-encoded), the texts come from the
stored event and record, the 3D view draws the stored poses and candidates in the stored
scene. No model, no simulator, no key: a Gemini run replays offline.

The server has the console's guards (same-origin handshakes, a connection limit, every GUI
value checked against what was offered).
"""

from __future__ import annotations

import contextlib
import functools
import io
import shlex
import threading
import time
from pathlib import Path
from typing import Callable, Literal

import viser

from vlmnav_app.errors import UserError
from vlmnav_app.web.access import install_guards
from vlmnav_app.web.browser_notes import reword_software_webgl_toast
from vlmnav_app.web.gui_guard import ConnectionLimit, GuiGuard, quiet_malformed_frames
from vlmnav_app.web.images import placeholder
from vlmnav_app.web.limits import GuardLimits
from vlmnav_app.web.origin import SameOriginGuard
from vlmnav_app.web.safe_text import EMPTY, code_block, join, markdown
from vlmnav_app.web.scene_view import SceneView
from vlmnav_app.web.serving import port_is_free, serve_until_interrupted
from vlmnav_app.web.view_state import CandidateView
from vlmnav_app.web.viser_internals import set_image_bytes
from vlmnav_app.web.widgets import wrap_lines

from .panels import REPLAY_WRAP_CHARS, ReplayPanels
from .reader import ReplayEpisode, ReplayRun
from .scene_check import SceneCheck, check_scene, seen_pose
from .settings import ReplaySettings
from .texts import step_texts, step_title

TITLE = "VLMnav Replay"


def replay_server(host: str, port: int) -> viser.ViserServer:
    """A viser server titled as the replay, without viser's start-up banner."""
    with contextlib.redirect_stdout(io.StringIO()):
        return viser.ViserServer(host=host, port=port, label=TITLE, verbose=False)


def show_jpeg(handle, path: Path | None, missing: str, width: int) -> None:
    """Send a stored JPEG to the browser as it is. viser's `image` setter would decode and
    re-encode it (slower, and no longer the stored bytes); its two props take the bytes. A
    step without this image (a teleop move has no proposal) shows a placeholder saying so,
    never the previous step's image."""
    try:
        data = path.read_bytes() if path is not None else None
    except OSError:  # removed or unreadable since the run was opened
        data, missing = None, missing.split(" not stored")[0] + " could not be read"
    if data is None:
        handle.image = placeholder(width, width * 9 // 16, missing)
        return
    set_image_bytes(handle, "jpeg", data)  # see the docstring


class ReplayApp:
    def __init__(self, run: ReplayRun, settings: ReplaySettings = ReplaySettings(),
                 server: viser.ViserServer | None = None):
        self.run, self.settings = run, settings
        self.server = server or replay_server(settings.host, settings.port)
        limits = GuardLimits()
        install_guards(self.server, [SameOriginGuard(settings.host, ()), ConnectionLimit(self.server, limits.max_connections)])
        quiet_malformed_frames(self.server)
        self.gui_guard = GuiGuard(self.server, limits=limits).install()
        self.server.gui.configure_theme(control_width="large", show_share_button=False, show_logo=False)
        reword_software_webgl_toast(self.server)  # viser's toast sat over the 3D view on every load
        self.scene_view = SceneView(self.server)
        self.panels = ReplayPanels(self.server, settings, [e.id for e in run.episodes])
        self.lock = threading.RLock()
        self.episode: ReplayEpisode | None = None
        self.position = 0
        self.scene: SceneCheck | None = None
        self._playing = threading.Event()
        self._closed = threading.Event()
        self._player = threading.Thread(target=self._play_loop, name="replay-player", daemon=True)
        self._wire()
        self.panels.run_settings.content = code_block(
            "\n".join(f"{key}: {value}" for key, value in sorted(run.settings.items())) or "(none stored)")
        if run.episodes:
            self.select(run.episodes[0].id)
        else:
            self.panels.notes.content = self._notes_markdown()
        self._player.start()

    # -- wiring ----------------------------------------------------------------------------

    def _wire(self) -> None:
        p, ui = self.panels, self._from_ui
        p.episode.on_update(lambda e: ui(e, lambda: self.select(e.target.value)))
        p.slider.on_update(lambda e: ui(e, lambda: self.show(int(e.target.value) - 1)))
        p.prev.on_click(lambda e: ui(e, lambda: self.step_by(-1)))
        p.next.on_click(lambda e: ui(e, lambda: self.step_by(1)))
        p.play.on_click(lambda e: ui(e, self.toggle_play))
        p.follow.on_update(lambda e: ui(e, self._draw_scene))
        gui = self.server.gui
        commands: tuple[tuple[Literal["arrowleft", "arrowright", "space"], str, Callable[[], None]], ...] = (
            ("arrowleft", "Previous step", lambda: self.step_by(-1)),
            ("arrowright", "Next step", lambda: self.step_by(1)),
            ("space", "Play / Pause", self.toggle_play))
        for key, label, action in commands:
            gui.add_command(label, hotkey=key).on_trigger(functools.partial(ui, call=action))

    def _from_ui(self, event, call) -> None:
        """A widget's call; a UserError becomes a notification for the tab that clicked."""
        try:
            call()
        except UserError as error:
            client = getattr(event, "client", None)
            if client is not None:
                client.add_notification("Not done", str(error), auto_close_seconds=6.0, color="yellow")

    # -- controller API (what the widgets call; tests call it too) -------------------------

    def select(self, episode_id: str) -> None:
        with self.lock:
            episode = self.run.episode(episode_id)
            if episode is self.episode:
                return
            self.pause()
            self.episode = episode
            if self.panels.episode.value != episode.id:
                self.panels.episode.value = episode.id  # type: ignore[misc]  # viser's value setter, hidden from mypy by its props' field; picked from code (or a test): the picker says so
            self.scene = check_scene(episode, self.run)
            if self.scene.scene is not None:
                self.scene_view.show_scene(self.scene.scene)
            self.panels.notes.content = self._notes_markdown()
            slider = self.panels.slider
            slider.max = max(2, len(episode.steps))  # viser needs max > min: a 1-step episode shows 1..2
            slider.disabled = len(episode.steps) < 2
            self.position = -1
            self.show(0)

    def show(self, position: int) -> None:
        """Draw step `position` (0-based; clamped) in every panel."""
        with self.lock:
            episode = self.episode
            if episode is None or not episode.steps:
                return
            position = max(0, min(len(episode.steps) - 1, position))
            if position == self.position:
                return
            self.position = position
            step = episode.steps[position]
            texts = step_texts(step, episode.chooser)
            with self.server.atomic():
                if self.panels.slider.value != position + 1:
                    self.panels.slider.value = position + 1  # type: ignore[misc]  # viser's value setter, hidden from mypy by its props' field
                why = "not stored: a teleop move has no proposal" if \
                    (step.event.get("executed") or {}).get("chooser") == "teleop" else "not stored for this step"
                width = self.settings.image_width
                show_jpeg(self.panels.annotated, step.images.get("annotated"), f"annotated view {why}", width)
                show_jpeg(self.panels.raw, step.images.get("raw"), f"camera image {why}", width)
                show_jpeg(self.panels.map, step.images.get("map"), f"map {why}", width)
                self.panels.show_texts(self._title(episode, position), self._facts(texts, position),
                                       texts.prompt, texts.answer)
                if self.settings.scene_after_panels_s <= 0:
                    self._draw_scene()  # one batch (the benchmark's comparison)
                    return
            # The 3D view in its own batch, a moment later: viser's client holds a batch that
            # touches the scene until its next WebGL frame, the panels alone go on screen at
            # once (the console's "panels first", docs/BENCHMARKS.md).
            timer = threading.Timer(self.settings.scene_after_panels_s, self._draw_scene_later)
            timer.daemon = True
            timer.start()

    def step_by(self, delta: int) -> None:
        self.pause()
        self.show(self.position + delta)

    def toggle_play(self) -> None:
        if self._playing.is_set():
            self.pause()
            return
        with self.lock:
            if self.episode is not None and self.position >= len(self.episode.steps) - 1:
                self.show(0)  # Play at the end starts again
            self._playing.set()
            self.panels.set_playing(True)

    def pause(self) -> None:
        if self._playing.is_set():
            self._playing.clear()
            self.panels.set_playing(False)

    def close(self) -> None:
        self._closed.set()
        self._playing.clear()
        self.server.stop()

    # -- playing ---------------------------------------------------------------------------

    def _play_loop(self) -> None:
        while not self._closed.is_set():
            if not self._playing.wait(0.2):
                continue
            time.sleep(1.0 / max(0.1, float(self.panels.speed.value)))
            with self.lock:
                if not self._playing.is_set() or self.episode is None:
                    continue
                if self.position >= len(self.episode.steps) - 1:
                    self.pause()  # the end: the result stays shown
                    continue
                self.show(self.position + 1)

    # -- drawing ---------------------------------------------------------------------------

    def _draw_scene_later(self) -> None:
        with self.lock:
            if not self._closed.is_set():
                with self.server.atomic():
                    self._draw_scene()

    def _draw_scene(self) -> None:
        episode = self.episode
        if episode is None or not episode.steps or self.scene is None or self.scene.scene is None:
            return
        steps = episode.steps[: self.position + 1]
        step = steps[-1]
        pose = seen_pose(step)
        self.scene_view.show_body(pose)
        self.scene_view.show_trajectory([seen_pose(s)[:2] for s in steps if s.event.get("pose_seen")])
        proposal = step.event.get("proposal") or {}
        candidates = [CandidateView(int(c["number"]), float(c["theta"]), float(c["r"]), str(c.get("label", "")))
                      for c in proposal.get("candidates", []) if isinstance(c, dict)]
        executed = (step.event.get("executed") or {}).get("number")
        chosen = next((c for c in candidates if c.number == executed), None)
        self.scene_view.show_candidates(pose, candidates, chosen)  # the executed one in yellow
        if self.panels.follow.value:
            self.scene_view.follow_agent(pose)

    def _title(self, episode: ReplayEpisode, position: int):
        last = position == len(episode.steps) - 1
        result = markdown("  \n**Result:** {result}", result=episode.outcome_text()) if last else EMPTY
        return join([
            markdown("### Replay · {title}", title=step_title(episode, position)),
            markdown("{kind} run **{name}** · episode **{episode}**  ", kind=self.run.kind,
                     name=self.run.path.name, episode=episode.id),
            export_markdown(episode.id),
            markdown("scene **{scene}** · method **{method}** · backend **{backend}** (stored; no model is asked)",
                     scene=episode.scene or "n/a", method=episode.method or "n/a", backend=episode.backend or "n/a"),
            result,
        ])

    @staticmethod
    def _facts(texts, position: int):
        return markdown("Chosen: **{chosen}**  \nParsed: {parsed}  \nOutcome: {outcome}  \n{usage}",
                        chosen=texts.chosen, parsed=texts.parsed, outcome=texts.outcome, usage=texts.usage)

    def _notes_markdown(self):
        notes = list(self.run.notes)
        if self.scene is not None and self.scene.note:
            notes.append(self.scene.note)
        if not notes:
            return EMPTY
        return join([markdown("⚠ {note}", note=note) for note in notes], "  \n")


def export_markdown(episode_id: str):
    """The command that exports this episode, its id quoted for a shell where it must be (a
    console recording's "20261222T015738_08a1 #10" holds a space and a #)."""
    command = f"vlmnav-app export RUN --episode {shlex.quote(episode_id)} --out episode.mp4"
    return join([markdown("Export this episode:"), code_block(wrap_lines(command, REPLAY_WRAP_CHARS))])


def serve_replay(run: ReplayRun, settings: ReplaySettings) -> int:
    if settings.port != 0 and not port_is_free(settings.host, settings.port):
        raise UserError(f"port {settings.port} on {settings.host} is already in use: pass --port N (0: any free port)")
    app = ReplayApp(run, settings)
    print(f"VLMnav replay: http://{settings.host}:{app.server.get_port()}")
    print(f"  {run.kind} run {run.path} · {len(run.episodes)} episode(s)")
    for note in run.notes:
        print(f"  note: {note}")
    return serve_until_interrupted(app.close)
