"""The replay's widgets: the console's left panel (annotated view, camera image, explored map,
prompt and raw answer) and a right panel with the episode picker, the timeline and Play/Pause.
Built from the web shell's pieces (safe_text, images, wrap_lines); nothing here can act on a
simulator or a model."""

from __future__ import annotations

from typing import Sequence

import viser

from vlmnav_app.web.images import placeholder
from vlmnav_app.web.safe_text import Markdown, add_markdown, code_block, markdown
from vlmnav_app.web.widgets import add_exchange_folders, wrap_lines

from .settings import ReplaySettings

# The replay's left panel is narrower than the console's (400 px images): its prompt and answer
# blocks wrap at this many code characters (the console's 60 ran off the panel's right edge).
REPLAY_WRAP_CHARS = 44


class ReplayPanels:
    def __init__(self, server: viser.ViserServer, settings: ReplaySettings, episodes: Sequence[str]):
        gui = server.gui
        width = settings.image_width
        self.view_panel = gui.add_panel()
        self.view_panel.dock_left()
        self.view_panel.set_width(width + 40)
        blank = placeholder(width, width * 9 // 16, "no image stored for this step")
        with self.view_panel.add_tab("Agent view"):
            self.annotated = gui.add_image(blank, label="What the VLM saw (annotated; executed arrow highlighted)",
                                           format="jpeg")
            self.map = gui.add_image(placeholder(width, width, "no map stored"), label="Explored map (top-down)",
                                     format="jpeg")
        with self.view_panel.add_tab("Camera"):
            self.raw = gui.add_image(blank, label="Camera image (raw)", format="jpeg")
        with self.view_panel.add_tab("Prompt and answer"):
            self.facts = add_markdown(gui)
            self.prompt, self.answer = add_exchange_folders(gui)

        gui.main_panel.dock_right()
        gui.main_panel.set_width(380)
        self.status = add_markdown(gui, markdown("**Replay** (read-only: nothing is asked of a model)"))
        self.notes = add_markdown(gui)
        self.episode = gui.add_dropdown("Episode", tuple(episodes) or ("(none)",))
        self.slider = gui.add_slider("Step", min=1, max=2, step=1, initial_value=1)
        self.prev = gui.add_button("Previous step (left arrow)", icon=viser.Icon.PLAYER_TRACK_PREV)
        self.play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY, color="green", hint="Space plays / pauses")
        self.next = gui.add_button("Next step (right arrow)", icon=viser.Icon.PLAYER_TRACK_NEXT)
        self.speed = gui.add_slider("Speed (steps/s)", min=0.25, max=8.0, step=0.25, initial_value=settings.speed)
        self.step_facts = add_markdown(gui)
        self.follow = gui.add_checkbox("Follow agent (3D camera)", False)
        with gui.add_folder("Run settings (as stored)", expand_by_default=False):
            self.run_settings = add_markdown(gui)

    def set_playing(self, playing: bool) -> None:
        self.play.label = "Pause" if playing else "Play"
        self.play.color = "orange" if playing else "green"
        self.play.icon = viser.Icon.PLAYER_PAUSE if playing else viser.Icon.PLAYER_PLAY

    def show_texts(self, title: Markdown, facts: Markdown, prompt: str, answer: str) -> None:
        self.status.content = title
        self.step_facts.content = facts
        self.facts.content = facts
        self.prompt.content = code_block(wrap_lines(prompt, REPLAY_WRAP_CHARS))
        self.answer.content = code_block(wrap_lines(answer, REPLAY_WRAP_CHARS))
