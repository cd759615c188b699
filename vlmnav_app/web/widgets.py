"""Widgets every front end draws alike: code text wrapped to the left panel's width, one step's
exchange with the VLM (its prompt and raw answer, folded), the labels of the choice buttons
(the console's override, a study's choice) and the success-region line (the console's status,
a study's distance view)."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from typing import Sequence

from . import safe_text
from .safe_text import Markdown, add_markdown, markdown
from .view_state import ViewState

# Prompt and answer code blocks do not wrap in viser (a <pre>): the console wraps them at this many
# characters, about the left panel's width, so a class can read a whole prompt.
CODE_WRAP_CHARS = 60


@dataclass
class ChoiceOptions:
    """The override buttons' labels: the number, plus a mark on the VLM's suggestion."""

    @staticmethod
    def labels(numbers: Sequence[int], vlm_choice: int | None) -> tuple[str, ...]:
        if not numbers:
            return ("-",)
        return tuple(f"{n} (VLM)" if n == vlm_choice else str(n) for n in numbers)

    @staticmethod
    def parse(label: str) -> int | None:
        head = label.split(" ", 1)[0]
        return int(head) if head.isdigit() else None


def wrap_lines(text: str, width: int = CODE_WRAP_CHARS) -> str:
    """Each line wrapped at `width` (long words broken too); blank lines kept."""
    return "\n".join("\n".join(textwrap.wrap(line, width, break_long_words=True, replace_whitespace=False)) or ""
                     for line in text.split("\n"))


def add_exchange_folders(gui):
    """The prompt sent to the VLM (folded) and its raw answer (open): the console's Pipeline
    tab and the replay show one step's exchange the same way."""
    with gui.add_folder("Prompt sent to the VLM", expand_by_default=False):
        prompt = add_markdown(gui)
    with gui.add_folder("Raw VLM answer", expand_by_default=True):
        answer = add_markdown(gui)
    return prompt, answer


def success_region_markdown(view: ViewState, can_stop: bool = True) -> Markdown:
    """What success needs, in the words a person stopping by hand can act on: the success region
    is the floor within `success_distance` of the object from which it is in view, so the
    distance that matters is the one to the region, and the object's own distance is shown beside.
    `can_stop=False`: the page has no Stop here (a study's), so the line does not offer it."""
    if view.distance_to_goal is None and view.in_region is None:
        return markdown("Success region: **n/a** (goal not located)")
    rule = markdown("within {d} m of the object and in view", d=f"{view.success_distance:g}")
    to_object = markdown(" · object **{d} m** away", d=f"{view.distance_to_object:.2f}") \
        if view.distance_to_object is not None else safe_text.EMPTY
    hint = can_stop and view.status != "stopped"
    if view.in_region:
        where = markdown("**inside**: Stop here (K) ends with success") if hint else markdown("**inside**")
    else:
        to_go = "unreachable" if view.distance_to_goal is None else f"{view.distance_to_goal:.2f} m to walk"
        where = markdown("**outside** ({to_go}; Stop here (K) now fails)", to_go=to_go) if hint \
            else markdown("**outside** ({to_go})", to_go=to_go)
    return markdown("Success region ({rule}): {where}{to_object}", rule=rule, where=where, to_object=to_object)
