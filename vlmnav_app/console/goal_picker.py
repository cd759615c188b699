"""The Goal tab's picker: shown when a typed goal locates no object of the scene.

It says why (the resolver's one-line problem) before the episode runs, and offers the scene's
objects in a dropdown; "Use picked object" sets the goal to that object. What the browser sends
back is checked against the labels offered for the scene loaded now (`picked`).
"""

from __future__ import annotations

from vlmnav_app.errors import UserError
from vlmnav_app.scenes.goals import object_choices
from vlmnav_app.scenes.schema import ObjectInstance, Scene
from vlmnav_app.web.safe_text import Markdown, add_markdown, markdown

NO_CHOICE = "-"


def not_located_markdown(problem: str) -> Markdown:
    """The resolver's problem quotes the typed goal: outside text (safe_text escapes it)."""
    return markdown("**Goal not located.** {problem}.  \n"
                    "Pick one of this scene's objects below, or step anyway (distance and success stay unknown).",
                    problem=problem)


def image_not_located_markdown() -> Markdown:
    return markdown("**Image goal not located.** Which object does the image show? Pick it below "
                    "(the VLM still sees only the image). Until then distance and success are unknown, "
                    "and the oracle, which aims only at a located goal, just explores.")


class GoalPicker:
    """A note, a dropdown of the scene's objects and a button; hidden while the goal is located."""

    def __init__(self, gui):
        self.note = add_markdown(gui, visible=False)
        self.objects = gui.add_dropdown("Pick an object of this scene", (NO_CHOICE,), visible=False)
        self.use = gui.add_button("Use picked object", visible=False)

    def offer(self, scene: Scene, problem: str) -> None:
        self._show(scene, not_located_markdown(problem))

    def offer_for_image(self, scene: Scene) -> None:
        """An uploaded image is never located by itself: the person says which object it shows."""
        self._show(scene, image_not_located_markdown())

    def _show(self, scene: Scene, note: Markdown) -> None:
        self.note.content = note
        self.objects.options = tuple(object_choices(scene)) or (NO_CHOICE,)
        for widget in (self.note, self.objects, self.use):
            widget.visible = True

    def hide(self) -> None:
        for widget in (self.note, self.objects, self.use):
            widget.visible = False

    @staticmethod
    def picked(scene: Scene, label: str) -> ObjectInstance:
        """The object behind a label, only when the current scene offers that label."""
        obj = object_choices(scene).get(label)
        if obj is None:
            raise UserError("pick one of this scene's objects from the list first")
        return obj
