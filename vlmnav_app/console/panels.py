"""The console's 2D interface: a left panel with what the agent sees (annotated image, explored
map) and the pipeline for teaching, and the right control panel (status, stepping, override,
goal, episode, recording). This file only builds widgets and draws a `ViewState`; what the
widgets do is wired in `app.py`.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Sequence

import viser

from vlmnav_app.web import safe_text
from vlmnav_app.web.images import fit_width, mosaic, placeholder
from vlmnav_app.web.safe_text import Markdown, add_markdown, code_block, markdown
from vlmnav_app.web.serve_settings import MODES, ConsoleSettings, Mode
from vlmnav_app.web.view_state import UNLOCATED_ORACLE_NOTE, Status, ViewState
from vlmnav_app.web.widgets import ChoiceOptions, add_exchange_folders, success_region_markdown, wrap_lines

from .goal_picker import GoalPicker

MODE_LABELS: dict[Mode, str] = {"auto": "Auto (VLM acts)", "suggest": "Suggest (VLM proposes, you decide)",
                                "manual": "Manual (you pick)"}
# The pipeline's stages, in order, as captioned tiles of one mosaic image.
PIPELINE_STAGES = (
    ("depth", "1 depth (near = red)"),
    ("navigability", "2 floor mask (blue)"),
    ("initial_rays", "3 initial rays A_initial"),
    ("final_proposals", "4 final proposals (choice green)"),
    ("confirmation", "5 after a first yes: confirmation moves"),  # the choice green, as in 4
)
PIPELINE_TILE_WIDTH = 320
RECORD_LABEL = "Record (every step and decision)"
OPEN_REPLAY_HINT = ("Starts a read-only replay of the recording as it is now and puts its link below; "
                    "the link opens it in a new tab")
RECORD_DIR_WRAP_CHARS = 44  # the right panel's width in code characters


class Panels:
    """Every widget of the console, shared by all tabs (server.gui)."""

    def __init__(self, server: viser.ViserServer, settings: ConsoleSettings, *, scenes: Sequence[str],
                 methods: Sequence[str], backends: Sequence[str], backend_label: str,
                 example_goals: Sequence[str]):
        self.server = server
        self.settings = settings
        self._last_view: ViewState | None = None
        self._busy = False
        gui = server.gui
        width = settings.sidebar_image_width
        blank = placeholder(width, width * 9 // 16, "waiting for the first step")

        # Icons are few on purpose: viser 1.1.1 re-reads its icon archive for each one (~0.1 s).
        # Left panel: what the agent sees, and the pipeline.
        self.view_panel = gui.add_panel()
        self.view_panel.dock_left()
        self.view_panel.set_width(width + 40)
        with self.view_panel.add_tab("Agent view"):
            self.annotated = gui.add_image(blank, label="What the VLM sees (annotated)", format="jpeg",
                                           jpeg_quality=settings.jpeg_quality)
            self.map = gui.add_image(placeholder(width, width, "explored map"),
                                     label="Explored map (top-down)", format="jpeg",
                                     jpeg_quality=settings.jpeg_quality)
        with self.view_panel.add_tab("Pipeline"):
            self.pipeline = gui.add_image(blank, label="Pipeline stages (last step)", format="jpeg",
                                          jpeg_quality=settings.jpeg_quality)
            self.grid = gui.add_image(blank, label="Top-down free space (footprint navigability)",
                                      format="jpeg", jpeg_quality=settings.jpeg_quality, visible=False)
            self.pipeline_facts = add_markdown(gui)
            self.prompt, self.answer = add_exchange_folders(gui)

        # Right panel: status and controls.
        gui.main_panel.dock_right()
        gui.main_panel.set_width(380)
        self.status = add_markdown(gui, markdown("**Starting...**"))
        self.backend_note = add_markdown(gui, backend_markdown(backend_label))
        tabs = self.tabs = gui.add_tab_group()  # a study hides them (studies/participant.py)
        with tabs.add_tab("Control"):
            self.mode = gui.add_dropdown("Mode", tuple(MODE_LABELS[m] for m in MODES),
                                         initial_value=MODE_LABELS[settings.mode])
            self.step = gui.add_button("Step", icon=viser.Icon.PLAYER_TRACK_NEXT, hint="One action (hotkey N)")
            self.run = gui.add_button("Run", icon=viser.Icon.PLAYER_PLAY, color="green",
                                      hint="Step continuously (hotkey P); press again to pause")
            self.rate = gui.add_slider("Run rate (steps/s)", min=0.2, max=5.0, step=0.1,
                                       initial_value=settings.run_rate_hz)
            self.suggestion = add_markdown(gui)
            self.choices = gui.add_button_group("Choose action (0-9)", ("-",))
            self.accept = gui.add_button("Accept VLM's choice (Enter / Y)", icon=viser.Icon.CHECK, disabled=True)
            self.ask_vlm_in_manual = gui.add_checkbox("Manual: still ask the VLM (for comparison)", True)
            with gui.add_folder("Teleop (not a VLM action)", expand_by_default=False):
                self.teleop_left = gui.add_button("Turn left (J)")
                self.teleop_right = gui.add_button("Turn right (L)")
                self.teleop_forward = gui.add_button("Forward (I)")
                self.turn_around = gui.add_button("Turn around (U)")
                self.stop_here = gui.add_button("Stop here: declare arrival (K)", color="red")
        with tabs.add_tab("Goal"):
            self.goal_text = gui.add_text("Goal", "", hint="A category (sofa, toilet, tv, plant, chair, bed) "
                                          "or a description of one object; then press Set goal")
            self.set_goal = gui.add_button("Set goal")
            self.goal_feedback = add_markdown(gui)  # what the typed text resolved to
            # The scene's goal categories as one click each (not only in the box's tooltip).
            self.goal_categories = gui.add_button_group("Goals in this scene (click one)", ("-",))
            self.goal_descriptions = gui.add_button_group("Or describe one object (click an example)", ("-",))
            self.goal_picker = GoalPicker(gui)  # shown when a typed goal locates nothing
            self.upload = gui.add_upload_button("Upload goal image (PNG/JPEG, <= 10 MB)",
                                                icon=viser.Icon.UPLOAD, mime_type="image/png,image/jpeg")
            self.example_goal = gui.add_dropdown("Example goal image", tuple(example_goals) or ("(none)",))
            self.use_example = gui.add_button("Use example image", disabled=not example_goals)
            self.goal_image = gui.add_image(placeholder(240, 180, "no goal image"), label="Goal image",
                                            format="jpeg", visible=False)
            self.reveal_goal = gui.add_checkbox("Reveal goal in 3D view", False)
        with tabs.add_tab("Episode"):
            self.scene = gui.add_dropdown("Scene", tuple(scenes), initial_value=scenes[0])
            self.method = gui.add_dropdown("Method", tuple(methods), initial_value=settings.episode.method)
            self.backend = gui.add_dropdown("Backend", tuple(backends))
            self.model = gui.add_text("Model id", settings.episode.model or "",
                                      hint="Empty: the backend's default (gemini-flash-latest for Gemini)")
            self.new_episode = gui.add_button("New episode",
                                              hint="Load the chosen scene/method/backend/model, new random start")
            self.reset = gui.add_button("Reset", hint="Same start, same goal")
            self.follow = gui.add_checkbox("Follow agent (3D camera)", False)
        with tabs.add_tab("Record"):
            self.recording = gui.add_checkbox(RECORD_LABEL, settings.record_dir is not None,
                                              hint="Every step (for replay) and every human-vs-VLM decision")
            self.record_dir = gui.add_text("Record directory", str(settings.record_dir or settings.recordings_home))
            # The box cuts a long path off: the whole of it, wrapped, below.
            self.record_dir_full = add_markdown(gui, record_dir_markdown(self.record_dir.value))
            self.agreement = add_markdown(gui, markdown("No decisions recorded yet."))
            self.download_recording = gui.add_button("Download recording", hint="The record directory as one zip")
            self.open_replay = gui.add_button("Open in replay", hint=OPEN_REPLAY_HINT)
            self.replay_link = add_markdown(gui, visible=False)
        self.busy_buttons = (self.step, self.new_episode, self.reset, self.set_goal, self.use_example,
                             self.teleop_left, self.teleop_right, self.teleop_forward, self.turn_around,
                             self.stop_here)
        # What moves the agent: greyed out once the episode has ended (they would only refuse).
        self.end_buttons = (self.teleop_left, self.teleop_right, self.teleop_forward, self.turn_around,
                            self.stop_here)

    # -- drawing ---------------------------------------------------------------------------

    def set_busy(self, busy: bool) -> None:
        self._busy = busy
        view = self._last_view
        mode = view.mode if view is not None else self.settings.mode
        ended = view is not None and view.status == "stopped"
        for button in self.busy_buttons:
            # Manual mode: the human picks; after the end only New episode / Reset / goals act.
            off = (button is self.step and (mode == "manual" or ended)) or \
                (button in self.end_buttons and ended)
            button.disabled = busy or off
        # Run is Auto mode's only (Suggest and Manual choose each action) and does nothing after
        # the end; while it runs it is the Pause button and stays on.
        self.run.disabled = not (view is not None and view.running) and (mode != "auto" or ended)

    def set_running(self, running: bool) -> None:
        self.run.label = "Pause" if running else "Run"
        self.run.color = "orange" if running else "green"
        self.run.icon = viser.Icon.PLAYER_PAUSE if running else viser.Icon.PLAYER_PLAY
        if self._last_view is not None and self._last_view.running != running:
            self._last_view = replace(self._last_view, running=running)  # the headline says so at once
            self.status.content = status_markdown(self._last_view)

    def show_transient(self, status: Status, message: str) -> None:
        """Mid-step status (thinking, moving): only the status text changes, from the last
        drawn view (no images are rebuilt)."""
        if self._last_view is not None:
            self.status.content = status_markdown(replace(self._last_view, status=status, message=message))

    def draw(self, view: ViewState, pipeline: bool = True) -> None:
        """Everything that changes per step (`pipeline=False`: all but the Pipeline tab, which
        `draw_pipeline` then draws). Call inside `server.atomic()`."""
        width = self.settings.sidebar_image_width
        self._last_view = view
        self.status.content = status_markdown(view)
        self.ask_vlm_in_manual.visible = view.mode == "manual"  # the box is manual mode's only
        self.set_busy(self._busy)
        if view.annotated_image is not None:
            self.annotated.image = fit_width(view.annotated_image, width)
        if view.map_image is not None:
            self.map.image = fit_width(view.map_image, width)
        if pipeline:
            self.draw_pipeline(view)
        numbers = sorted(c.number for c in view.candidates)
        marked = view.vlm_choice if view.vlm_action in view.candidates else None
        self.choices.options = ChoiceOptions.labels(numbers, marked)
        self.choices.visible = bool(numbers)  # no lone "-" button (it looked like an empty box)
        self.accept.disabled = not (view.awaiting_human and view.vlm_choice is not None)
        self.suggestion.content = suggestion_markdown(view)
        self.agreement.content = markdown(
            "**Record directory:** {recorded}  \n**This session (recorded or not):** {all}",
            recorded=view.recorded_agreement or "not recording", all=view.agreement or "no decisions yet")


    def draw_pipeline(self, view: ViewState) -> None:
        """The Pipeline tab: its stage mosaic, top-down grid, facts, and the step's prompt and
        answer. Call inside `server.atomic()`."""
        self.pipeline_facts.content = pipeline_markdown(view)
        self.prompt.content = code_block(wrap_lines(view.prompt or "(no prompt yet)"))
        self.answer.content = code_block(wrap_lines(view.answer or "(no answer yet)"))
        images = view.pipeline_images
        tiles = [(text, images[key]) for key, text in PIPELINE_STAGES if key in images]
        self.pipeline.image = mosaic(tiles, columns=2, tile_width=PIPELINE_TILE_WIDTH)
        grid = images.get("grid")
        self.grid.visible = grid is not None  # only the footprint navigability has a grid
        if grid is not None:
            self.grid.image = fit_width(grid, self.settings.sidebar_image_width)


def backend_markdown(label: str) -> Markdown:
    """The backend line; the label holds a typed model id (outside text)."""
    return markdown("Backend: **{label}**", label=label)


def status_markdown(view: ViewState) -> Markdown:
    headline = {
        "idle": "Ready",
        "thinking": "Thinking... (asking the VLM)",
        "awaiting_human": "Waiting for your choice",
        "moving": "Moving",
        "stopped": "Stopped",
    }[view.status]
    if view.status == "stopped" and view.success is not None:
        headline = "Stopped: SUCCESS" if view.success else "Stopped: FAILURE"
    elif view.running and view.status == "idle":
        headline = "Running (P pauses)"  # between steps of Run; Thinking / Moving show during one
    elif view.running:
        headline = f"Running: {headline}"
    teleop = markdown(" · teleop moves **{n}** (not counted)", n=view.teleop_moves) if view.teleop_moves \
        else safe_text.EMPTY
    lines = [
        markdown("### {headline}", headline=headline),
        markdown("Goal: **{goal}**  ", goal=view.goal_label or "none"),
        markdown("Step **{step}/{max_steps}**{teleop} · collisions **{collisions}**  ",
                 step=view.step, max_steps=view.max_steps, teleop=teleop, collisions=view.collisions),
        success_region_markdown(view),
    ]
    if view.recording:
        lines.append(markdown("  \n**● REC** {recorded} (Record tab)", recorded=view.recorded_agreement))
    if view.message:
        lines.append(markdown("\n{message}", message=view.message))
    return safe_text.join(lines)


def record_dir_markdown(directory: str) -> Markdown:
    return safe_text.join([markdown("Full path:"), code_block(wrap_lines(directory, RECORD_DIR_WRAP_CHARS))])


def suggestion_markdown(view: ViewState) -> Markdown:
    if not view.candidates:
        if view.status != "stopped":
            return safe_text.EMPTY
        return markdown("No actions: the episode has ended. **New episode** or **Reset** (Episode tab) "
                        "starts another.")
    offered = ", ".join(str(c.number) for c in sorted(view.candidates, key=lambda c: c.number))
    if not view.vlm_asked:
        vlm = markdown("pick a number (keys 0-9)" if view.awaiting_human else "Step (N) lets the VLM pick")
    elif view.vlm_choice == -1:
        vlm = markdown("the VLM says **STOP** (no arrow: it stops here)")
    elif view.vlm_choice is None:
        vlm = markdown("the VLM gave no usable answer")
    elif view.vlm_action is not None and view.vlm_action not in view.candidates:
        vlm = markdown("the VLM chose {choice} of {drawing}; heading {heading} deg, the yellow VLM arrow",
                       choice=view.vlm_choice, heading=f"{math.degrees(view.vlm_action.theta):+.0f}",
                       drawing="the confirmation moves after its first yes (the upper image)" if view.vlm_redrawn
                       else "PIVOT's final samples (Pipeline tab)")
    else:
        vlm = markdown("the VLM chose **{choice}**", choice=view.vlm_choice)
    if view.vlm_asked and view.privileged and not view.goal_located:
        vlm = safe_text.join([vlm, markdown(" ({note})", note=UNLOCATED_ORACLE_NOTE)], "")
    last = markdown("  \nLast step: {last}", last=view.last_step) if view.last_step else safe_text.EMPTY
    agreement = markdown("  \nHuman vs VLM this session: {agreement}", agreement=view.agreement) \
        if view.agreement and "no decisions" not in view.agreement else safe_text.EMPTY
    return markdown("Actions offered: {offered} · {vlm}{last}{agreement}", offered=offered, vlm=vlm, last=last,
                    agreement=agreement)


def pipeline_markdown(view: ViewState) -> Markdown:
    latency = "n/a" if view.latency_s is None else f"{view.latency_s * 1000:.0f} ms"
    tokens = "n/a" if view.tokens is None else f"{view.tokens[0]} in / {view.tokens[1]} out"
    cost = "n/a" if view.cost_usd is None else f"${view.cost_usd:.5f}"
    return markdown("Parsed action: **{parsed}**  \nLatency: {latency} · tokens: {tokens} · cost: {cost}",
                    parsed=view.parsed or "n/a", latency=latency, tokens=tokens, cost=cost)
