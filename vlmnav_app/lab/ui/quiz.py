"""The Be-the-VLM tab: the image, goal and prompt the model gets; pick a number; then the
model's choice and every candidate's true outcome (privileged). With per-client sessions each
browser session is a person with a score of their own; the class summary lists everyone on the
server. The shared console is one participant (`quiz.SHARED`)."""

from __future__ import annotations

from vlmnav_app.errors import UserError
from vlmnav_app.lab.outcomes import PRIVILEGED_NOTE, draw_outcomes
from vlmnav_app.lab.quiz import SHARED, QuizClass, QuizSeat, gained_words
from vlmnav_app.web.images import fit_width, placeholder
from vlmnav_app.web.safe_text import EMPTY, add_markdown, code_block, join, markdown
from vlmnav_app.web.widgets import wrap_lines

IMAGE_LABEL = "Be the VLM: what the model sees"


class QuizTab:
    def __init__(self, gui, lab, width: int, jpeg_quality: int, seat: QuizSeat | None = None):
        self.lab, self.width = lab, width
        self.seat = seat or QuizSeat(QuizClass(), SHARED, per_person=False)
        self.book = self.seat.klass.book(self.seat.participant)
        self._round_view = None
        self.header = add_markdown(gui, markdown(
            "**Be the VLM.** You see only what the model sees. Pick the number you would send; "
            "then see what the model chose and what each move would really do."))
        self.new_round = gui.add_button("New round (the current view)")
        self.goal = add_markdown(gui)
        self.image = gui.add_image(placeholder(width, width * 9 // 16, "press New round"), label=IMAGE_LABEL,
                                   format="jpeg", jpeg_quality=jpeg_quality)
        self.choices = gui.add_button_group("Your choice", ("-",))
        self.result = add_markdown(gui)
        with gui.add_folder("Be the VLM: prompt", expand_by_default=False):
            self.prompt = add_markdown(gui)
        self.score = add_markdown(gui)
        self.new_round.on_click(lambda e: lab.run(self.start_round, e.client))
        self.choices.on_click(lambda e: lab.run(lambda: self.pick(e.target.value), e.client))

    def start_round(self) -> None:
        context = self.lab.context()
        round_ = self.book.new_round(context)
        self._round_view = context.observation  # the view the open round is about
        self.goal.content = markdown("Round **{n}** · step {step} · method {method} · goal: **{goal}**",
                                     n=round_.number, step=round_.step, method=round_.method, goal=round_.goal)
        self.image.image = fit_width(round_.image, self.width)
        self.choices.options = tuple(str(n) for n in round_.offered)
        self.result.content = EMPTY
        self.prompt.content = code_block(wrap_lines(round_.prompt))
        self._score()
        self._hide_model(True)

    def pick(self, label: str) -> None:
        if not label.isdigit():
            raise UserError("press New round first")
        round_ = self.book.current
        answer = self.book.answer(self.seat.participant, int(label))
        assert round_ is not None  # answer() refuses when there is no round yet
        best = ", ".join(str(n) for n in sorted(round_.best)) or "none"
        model = "no usable answer" if round_.model_choice is None else str(round_.model_choice)
        lines = [markdown("You chose **{pick}** ({gain}) · the model chose **{model}** ({model_gain}) · "
                          "best by ground truth: **{best}**", pick=answer.pick,
                          gain=gained_words(round_.outcome(answer.pick)), model=model,
                          model_gain=gained_words(round_.outcome(round_.model_choice)), best=best),
                 markdown("Outcomes on the image ({note}).", note=PRIVILEGED_NOTE)]
        self.result.content = join(lines, "  \n")
        self.image.image = fit_width(draw_outcomes(round_.image, round_.proposal, list(round_.outcomes)), self.width)
        self._score()
        self._hide_model(False)

    def _hide_model(self, hidden: bool) -> None:
        """While the round is open the console shows nothing of the model's answer for this view
        (suggest mode's "the VLM suggests N", its marked button and green arrow)."""
        session = self.lab.app.session
        if session.quiz_open != hidden:
            session.quiz_open = hidden
            self.lab.app.publish()

    def _score(self) -> None:
        rows = [markdown("| {who} | {answered} | {best} |", who=s.participant, answered=s.answered, best=s.best)
                for s in self.seat.klass.class_summary()]
        if self.seat.per_person:
            scope = markdown("(everyone on this server, one row per browser session; updated at each of your answers)")
        else:
            scope = markdown("(one participant in a shared console: `serve --sessions per-client` gives "
                             "each browser its own score)")
        self.score.content = join([
            markdown("**Your score** ({who}): {words}", who=self.seat.participant,
                     words=self.book.score(self.seat.participant).words()),
            join([markdown("\n**Class summary** "), scope, markdown("\n\n| who | rounds | best picks |\n|---|---|---|")], ""),
            *rows], "\n")

    def episode_moved(self, step: int, observation=None) -> None:
        """Once the episode has moved on, the open round is about an earlier view: the model's
        answer for the new one spoils nothing, so the console shows it again."""
        if observation is not self._round_view:
            self.lab.app.session.quiz_open = False
