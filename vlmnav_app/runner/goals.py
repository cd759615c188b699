"""Turn what a user typed after --goal into a `Goal`.

- A known category ("sofa", "tv", "coffee table", "plants") -> an object goal: any instance of it
  counts. The scene must hold at least one.
- Anything else is a description ("the blue chair by the table") -> a description goal. Its
  ground truth (the instance the oracle and the evaluation aim at): the first category the text
  names is the target's ("chair": "by the table" names a neighbour), when the scene has one;
  among those instances (or all, when the text names no category), the one whose own description
  shares the most words with the text, filler words ("the", "next", "to") dropped. Words of the
  description's first clause (up to the first comma: "A blue chair in the middle of the
  kitchen") count twice - they describe the object itself; the rest names its neighbours.
  Ties go to the object listed first in the scene file. No shared word at all is an error: nothing to aim at.
The text shown to a VLM is always what the user typed.
"""

from __future__ import annotations

import re

from ..errors import UserError
from ..scenes.categories import CATEGORIES
from ..scenes.schema import ObjectInstance, Scene
from ..types import Goal

FILLER = frozenset(
    "a an the to of in on at by near next beside with and or is it its go find please my that this "
    "there where which one room".split()
)


def _words(text: str) -> list[str]:
    return re.findall(r"[a-z0-9]+", text.lower())


def _singular(word: str) -> str:
    return word[:-1] if len(word) >= 3 and word.endswith("s") and not word.endswith("ss") else word


def category_of(text: str) -> str | None:
    """The category a bare name refers to ("TVs" -> "tv", "coffee table" -> "coffee_table")."""
    phrase = " ".join(_singular(w) for w in _words(text))
    for name, category in CATEGORIES.items():
        names = {name.replace("_", " "), " ".join(_singular(w) for w in _words(category.noun))}
        if phrase in names:
            return name
    return None


def resolve_goal(scene: Scene, text: str) -> Goal:
    text = " ".join(text.split())
    if not text:
        raise UserError("--goal is empty: give a category (e.g. sofa) or a description")
    category = category_of(text)
    if category is not None:
        if not any(obj.category == category for obj in scene.objects):
            present = ", ".join(sorted({obj.category for obj in scene.objects}))
            raise UserError(f"scene {scene.name!r} has no {category}; it has: {present}")
        return Goal(kind="object", text=CATEGORIES[category].noun, category=category)
    target = best_match(scene, text)
    return Goal(kind="description", text=text, category=target.category, instance_id=target.id)


def first_named_category(text: str, present: set[str]) -> str | None:
    """The category of `present` that the text names first ("coffee table" before "table")."""
    words = [_singular(w) for w in _words(text)]
    best: tuple[int, int, str] | None = None
    for name in present:
        known = CATEGORIES.get(name)
        for phrase in {name.replace("_", " "), known.noun if known else name}:
            tokens = [_singular(w) for w in _words(phrase)]
            for start in range(len(words) - len(tokens) + 1):
                if words[start : start + len(tokens)] == tokens:
                    key = (start, -len(tokens), name)
                    best = key if best is None or key < best else best
                    break
    return best[2] if best else None


def best_match(scene: Scene, text: str) -> ObjectInstance:
    wanted = {_singular(w) for w in _words(text)} - FILLER
    target = first_named_category(text, {obj.category for obj in scene.objects})
    pool = [obj for obj in scene.objects if target is None or obj.category == target]
    best, best_score = None, 0
    for obj in pool:  # in file order: the first of equal scores wins
        score = _overlap(wanted, obj)
        if score > best_score:
            best, best_score = obj, score
    if best is None:
        raise UserError(
            f"no object in scene {scene.name!r} matches the description {text!r}; "
            "name a category or words from an object's description (vlmnav-app scenes list)"
        )
    return best


def _overlap(wanted: set[str], obj: ObjectInstance) -> int:
    head, _, rest = obj.description.partition(",")
    own = {_singular(w) for w in _words(head)} - FILLER
    around = {_singular(w) for w in _words(rest)} - FILLER - own
    known = CATEGORIES.get(obj.category)
    names = obj.category.replace("_", " ") + " " + (known.noun if known else "")
    category_words = {_singular(w) for w in _words(names)}
    return 2 * len(wanted & own) + len(wanted & around) + 2 * len(wanted & category_words)
