"""Be the VLM: a person sees only what the model sees (the image as sent, the goal, the prompt),
picks a number, then sees the model's choice and every candidate's true outcome (privileged).

`QuizBook` keeps one person's rounds (on their own episode) and answers. `QuizClass` holds the
books of everyone on one server, so that the class summary (the teacher's view) lists every
person: with `serve --sessions per-client` each browser session is a person ("session N"); the
shared console is one participant, `SHARED`."""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field, replace

import numpy as np

from vlmnav_app.errors import UserError

from .agents import lab_agent
from .context import LabContext
from .outcomes import CandidateOutcome, best_numbers, candidate_outcomes

SHARED = "console"  # the one participant of a shared console session


@dataclass(frozen=True)
class QuizRound:
    number: int  # 1, 2, ... within the book
    step: int  # the episode's step
    method: str
    goal: str
    image: np.ndarray  # exactly what the model is sent as the current view
    prompt: str
    offered: tuple[int, ...]
    model_choice: int | None  # None: no usable answer / STOP
    outcomes: tuple[CandidateOutcome, ...]
    proposal: object = field(repr=False, compare=False, default=None)

    @property
    def best(self) -> set[int]:
        return best_numbers(list(self.outcomes))

    def outcome(self, number: int | None) -> CandidateOutcome | None:
        return next((o for o in self.outcomes if o.number == number), None)


@dataclass(frozen=True)
class QuizAnswer:
    participant: str
    round: int
    pick: int
    model_choice: int | None
    best: bool  # the pick gains the most toward the goal (ground truth)
    agreed: bool  # the pick is the model's


@dataclass(frozen=True)
class Score:
    participant: str
    answered: int
    best: int
    agreed: int

    def words(self) -> str:
        if not self.answered:
            return "no rounds answered yet"
        return (f"{self.best}/{self.answered} rounds picked a best move by ground truth · "
                f"agreed with the model {self.agreed}/{self.answered}")


class QuizBook:
    def __init__(self):
        self.rounds: list[QuizRound] = []
        self.answers: dict[str, dict[int, QuizAnswer]] = {}

    @property
    def current(self) -> QuizRound | None:
        return self.rounds[-1] if self.rounds else None

    def new_round(self, context: LabContext) -> QuizRound:
        """A round on the episode's current view, with the episode's method: its own proposal,
        its own answer from the episode's backend (a copy of the agent asks, so the episode's
        own decision is untouched) and the oracle's outcomes."""
        if not context.located:
            raise UserError("the goal is not located in this scene: the quiz needs ground truth to score")
        agent = lab_agent(context, context.settings.method)
        proposal = agent.propose(context.observation)
        decision = agent.decide(proposal)
        choice = None if decision.stop or not decision.valid else decision.action
        round_ = QuizRound(len(self.rounds) + 1, context.step, context.settings.method, context.goal.label(),
                           proposal.action_images[-1] if proposal.action_images else proposal.annotated,
                           proposal.action_prompt, proposal.valid_actions, choice,
                           tuple(candidate_outcomes(context, proposal)), proposal)
        self.rounds.append(round_)
        return round_

    def answer(self, participant: str, pick: int, round_number: int | None = None) -> QuizAnswer:
        round_ = self.current if round_number is None else next((r for r in self.rounds if r.number == round_number), None)
        if round_ is None:
            raise UserError("there is no quiz round yet: press New round")
        if pick not in round_.offered:
            raise UserError(f"{pick} is not offered in this round (offered: {', '.join(map(str, round_.offered))})")
        mine = self.answers.setdefault(participant, {})
        if round_.number in mine:
            raise UserError("you have already answered this round: press New round for the next one")
        answer = QuizAnswer(participant, round_.number, pick, round_.model_choice, pick in round_.best,
                            pick == round_.model_choice)
        mine[round_.number] = answer
        return answer

    def answered(self, participant: str, round_number: int) -> QuizAnswer | None:
        return self.answers.get(participant, {}).get(round_number)

    def score(self, participant: str) -> Score:
        mine = self.answers.get(participant, {}).values()
        return Score(participant, len(mine), sum(a.best for a in mine), sum(a.agreed for a in mine))

    def model_score(self) -> Score:
        """The model on the same rounds (did its choice gain the most?)."""
        # Only rounds someone answered: an open round must not credit the model before anyone has.
        answered = {number for mine in self.answers.values() for number in mine}
        scored = [r for r in self.rounds if r.outcomes and r.number in answered]
        return Score("the model", len(scored), sum(r.model_choice in r.best for r in scored), len(scored))

    def class_summary(self) -> list[Score]:
        """Every participant's score (the teacher's view), best first, then the model's."""
        people = sorted((self.score(p) for p in self.answers), key=lambda s: (-s.best, -s.answered, s.participant))
        return [*people, self.model_score()]


def gained_words(outcome: CandidateOutcome | None) -> str:
    if outcome is None or not math.isfinite(outcome.gained_m):
        return "unknown"
    return f"{outcome.gained_m:+.2f} m" + (" (collides)" if outcome.collided else "")


class QuizClass:
    """Every person's book on one server; a book outlives its tab (a reload keeps the score)."""

    def __init__(self):
        self._books: dict[str, QuizBook] = {}
        self._lock = threading.Lock()

    def book(self, participant: str) -> QuizBook:
        with self._lock:
            return self._books.setdefault(participant, QuizBook())

    def retire(self, participant: str) -> None:
        """A person's session ended: their score stays in the class summary, their rounds'
        images and proposals go (a freed per-client session kept them for the server's life)."""
        with self._lock:
            book = self._books.get(participant)
            if book is not None:
                book.rounds = [replace(r, image=np.zeros((0, 0, 3), np.uint8), prompt="", proposal=None)
                               for r in book.rounds]

    def class_summary(self) -> list[Score]:
        """Each person's score from their own book, best first; then the model's, pooled over
        every person's rounds (its choice on each of the views they were shown)."""
        with self._lock:
            books = dict(self._books)
        people = sorted((book.score(who) for who, book in books.items()),
                        key=lambda s: (-s.best, -s.answered, s.participant))
        # Only rounds their person answered: an open round must not credit the model first.
        scored = [r for who, book in books.items() for r in book.rounds
                  if r.outcomes and book.answered(who, r.number) is not None]
        model = Score("the model", len(scored), sum(r.model_choice in r.best for r in scored), len(scored))
        return [*people, model]


@dataclass(frozen=True)
class QuizSeat:
    """Where one console's quiz keeps its answers: the server's class, and who this is."""

    klass: QuizClass
    participant: str
    per_person: bool  # False: the shared console, one participant for every tab
