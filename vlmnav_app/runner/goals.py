"""Turn what a user typed after --goal into a `Goal`.

- A known category ("sofa", "tv", "coffee table", "plants") -> an object goal: any instance of it
  counts. The scene must hold at least one.
- Anything else is a description ("the red armchair next to the window") -> a description goal.
  Its ground truth (the instance the oracle and the evaluation aim at) is the scene object whose
  own description shares the most words with it (after dropping filler words such as "the",
  "next", "to"); a word naming the object's category counts double, so "the blue bed" picks a bed
  before a blue wardrobe. Ties go to the object listed first in the scene file. No shared word at
  all is an error: nothing to aim at.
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


def best_match(scene: Scene, text: str) -> ObjectInstance:
    wanted = {_singular(w) for w in _words(text)} - FILLER
    best, best_score = None, 0
    for obj in scene.objects:  # in file order: the first of equal scores wins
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
    described = {_singular(w) for w in _words(obj.description)} - FILLER
    known = CATEGORIES.get(obj.category)
    names = obj.category.replace("_", " ") + " " + (known.noun if known else "")
    category_words = {_singular(w) for w in _words(names)}
    return len(wanted & described) + 2 * len(wanted & category_words)
