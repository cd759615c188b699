"""Property-based tests (hypothesis) of the answer parser and the scene loader.

Parser: it never raises; it calls an answer valid only when the number is among the valid ones;
and wherever a well-formed answer for a valid number is the last one in a text, it finds that
number. Scene loader: on arbitrary JSON values and on mutated valid scenes, it returns a Scene or
raises SceneError with a one-line message - nothing else, not even a numpy overflow warning.

Bounded: a fixed number of examples each, derandomized (the same examples on every run, so CI
does not flake), no example database written. No deadlines: timings never gate a test here (the
parser's bounded work on 100 KB answers is shown by the fault tests finishing, not by a clock).
"""

from __future__ import annotations

import ast
import copy
import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.scenes.helpers import two_rooms
from vlmnav_app.errors import SceneError
from vlmnav_app.method.parsing import parse_action, parse_labels, parse_stop
from vlmnav_app.scenes.loader import loads_scene
from vlmnav_app.scenes.schema import Scene

PARSER = settings(max_examples=300, deadline=None, derandomize=True, database=None)
LOADER = settings(
    max_examples=120, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow]
)

# Text as models produce it, and worse: any code point but surrogates (which cannot reach us from
# JSON as str pairs anyway), weighted toward the characters answers are made of.
ANSWER_CHARS = st.sampled_from(list("{}[]()'\"`:=,. \n*_-+0123456789eExaction done ACTION Done yes no"))
ANY_TEXT = st.text(st.one_of(ANSWER_CHARS, st.characters(blacklist_categories=("Cs",))), max_size=300)
# Text that cannot start or end an answer of its own: no braces, digits, ':' or '='.
PLAIN_TEXT = st.text(
    st.characters(blacklist_categories=("Cs", "Nd"), blacklist_characters="{}[]:=0123456789"), max_size=200
)
VALID_SETS = st.sets(st.integers(0, 12), min_size=1, max_size=8).map(sorted)

DICT_FORMS = (
    "{{'action': {n}}}",
    '{{"action": {n}}}',
    "```json\n{{\"action\": {n}}}\n```",
    "{{'action': '{n}'}}",
    "{{'Action': {n}, 'reason': 'the sofa is that way'}}",
    "{{ 'action' : {n} }}",
)
KEY_VALUE_FORMS = ("Action: {n}", "action = {n}", "**Action**: {n}", "ACTION: {n}")


@PARSER
@given(text=ANY_TEXT, valid=VALID_SETS)
def test_parser_never_raises_and_only_accepts_valid_numbers(text, valid):
    result = parse_action(text, valid)
    if result.valid:
        assert isinstance(result.value, int) and result.value in valid
    else:
        assert result.reason and result.kind in ("empty", "no_answer", "out_of_range")
    assert isinstance(result.to_json(), dict)


@PARSER
@given(before=ANY_TEXT, after=PLAIN_TEXT, valid=VALID_SETS, data=st.data())
def test_the_last_well_formed_dict_answer_is_found(before, after, valid, data):
    number = data.draw(st.sampled_from(valid))
    form = data.draw(st.sampled_from(DICT_FORMS))
    # `before` may hold anything, even other answers: the last well-formed one decides.
    text = before + "\n" + form.format(n=number) + after
    result = parse_action(text, valid)
    assert result.valid and result.value == number, (text, result)


@PARSER
@given(before=PLAIN_TEXT, after=PLAIN_TEXT, valid=VALID_SETS, data=st.data())
def test_a_key_value_answer_is_found_without_a_dict(before, after, valid, data):
    number = data.draw(st.sampled_from(valid))
    form = data.draw(st.sampled_from(KEY_VALUE_FORMS))
    text = before + " " + form.format(n=number) + " " + after
    result = parse_action(text, valid)
    assert result.valid and result.value == number, (text, result)


@PARSER
@given(before=ANY_TEXT, after=PLAIN_TEXT, valid=VALID_SETS, number=st.integers(-10**6, 10**6))
def test_a_number_outside_the_valid_ones_is_never_valid(before, after, valid, number):
    text = before + "\n{'action': %d}" % number + after
    result = parse_action(text, valid)
    assert result.valid == (number in valid), (text, result)
    if number not in valid:
        assert result.kind == "out_of_range" and result.value == number


NUMBER_LITERALS = st.one_of(
    st.integers(-100, 100).map(str),
    st.floats(allow_nan=False, allow_infinity=False, width=32).map(repr),
    st.builds("{}e{}".format, st.integers(0, 20), st.integers(-3, 400)),
    st.integers(0, 300).map(hex),
    st.integers(0, 300).map(oct),
)


