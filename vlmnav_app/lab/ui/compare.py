"""The Compare tab: the current view through every registered method, side by side (one below
the other in the left panel), each image exactly as that method sends it, its prompt, the calls
it makes; Ask all; Reveal outcomes (privileged)."""

from __future__ import annotations

from vlmnav_app.errors import UserError
from vlmnav_app.lab.compare import MethodView, ask_all, compare, reveal
from vlmnav_app.lab.outcomes import PRIVILEGED_NOTE, best_numbers, draw_outcomes
from vlmnav_app.plugins import METHODS
from vlmnav_app.web.images import fit_width, mosaic, placeholder
from vlmnav_app.web.safe_text import EMPTY, add_markdown, code_block, join, markdown
from vlmnav_app.web.widgets import wrap_lines

from .stale import stale_note

IMAGE_LABEL = "{method}: what it sends"
GLANCE_LABEL = "All four side by side (each exact image is below)"


class CompareTab:
    def __init__(self, gui, lab, width: int, jpeg_quality: int):
        self.lab, self.width = lab, width
        self.views: list[MethodView] = []
        self.shown_step: int | None = None
        self.shown_observation = None  # what the views were proposed on (a teleop moves without a step)
        self.revealed = False
        self.header = add_markdown(gui)
        self.update = gui.add_button("Update to the current view")
        self.ask = gui.add_button("Ask all (each method's calls to the current backend)")
        self.reveal_button = gui.add_button("Reveal outcomes (privileged)", color="violet")
        self.outcome_note = add_markdown(gui)
        blank = placeholder(width, width * 9 // 16, "press Update")
        # The four side by side, small; each method's exact image (what it sends) follows below.
        self.glance = gui.add_image(blank, label=GLANCE_LABEL, format="jpeg", jpeg_quality=jpeg_quality)
        self.rows = {}
        for method in METHODS.names():
            title = add_markdown(gui)
            image = gui.add_image(blank, label=IMAGE_LABEL.format(method=method), format="jpeg", jpeg_quality=jpeg_quality)
            answer = add_markdown(gui)
            with gui.add_folder(f"{method}: prompt", expand_by_default=False):
                prompt = add_markdown(gui)
            self.rows[method] = (title, image, answer, prompt)
        self.update.on_click(lambda e: lab.run(lambda: self.show(lab.context()), e.client))
        self.ask.on_click(lambda e: lab.run(self._ask_all, e.client))
        self.reveal_button.on_click(lambda e: lab.run(self._reveal, e.client))

    def show(self, context) -> None:
        self.views = compare(context, history=self.lab.history.entries)
        self.shown_step, self.shown_observation, self.revealed = context.step, context.observation, False
        self._context = context
        self._draw()

    def _ask_all(self) -> None:
        self._require_current()
        ask_all(self.views)
        self._draw()

    def _reveal(self) -> None:
        self._require_current()
        if not reveal(self._context, self.views):
            raise UserError("the goal is not located in this scene: there is no ground truth to reveal")
        self.revealed = True
        self._draw()

    def _require_current(self) -> None:
        if not self.views or self.shown_observation is not self.lab.app.session.stepper.observation:
            self.show(self.lab.context())

    def episode_moved(self, step: int, observation=None) -> None:
        self._header(step, observation)

    def _header(self, now: int | None = None, observation=None) -> None:
        self.header.content = markdown(
            "The same view through every method, each drawn and worded by that method's own code "
            "(step **{step}**{stale}).", step="-" if self.shown_step is None else self.shown_step,
            stale=stale_note(self.shown_observation, observation, now))

    def _draw(self) -> None:
        self._header()
        self.outcome_note.content = markdown(
            "**Outcomes revealed ({note}).** Beside each number: metres gained toward the goal by "
            "shortest walkable path if that action ran now; X = it would hit an obstacle.",
            note=PRIVILEGED_NOTE) if self.revealed else EMPTY
        tiles = []
        for view in self.views:
            title, image, answer, prompt = self.rows[view.method]
            numbers = ", ".join(str(n) for n in view.proposal.valid_actions)
            title.content = markdown("#### {method}\n{summary} · offers **{numbers}** · VLM calls per step: {calls}",
                                     method=view.method, summary=view.summary, numbers=numbers, calls=view.calls)
            shown = view.image
            if self.revealed and view.outcomes:
                shown = draw_outcomes(shown, view.proposal, view.outcomes)
            image.image = fit_width(shown, self.width)
            tiles.append((view.method, shown))
            answer.content = self._answer(view)
            prompt.content = code_block(wrap_lines(view.prompt_text()))
        if tiles:
            self.glance.image = mosaic(tiles, columns=2, tile_width=self.width // 2)

    def _answer(self, view: MethodView):
        parts = []
        if view.decision is not None:
            parts.append(markdown("Backend's answer: **{answer}**", answer=view.answer_words()))
        if self.revealed and view.outcomes:
            best = ", ".join(str(n) for n in sorted(best_numbers(view.outcomes))) or "none"
            parts.append(markdown("Best by ground truth: **{best}**", best=best))
        return join(parts, "  \n")
