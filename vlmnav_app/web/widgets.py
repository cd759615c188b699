"""Widgets every front end draws alike: code text wrapped to the left panel's width, one step's
exchange with the VLM (its prompt and raw answer, folded), and the labels of the choice buttons
(the console's override, a study's choice)."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from typing import Sequence

from .safe_text import add_markdown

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
