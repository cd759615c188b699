"""Compare: the current observation through every registered method, each with its own
`propose` (its annotated image, its prompt, the calls it would make); "Ask all" sends each
method's proposal to the episode's backend; "Reveal outcomes" adds what every candidate would
really do (privileged, outcomes.py). Nothing here moves the agent or changes the episode."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from vlmnav_app.method import BaseAgent, Decision, Proposal
from vlmnav_app.plugins import METHODS

from .agents import calls_per_step, lab_agent
from .context import LabContext
from .outcomes import CandidateOutcome, candidate_outcomes


@dataclass
class MethodView:
    method: str
    summary: str
    agent: BaseAgent
    proposal: Proposal  # the method's own Proposal for the observation
    calls: str  # VLM calls per step, in words
    decision: Decision | None = None  # after Ask all
    outcomes: list[CandidateOutcome] = field(default_factory=list)  # after Reveal outcomes

    @property
    def image(self):
        """What this method sends as the current view (prompt-only: the raw image)."""
        return self.proposal.annotated

    def prompt_text(self) -> str:
        p = self.proposal
        return f"[system]\n{p.system_prompt}\n\n[action question]\n{p.action_prompt}"

    def answer_words(self) -> str:
        d = self.decision
        if d is None:
            return ""
        if d.stop:
            return "STOP (two yes answers in a row)"
        chosen = "no motion" if d.action is None else f"action {d.action}"
        if d.candidates and d.action is not None and d.redraw is None:  # PIVOT: its last round's own samples
            theta = next((c.theta for c in d.candidates if c.number == d.action), 0.0)
            chosen += f" of its last round's samples (heading {math.degrees(theta):+.0f} deg)"
        return chosen + ("" if d.valid else f" (fallback: {d.reason})")


def compare(context: LabContext, methods: tuple[str, ...] | None = None, history=None) -> list[MethodView]:
    """One view per method (default: every registered one, in registry order)."""
    views = []
    for method in methods or METHODS.names():
        agent = lab_agent(context, method, history=history)
        views.append(MethodView(method, METHODS.spec(method).summary, agent, agent.propose(context.observation),
                                calls_per_step(agent)))
    return views


def ask_all(views: list[MethodView]) -> None:
    """Each method's proposal to the episode's backend (its own `decide`: real calls, real cost)."""
    for view in views:
        view.decision = view.agent.decide(view.proposal)


def reveal(context: LabContext, views: list[MethodView]) -> bool:
    """Outcomes for every candidate of every view; False when the goal is not located."""
    if not context.located:
        return False
    for view in views:
        view.outcomes = candidate_outcomes(context, view.proposal)
    return True
