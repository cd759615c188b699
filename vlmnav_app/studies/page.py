"""The participant's page (issue 27, information parity): everything a study client is sent.

A study client does not get the console (console/app.py): its panels and 3D view send the scene's
meshes, the explored map, the distance to the goal and the success-region line, and viser sends a
hidden widget's content too, so hiding them is not enough. This page is built from nothing but
what the model receives for the decision: the annotated image the method sends (and its other
action images: the history frames), the goal as the model gets it (its text, or its image, never
the category of an image goal), and the choices. A block opts in to more with
`show = ["map", "3d", "distance"]`: those widgets are created when such a block begins and
removed when a block without them begins; otherwise they do not exist. In the same way an
episode block (`kind = "episode"`, a human baseline: baseline.py) gets a **Stop here** button and,
with `teleop = true`, the teleop moves; a decision block's page has neither.

One numbering: the buttons are the numbers of the image shown (decision_view). In a suggest
block, after the model's first yes it chose on the confirmation moves, so that drawing is shown
with its choice marked and the buttons are its numbers (`human_choice(on_redraw=True)` executes
them); in a blind block the proposal is shown, whose numbers the buttons are.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Callable

import numpy as np

from vlmnav_app.web.images import fit_width, mosaic, placeholder
from vlmnav_app.web.safe_text import add_markdown
from vlmnav_app.web.scene_view import SceneView
from vlmnav_app.web.ui_calls import UiCalls
from vlmnav_app.web.widgets import ChoiceOptions, success_region_markdown
from vlmnav_app.web.worker import Worker

log = logging.getLogger(__name__)

IMAGE_LABEL = "What the model is shown (choose on this image)"
HISTORY_LABEL = "Also sent to the model: its earlier views"
TELEOP_LABELS = {"Turn left": "left", "Forward": "forward", "Turn right": "right", "Turn around": "turn_around"}


@dataclass(frozen=True)
class DecisionView:
    """What the person decides on: one image and the numbers drawn on it."""

    image: np.ndarray
    numbers: tuple[int, ...]
    marked: int | None  # the model's number on this image (suggest), else None
    on_redraw: bool  # the numbers are the confirmation moves' (after the model's first yes)
    history: tuple[np.ndarray, ...] = ()


def decision_view(pending, show_model: bool) -> DecisionView | None:
    """The image and numbers for the pending decision; None when nothing is offered."""
    if pending is None or not pending.candidates:
        return None
    proposal, decision = pending.proposal, pending.decision
    history = tuple(image for image, role in zip(proposal.action_images, proposal.action_image_roles)
                    if role.startswith("history"))
    numbers = tuple(sorted(c.number for c in pending.candidates))
    if not show_model or decision is None:
        return DecisionView(proposal.annotated, numbers, None, False, history)
    if getattr(decision, "redraw", None) is not None:  # the model answered on the confirmation moves
        redrawn = tuple(sorted(c.number for c in decision.candidates))
        marked = decision.action if decision.action in redrawn else None
        return DecisionView(decision.annotated_chosen, redrawn, marked, True, history)
    if decision.action in numbers:
        return DecisionView(decision.annotated_chosen, numbers, decision.action, False, history)
    # PIVOT: the model's choice is one of its own samples, not a number drawn here.
    return DecisionView(proposal.annotated, numbers, None, False, history)


class StudyPage:
    """One connection's page for one participant. The host builds it instead of a ConsoleApp;
    it has the parts the host and the participant use (session, worker, on_activity, pause)."""

    lab = None  # no teaching lab in a study: it would show the model's answer before the choice

    def __init__(self, settings, session, scope):
        self.settings, self.session, self.server = settings, session, scope
        self.worker = Worker()
        self.calls = UiCalls(self.worker, self.notify, log, "study")  # clicks and jobs, as the console's
        self.on_activity: Callable[[], None] | None = None
        self.after_publish: Callable[[], None] | None = None
        self.shown: frozenset[str] = frozenset()
        self.scene_view: SceneView | None = None
        self._scene_shown = None  # the scene the 3D view draws
        self.view: DecisionView | None = None
        self.widgets: dict = {}
        self.optional: dict = {}  # "map", "distance": created only for a block that shows them
        self.controls: dict = {}  # "stop", "teleop": created only for an episode block
        self._build()

    # -- widgets -------------------------------------------------------------------------------

    def _build(self) -> None:
        gui, width = self.server.gui, self.settings.sidebar_image_width
        w = self.widgets
        self.left = gui.add_panel()
        self.left.dock_left()
        self.left.set_width(width + 40)
        self.tab = self.left.add_tab("The decision")
        with self.tab:
            w["goal_image"] = None  # created for an image goal only
            w["image"] = gui.add_image(placeholder(width, width * 9 // 16, "press Start first"), label=IMAGE_LABEL,
                                       format="jpeg", jpeg_quality=self.settings.jpeg_quality, order=10)
            w["history"] = None
        gui.main_panel.dock_right()
        gui.main_panel.set_width(380)
        for name in ("intro", "progress", "wait", "last"):
            w[name] = add_markdown(gui)
        w["code"] = gui.add_text("Participant code", "", hint="The code you were given (letters, digits, - or _); "
                                 "no name or other personal data")
        w["start"] = gui.add_button("Start the study")
        w["choices"] = gui.add_button_group("Your choice (or keys 0-9)", ("-",))
        w["accept"] = gui.add_button("Accept the VLM's choice (Enter / Y)")
        w["next"] = gui.add_button("Next episode")
        for name in ("choices", "accept", "next"):
            w[name].visible = False

    def hotkeys(self, choose: Callable[[int], object], accept: Callable[[], object]) -> None:
        gui = self.server.gui
        for number in range(10):
            command = gui.add_command(f"Choose action {number}", hotkey=str(number))
            command.on_trigger(lambda e, n=number: self.from_ui(e, lambda: choose(n)))
        for key in ("enter", "Y"):
            gui.add_command("Accept the VLM's choice", hotkey=key).on_trigger(lambda e: self.from_ui(e, accept))

    def show_block(self, show: frozenset[str], scene) -> None:
        """Create what this block shows beyond parity and remove what it does not (on the worker)."""
        gui = self.server.gui
        if "3d" in show and self.scene_view is None:
            self.scene_view = SceneView(self.server)
            self.scene_view.show_scene(scene)
        elif "3d" in show and scene is not self._scene_shown:
            assert self.scene_view is not None  # the branch above made one
            self.scene_view.show_scene(scene)
        elif "3d" not in show and self.scene_view is not None:
            self.server.scene.reset()
            self.scene_view = None
        self._scene_shown = scene if "3d" in show else None
        if "map" in show and "map" not in self.optional:
            with self.tab:
                self.optional["map"] = gui.add_image(placeholder(64, 64, "map"), label="Explored map (top-down)",
                                                     format="jpeg", jpeg_quality=self.settings.jpeg_quality,
                                                     order=30)
        if "distance" in show and "distance" not in self.optional:
            self.optional["distance"] = add_markdown(gui)
        for name in [n for n in self.optional if n not in show]:
            self.optional.pop(name).remove()
        self.shown = frozenset(show)

    def episode_controls(self, stop: Callable[[], object] | None, teleop: Callable[[str], object] | None) -> None:
        """Create Stop here (and the teleop moves) for an episode block, remove them otherwise
        (on the worker, as show_block): a decision block's page is never sent them."""
        gui = self.server.gui
        if stop is not None and "stop" not in self.controls:
            button = self.controls["stop"] = gui.add_button("Stop here (I am at the goal)", order=1000)
            button.on_click(lambda e: self.from_ui(e, stop))
        if teleop is not None and "teleop" not in self.controls:
            group = self.controls["teleop"] = gui.add_button_group("Teleop (free moves, not steps)",
                                                                   tuple(TELEOP_LABELS), order=1001)
            group.on_click(lambda e: self.from_ui(e, lambda: teleop(TELEOP_LABELS.get(e.target.value, ""))))
        for name, wanted in (("stop", stop), ("teleop", teleop)):
            if wanted is None and name in self.controls:
                self.controls.pop(name).remove()

    def draw(self, show_model: bool, active: bool) -> None:
        """The decision's image and buttons, and the optional views, from the session."""
        session, w, width = self.session, self.widgets, self.settings.sidebar_image_width
        with session.lock:
            pending = session.pending
            view = decision_view(pending, show_model) if active and not session.stepper.done else None
            self.view = view
            if active and pending is not None:
                w["image"].image = fit_width(view.image if view is not None else pending.observation.rgb, width)
                self._draw_goal(session.goal)
                self._draw_history(view.history if view is not None else ())
            self._draw_optional(session, active)
        w["choices"].visible = view is not None
        if view is not None:
            w["choices"].options = ChoiceOptions.labels(view.numbers, view.marked)

    def _draw_goal(self, goal) -> None:
        image = goal.image if goal is not None and goal.kind == "image" else None
        handle = self.widgets["goal_image"]
        if image is None and handle is not None:
            handle.remove()
            self.widgets["goal_image"] = None
        elif image is not None:
            if handle is None:
                with self.tab:
                    handle = self.widgets["goal_image"] = self.server.gui.add_image(
                        fit_width(image, 240), label="The goal (the image the model is given)", format="jpeg",
                        order=5)
            handle.image = fit_width(image, 240)

    def _draw_history(self, history: tuple[np.ndarray, ...]) -> None:
        handle = self.widgets["history"]
        if not history:
            if handle is not None:
                handle.remove()
                self.widgets["history"] = None
            return
        tiles = mosaic([(f"{len(history) - i} step(s) ago", image) for i, image in enumerate(history)],
                       columns=2, tile_width=240)
        if handle is None:
            with self.tab:
                handle = self.widgets["history"] = self.server.gui.add_image(
                    tiles, label=HISTORY_LABEL, format="jpeg", jpeg_quality=self.settings.jpeg_quality, order=20)
        handle.image = tiles

    def _draw_optional(self, session, active: bool) -> None:
        if not active:
            return
        if "map" in self.optional:
            pending = session.pending
            self.optional["map"].image = fit_width(
                session.agent.render_map(pending.proposal if pending.candidates else None),
                self.settings.sidebar_image_width)
        if "distance" in self.optional:
            # can_stop=False: this page has no Stop here (K), so the line must not offer it.
            self.optional["distance"].content = success_region_markdown(session.view(), can_stop=False)
        if self.scene_view is not None:
            view = session.view()
            self.scene_view.show_agent(view.pose, view.cam_to_world, view.vfov, view.aspect, view.raw_image)
            self.scene_view.show_trajectory(view.trajectory)
            self.scene_view.show_candidates(view.pose, view.candidates, view.vlm_action)

    # -- jobs ----------------------------------------------------------------------------------

    def submit(self, action: Callable[[], object], *, queue: bool = False):
        """Run `action` on the worker, then redraw; None when another job runs (as the console)."""

        def job() -> bool:
            ok = self.calls.attempt(action)
            self.publish()
            return ok

        return self.calls.submit(job, queue=queue)

    def from_ui(self, event, call: Callable[[], object]) -> None:
        """A click or hotkey: UserErrors and "busy" go to the clicking tab."""
        self.calls.from_ui(event, call, self.on_activity)

    def notify(self, title: str, body: str, color: str | None = None) -> None:
        for client in self.server.get_clients().values():
            client.add_notification(title, body, auto_close_seconds=6.0, color=color)

    def publish(self) -> None:
        if self.after_publish is not None:
            self.after_publish()

    def pause(self) -> None:
        """Nothing runs by itself on a study page (the host calls it on every page it detaches)."""