@PARSER
@given(literal=NUMBER_LITERALS, dict_form=st.booleans(), valid=VALID_SETS)
def test_a_number_is_read_by_its_whole_value_or_not_at_all(literal, dict_form, valid):
    """'1e309' is not action 1, '0x10' is not action 0: whatever is accepted equals the value."""
    text = ("I choose {'action': %s}" if dict_form else "I choose Action: %s") % literal
    result = parse_action(text, valid)
    if result.valid:
        assert result.value == ast.literal_eval(literal), (text, result)


@PARSER
@given(text=ANY_TEXT)
def test_stop_parser_never_raises(text):
    result = parse_stop(text)
    assert (result.valid and isinstance(result.value, bool)) or (not result.valid and result.reason)


@PARSER
@given(text=ANY_TEXT, valid=VALID_SETS, k=st.integers(1, 4))
def test_label_parser_keeps_only_valid_distinct_labels(text, valid, k):
    result = parse_labels(text, valid, k)
    if result.valid:
        labels = result.value
        assert 1 <= len(labels) <= k and len(set(labels)) == len(labels) and set(labels) <= set(valid)


# ---------------------------------------------------------------------------- scene loader

JSON_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20),
)
JSON_VALUES = st.recursive(
    JSON_SCALARS,
    lambda children: st.one_of(st.lists(children, max_size=4), st.dictionaries(st.text(max_size=8), children, max_size=4)),
    max_leaves=20,
)
SCENE_KEYS = st.sampled_from(["version", "name", "description", "rooms", "walls", "objects"])
SCENE_LIKE = st.fixed_dictionaries({}, optional={"rooms": JSON_VALUES, "walls": JSON_VALUES, "objects": JSON_VALUES,
                                                 "name": JSON_VALUES, "version": JSON_VALUES})


def assert_scene_or_scene_error(value) -> None:
    text = json.dumps(value)  # NaN and Infinity become the literals json.loads accepts
    try:
        scene = loads_scene(text, source="generated.json")
    except SceneError as error:
        message = str(error)
        assert "\n" not in message and message.startswith("generated.json: "), message
        return
    assert isinstance(scene, Scene)


@pytest.mark.filterwarnings("error::RuntimeWarning")  # an overflow warning is an unhandled case too
@LOADER
@given(value=st.one_of(JSON_VALUES, SCENE_LIKE))
def test_loader_on_arbitrary_json_returns_a_scene_or_one_scene_error(value):
    assert_scene_or_scene_error(value)


def _paths(tree, prefix=()):
    """Every path (tuple of keys / indices) in a JSON tree, the root excluded."""
    items = tree.items() if isinstance(tree, dict) else enumerate(tree) if isinstance(tree, list) else ()
    for key, child in items:
        yield prefix + (key,)
        yield from _paths(child, prefix + (key,))


BASE_SCENE = two_rooms()
BASE_PATHS = list(_paths(BASE_SCENE))
MUTATIONS = st.sampled_from(["replace", "delete", "add-field", "scale"])


def _mutate(scene: dict, path: tuple, how: str, value, factor: float) -> None:
    parent = scene
    for key in path[:-1]:
        parent = parent[key]
    key = path[-1]
    if how == "replace":
        parent[key] = value
    elif how == "delete":
        del parent[key]
    elif how == "add-field" and isinstance(parent, dict):
        parent["extra_" + str(key)] = value
    elif how == "scale" and isinstance(parent[key], (int, float)) and not isinstance(parent[key], bool):
        parent[key] = parent[key] * factor


@pytest.mark.filterwarnings("error::RuntimeWarning")
@LOADER
@given(
    mutations=st.lists(st.tuples(st.sampled_from(BASE_PATHS), MUTATIONS, JSON_VALUES), min_size=1, max_size=3),
    factor=st.sampled_from([-1.0, 0.0, 1e-9, 0.5, 2.0, 1e6, 1e300, math.inf, math.nan]),
)
def test_loader_on_mutated_valid_scenes_returns_a_scene_or_one_scene_error(mutations, factor):
    scene = copy.deepcopy(BASE_SCENE)
    for path, how, value in mutations:
        try:
            _mutate(scene, path, how, value, factor)
        except (KeyError, IndexError, TypeError):
            pass  # an earlier mutation removed or retyped this path
    assert_scene_or_scene_error(scene)


def test_the_unmutated_base_scene_loads():
    """The mutation test is only meaningful if its starting point is valid."""
    assert isinstance(loads_scene(json.dumps(BASE_SCENE), source="base.json"), Scene)
