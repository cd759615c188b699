"""Typed goals -> `Goal`: the one goal resolver under every front end (console, `episode`, `eval`).

    resolution = resolve_goal(scene, "the red armchair")
    resolution.goal        # Goal(kind="description", text=..., category="armchair", instance_id="armchair_1")
    resolution.located     # False when no object of the scene fits; `problem` says why

The algorithm (also in scenes/README.md, "Typed goals"):

1. Tidy: whitespace collapsed; empty text, or text over `MAX_GOAL_TEXT` characters, is a
   `UserError`. Words are lower-cased letters and digits, plurals made singular ("couches").
2. Mentions, scanned left to right, longest phrase first: categories (each one's name, noun
   and everyday synonyms from categories.py: "couch" is a sofa, "television" a TV), rooms (the
   scene's room names and ids, every room type's label, ROOM_SYNONYMS) and colours (the
   palette's words; "gray" is "grey"). "kitchen counter" is a category, not a room.
3. A category goal: the text is one category mention and lead-in words ("the", "find") only.
   It is an object goal (any instance counts) when the scene has that category.
4. Otherwise a description. Its first category mention is the object sought (the target); any
   later one is a neighbour ("the chair next to the white table"). The words before the first
   neighbour marker ("next to", "near", "by", ...) or the next category mention are said of
   the target itself ("the plant in a blue pot"). Candidates: the scene's instances of the
   target category, each scored by what the text says about it:
   - a colour said of the target must be its colour (its palette word; "grey" also fits
     "light grey"), else it is out; "green" said of a plant without "pot" names no colour;
   - a named room must be its room (by name, id or type: both "small bedroom" and "main
     bedroom" are bedrooms), else it is out;
   - +2 for the colour, +2 for the room, +1 per neighbour that stands within
     `describe.NEAR_DISTANCE_M` of it in its room (of that category, and colour when said),
     +1 per other word said of the target that its own description's first clause uses
     ("double", "tall", "corner").
   The highest score wins; equal scores go to the object listed first in the scene file.
5. A text that names no category: every object is a candidate, scored the same way, but only
   when each of its words is a colour, a room or a word of some object's description, and
   something fits ("the red one in the kitchen"); "a spaceship" matches nothing.
6. Nothing fits: the goal stays an unlocated description (a VLM can still look for it; no
   distance or success can be measured) and `problem` says why in one line. The console shows
   that before the episode runs and offers the scene's objects (`object_choices`); `episode`
   and `eval` refuse it.
The text shown to a VLM is always what was typed (an object goal: the category).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache

from ..errors import UserError
from ..types import Goal
from .categories import CATEGORIES, ROOM_LABELS, ROOM_SYNONYMS, room_label
from .colors import PALETTE, color_name
from .describe import NEAR_DISTANCE_M, neighbours, object_name
from .schema import ObjectInstance, Room, Scene

MAX_GOAL_TEXT = 300
LEAD_IN = frozenset("a an the any some find go to get me my please look for navigate one".split())
FILLER = LEAD_IN | frozenset(
    "of in on at by with and or is it its that this there where which room up "
    "next near beside close opposite facing behind".split()
)
NEIGHBOUR_MARKERS = frozenset("next near nearby beside by close opposite facing behind between".split())
COLOR_SYNONYMS = {"gray": "grey", "light gray": "light grey", "dark gray": "dark grey"}
_NO_PLURAL = frozenset("this is its was has glass across bus".split())


@dataclass(frozen=True)
class Resolution:
    """What a typed goal resolves to in one scene."""

    goal: Goal
    problem: str = ""  # why no object of the scene was located; "" when one was

    @property
    def located(self) -> bool:
        return not self.problem

    def located_goal(self) -> Goal:
        """The goal, or a one-line UserError when it locates nothing (for `episode`, `eval`)."""
        if self.problem:
            raise UserError(f"{self.problem}; name a category or words from an object's description "
                            "(vlmnav-app scenes list)")
        return self.goal


@dataclass(frozen=True)
class _Mention:
    kind: str  # "category" | "room" | "color"
    value: str  # category name, room phrase or palette word
    start: int
    end: int


def resolve_goal(scene: Scene, text: str) -> Resolution:
    """A typed goal -> an object goal, a located description goal, or an unlocated one."""
    text = " ".join(str(text).split())
    if not text:
        raise UserError("the goal is empty: type a category such as 'sofa', or a description of one object")
    if len(text) > MAX_GOAL_TEXT:
        raise UserError(f"the goal is {len(text)} characters long; keep it under {MAX_GOAL_TEXT}")
    raw = re.findall(r"[a-z0-9]+", text.lower())
    words = [_singular(w) for w in raw]
    mentions = _mentions(words, _room_phrases(scene))
    unlocated = Goal(kind="description", text=text)
    categories = [m for m in mentions if m.kind == "category"]
    present = {obj.category for obj in scene.objects}
    if categories and _only_lead_in(raw, mentions):
        name = categories[0].value
        if name not in present:
            return Resolution(unlocated, _absent(scene, name))
        return Resolution(Goal.of_category(name, text=CATEGORIES[name].noun))
    if categories and categories[0].value not in present:
        return Resolution(unlocated, _absent(scene, categories[0].value))
    best = _best_candidate(scene, raw, words, mentions)
    if best is None:
        return Resolution(unlocated, _nothing_fits(scene, text, categories))
    return Resolution(Goal(kind="description", text=text, category=best.category, instance_id=best.id))


def located_goal(scene: Scene, text: str) -> Goal:
    """For front ends that need ground truth (`episode`, `eval`): the goal, or a UserError."""
    return resolve_goal(scene, text).located_goal()


def goal_instances(scene: Scene, goal: Goal | None) -> list[ObjectInstance]:
    """The one rule of what satisfies a goal, for every front end and the simulator (NavEnv's
    success region and distances): an object goal, every instance of its category (its category,
    or its text when it has none; an instance_id on it changes nothing: any instance counts); a
    description or image goal, the one object its instance_id names. None when nothing does
    (an unlocated goal)."""
    if goal is None:
        return []
    if goal.kind == "object":
        category = goal.category or goal.text
        return [obj for obj in scene.objects if obj.category == category]
    return [obj for obj in scene.objects if goal.instance_id and obj.id == goal.instance_id]


def object_choices(scene: Scene) -> dict[str, ObjectInstance]:
    """One label per object of the scene, for a person to pick a goal from: "grey three-seat
    sofa (living room)", with "#2", "#3" where two objects read the same. No instance id: it is
    ground truth that a user must not see. Labels are outside text: escape them before markdown."""
    rooms = {room.id: room for room in scene.rooms}
    choices: dict[str, ObjectInstance] = {}
    for obj in scene.objects:
        base = label = f"{object_name(obj, scene.objects)} ({_room_words(rooms.get(obj.room))})"
        repeat = 1
        while label in choices:
            repeat += 1
            label = f"{base} #{repeat}"
        choices[label] = obj
    return choices


def example_descriptions(scene: Scene, count: int = 3) -> tuple[str, ...]:
    """A few short descriptions a person could type, "the red armchair in the living room": one
    object per room, in different categories, each one the resolver locates as that very object."""
    rooms = {room.id: room for room in scene.rooms}
    examples: list[str] = []
    used_rooms: set[str] = set()
    used_categories: set[str] = set()
    for obj in scene.objects:
        if len(examples) >= count:
            break
        room = rooms.get(obj.room)
        if room is None or obj.room in used_rooms or obj.category in used_categories:
            continue
        text = f"the {object_name(obj, scene.objects)} in the {_room_words(room)}"
        resolution = resolve_goal(scene, text)
        if resolution.located and resolution.goal.instance_id == obj.id:
            examples.append(text)
            used_rooms.add(obj.room)
            used_categories.add(obj.category)
    return tuple(examples)


def goal_for_object(obj: ObjectInstance) -> Goal:
    """The goal of one picked object: its own description, aimed at it."""
    text = obj.description or obj.category.replace("_", " ")
    return Goal(kind="description", text=text, category=obj.category, instance_id=obj.id)


def image_goal_for_object(image, obj: ObjectInstance) -> Goal:
    """An image goal aimed at the object a person says it shows (an uploaded photo, say): the
    VLM still gets only the image; the object is ground truth for distance and success."""
    return Goal(kind="image", text=obj.category, category=obj.category, instance_id=obj.id, image=image)


# -- words and mentions -----------------------------------------------------------------------


def _singular(word: str) -> str:
    if len(word) < 3 or word in _NO_PLURAL or word.endswith("ss"):
        return word
    if word.endswith(("ches", "shes", "xes")):
        return word[:-2]
    return word[:-1] if word.endswith("s") else word


def _phrase(text: str) -> tuple[str, ...]:
    return tuple(_singular(w) for w in re.findall(r"[a-z0-9]+", text.lower()))


@lru_cache(maxsize=1)
def _fixed_phrases() -> dict[tuple[str, ...], tuple[str, str]]:
    """Category and colour phrases (the same for every scene) -> (kind, value)."""
    phrases: dict[tuple[str, ...], tuple[str, str]] = {}
    for word in PALETTE:
        phrases[_phrase(word)] = ("color", word)
    for word, palette_word in COLOR_SYNONYMS.items():
        phrases[_phrase(word)] = ("color", palette_word)
    for name, category in CATEGORIES.items():
        for spoken in (name.replace("_", " "), category.noun, *category.synonyms):
            phrases[_phrase(spoken)] = ("category", name)
    return phrases


def _room_phrases(scene: Scene) -> dict[tuple[str, ...], tuple[str, str]]:
    spoken = {*ROOM_LABELS.values(), *ROOM_SYNONYMS}
    for room in scene.rooms:
        spoken |= {room.name, room.id.replace("_", " "), room_label(room.type)}
    return {_phrase(s): ("room", " ".join(_phrase(s))) for s in spoken if s}


def _mentions(words: list[str], room_phrases: dict) -> list[_Mention]:
    phrases = {**room_phrases, **_fixed_phrases()}  # a category wins over a room of the same words
    longest = max(len(p) for p in phrases)
    found, i = [], 0
    while i < len(words):
        for length in range(min(longest, len(words) - i), 0, -1):
            hit = phrases.get(tuple(words[i:i + length]))
            if hit is not None:
                found.append(_Mention(hit[0], hit[1], i, i + length))
                i += length
                break
        else:
            i += 1
    return found


def _only_lead_in(raw: list[str], mentions: list[_Mention]) -> bool:
    """One category mention and nothing but lead-in words around it."""
    if len(mentions) != 1 or mentions[0].kind != "category":
        return False
    m = mentions[0]
    return all(w in LEAD_IN for w in raw[:m.start] + raw[m.end:])


# -- scoring ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Wanted:
    """What the text says: about the target itself, its room and its neighbours."""

    category: str | None
    color: str | None
    rooms: tuple[str, ...]
    neighbours: tuple[tuple[str, str | None], ...]  # (category, colour or None)
    words: tuple[str, ...]  # other words said of the target


def _parse(raw: list[str], words: list[str], mentions: list[_Mention]) -> _Wanted:
    categories = [m for m in mentions if m.kind == "category"]
    target = categories[0] if categories else None
    own_end = len(words)
    if target is not None:
        later = [m.start for m in categories[1:]]
        markers = [i for i in range(target.end, len(raw)) if raw[i] in NEIGHBOUR_MARKERS]
        own_end = min([own_end, *later, *markers])
    used = {i for m in mentions for i in range(m.start, m.end)}
    own_colors = [m.value for m in mentions if m.kind == "color" and m.end <= own_end]
    own_words = tuple(words[i] for i in range(own_end) if i not in used and raw[i] not in FILLER)
    color = own_colors[0] if own_colors else None
    if target is not None and target.value == "plant" and color == "green" and "pot" not in own_words:
        color = None  # plants are green: "the green plant" says nothing about its pot
    said: list[tuple[str, str | None]] = []
    previous_end = own_end
    for m in categories[1:]:
        colors = [c.value for c in mentions if c.kind == "color" and previous_end <= c.start < m.start]
        said.append((m.value, colors[-1] if colors else None))
        previous_end = m.end
    rooms = tuple(m.value for m in mentions if m.kind == "room")
    return _Wanted(target.value if target else None, color, rooms, tuple(said), own_words)


def _best_candidate(scene: Scene, raw: list[str], words: list[str], mentions: list[_Mention]) -> ObjectInstance | None:
    wanted = _parse(raw, words, mentions)
    if wanted.category is None and not _all_words_known(scene, wanted.words):
        return None
    rooms = {room.id: room for room in scene.rooms}
    best, best_score = None, -1
    for obj in scene.objects:  # in file order: the first of equal scores wins
        if wanted.category is not None and obj.category != wanted.category:
            continue
        score = _score(scene, obj, rooms.get(obj.room), wanted)
        if score is not None and score > best_score:
            best, best_score = obj, score
    if wanted.category is None and best_score <= 0:
        return None  # a text without a category must say something that fits
    return best


def _score(scene: Scene, obj: ObjectInstance, room: Room | None, wanted: _Wanted) -> int | None:
    """How well `obj` fits; None when the text contradicts it (another colour or room)."""
    score = 0
    if wanted.color is not None:
        if not _color_fits(wanted.color, color_name(obj.color)):
            return None
        score += 2
    for phrase in wanted.rooms:
        if room is None or not _room_fits(phrase, room):
            return None
        score += 2
    around = [other for _, other in neighbours(obj, scene.objects, NEAR_DISTANCE_M)]
    for category, color in wanted.neighbours:
        if any(o.category == category and (color is None or _color_fits(color, color_name(o.color))) for o in around):
            score += 1
    own = set(_phrase(obj.description.partition(",")[0]))
    score += sum(1 for word in wanted.words if word in own)
    return score


def _color_fits(said: str, actual: str) -> bool:
    return said == actual or actual.split()[-1] == said


def _room_fits(phrase: str, room: Room) -> bool:
    names = {" ".join(_phrase(room.name)), " ".join(_phrase(room.id.replace("_", " "))),
             " ".join(_phrase(room_label(room.type)))}
    return phrase in names or ROOM_SYNONYMS.get(phrase) == room.type


def _all_words_known(scene: Scene, said: tuple[str, ...]) -> bool:
    known = {w for obj in scene.objects for w in _phrase(obj.description)}
    return all(word in known for word in said)


# -- messages ---------------------------------------------------------------------------------


def _room_words(room: Room | None) -> str:
    return "" if room is None else (room.name or room_label(room.type))


def _absent(scene: Scene, category: str) -> str:
    present = ", ".join(sorted({obj.category for obj in scene.objects}))
    return f"scene {scene.name!r} has no {CATEGORIES[category].noun}; it has: {present}"


def _nothing_fits(scene: Scene, text: str, categories: list[_Mention]) -> str:
    if not categories:
        return f"no object in scene {scene.name!r} matches {text!r}"
    name = categories[0].value
    rooms = {room.id: room for room in scene.rooms}
    instances = [f"{object_name(o, scene.objects)} ({_room_words(rooms.get(o.room))})"
                 for o in scene.objects if o.category == name]
    return (f"no {CATEGORIES[name].noun} in scene {scene.name!r} fits {text!r}; "
            f"its {CATEGORIES[name].noun}s: {', '.join(instances)}")


def category_of_phrase(text: str) -> str | None:
    """An annotator's raw category ("couch", "tv_monitor", "dining chair") -> one of ours, by the
    resolver's own phrases (names, nouns, synonyms): the whole phrase, else its longest ending
    (English puts the head noun last: a "dining chair" is a chair, a "tv stand" is no TV). None
    when nothing fits: the object stays describable under its raw name."""
    words = _phrase(text)
    phrases = _fixed_phrases()
    for start in range(len(words)):
        found = phrases.get(words[start:])
        if found is not None and found[0] == "category":
            return found[1]
    return None
