"""The Explain tab: the episode's current step taken apart (depth -> navigability -> explored
map -> proposals -> projection -> prompt -> answer -> parse -> move), Next / Back, one image and
one plain sentence per stage. The images are the Pipeline tab's (web/step_views.py's pipeline_images, the
method's own stage builder); the answer is the episode's own decision (Ask the VLM asks it, as
Step would); the move is a dry run rendered from where it would end."""

from __future__ import annotations

import math

from vlmnav_app.errors import UserError
from vlmnav_app.lab.explain import STAGES, Stage, explain_stages
from vlmnav_app.web.images import fit_width, placeholder
from vlmnav_app.web.safe_text import EMPTY, add_markdown, code_block, markdown
from vlmnav_app.web.step_views import pipeline_images, proposal_prompt
from vlmnav_app.web.widgets import wrap_lines

from .stale import stale_note

IMAGE_LABEL = "Explain: this stage"


class ExplainTab:
    def __init__(self, gui, lab, width: int, jpeg_quality: int):
        self.lab, self.width = lab, width
        self.stages: list[Stage] = []
        self.index = 0
        self.shown_step = None
        self.shown_observation = None
        self.header = add_markdown(gui)
        self.back = gui.add_button("Back")
        self.next = gui.add_button("Next")
        self.ask = gui.add_button("Ask the VLM for this step")
        self.update = gui.add_button("Update to the current view")
        self.sentence = add_markdown(gui)
        self.image = gui.add_image(placeholder(width, width * 9 // 16, "press Update"), label=IMAGE_LABEL,
                                   format="jpeg", jpeg_quality=jpeg_quality)
        self.text = add_markdown(gui)
        self.back.on_click(lambda e: lab.run(lambda: self.go(-1), e.client))
        self.next.on_click(lambda e: lab.run(lambda: self.go(+1), e.client))
        self.ask.on_click(lambda e: lab.run(self._ask, e.client))
        self.update.on_click(lambda e: lab.run(lambda: self.show(lab.context()), e.client))

    def _ask(self) -> None:
        """The episode's own question (what Step asks first; Step then executes this answer)."""
        session = self.lab.app.session
        self.lab.context()  # the episode is running
        status = session.status
        session.ask_vlm()
        session.status = status  # asking is over: not "Thinking" (the answer waits for Step, as in suggest mode)
        self.show(self.lab.context(), keep_stage=True)
        self.lab.app._submit(lambda: None, announce=False, queue=True)  # the other panels show the answer too

    def go(self, delta: int) -> None:
        if not self.stages:
            raise UserError("nothing to explain yet: press Update")
        self.index = max(0, min(len(self.stages) - 1, self.index + delta))
        self._draw()

    def show(self, context, keep_stage: bool = False) -> None:
        session = self.lab.app.session
        pending = session.pending
        decision = pending.decision
        moved, words = self._move(context, pending, decision)
        last = session.last if decision is not None else None
        self.stages = explain_stages(
            pipeline_images(pending), context.agent.render_map(pending.proposal), pending.proposal, decision,
            prompt=proposal_prompt(pending.proposal), answer=last.answer if last else "",
            moved_view=moved, move_words=words)
        self.shown_step, self.shown_observation = context.step, context.observation
        self.index = self.index if keep_stage else 0
        self._draw()

    def _move(self, context, pending, decision):
        """The camera where the chosen action would end (dry run), and the move in words."""
        if decision is None:
            return None, ""
        if decision.stop:
            return context.observation.rgb, "The model said STOP: the episode would end here."
        pool = decision.candidates or pending.proposal.candidates
        candidate = next((c for c in pool if c.number == decision.action), None)
        if candidate is None:
            return context.observation.rgb, "No usable action: the agent would not move."
        action = candidate.action()
        pose = context.observation.pose
        result = context.env.dry_run_move(pose, action.theta, action.r)
        view = context.env.render_pose(result.pose).rgb
        words = (f"Action {candidate.number}: turn {math.degrees(action.theta):+.0f} deg, drive {action.r:.2f} m; "
                 f"the body would travel {result.distance_travelled:.2f} m"
                 + (" and touch an obstacle (it slides or stops)." if result.collided else " without touching anything."))
        return view, words

    def episode_moved(self, step: int, observation=None) -> None:
        self._header(step, observation)

    def _header(self, now: int | None = None, observation=None) -> None:
        stage = self.stages[self.index].title if self.stages else "-"
        self.header.content = markdown("One step, stage by stage: **{stage}** of {stages} (step {step}{stale})",
                                       stage=stage, stages=" -> ".join(STAGES),
                                       step="-" if self.shown_step is None else self.shown_step,
                                       stale=stale_note(self.shown_observation, observation, now))

    def _draw(self) -> None:
        stage = self.stages[self.index]
        self._header()
        self.sentence.content = markdown("### {title}\n{sentence}", title=stage.title, sentence=stage.sentence)
        image = stage.image if stage.image is not None else placeholder(self.width, self.width * 9 // 16, "not used here")
        self.image.image = fit_width(image, self.width)
        self.text.content = code_block(wrap_lines(stage.text)) if stage.text else EMPTY
        self.back.disabled = self.index == 0
        self.next.disabled = self.index == len(self.stages) - 1
