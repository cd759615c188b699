"""The protocol file: what it accepts, the one-line errors, and the counterbalanced orders."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest

from vlmnav_app.errors import UserError
from vlmnav_app.studies.assignment import williams_design
from vlmnav_app.studies.protocol import load_protocol, parse_protocol

EXAMPLE = Path(__file__).resolve().parents[2] / "studies" / "example.toml"
BLOCK = {"name": "A", "condition": "blind", "episodes": [{"scene": "family_flat", "goal": "sofa"}]}


def test_the_example_protocol_loads_and_every_goal_is_located():
    from vlmnav_app.studies.host import check_protocol

    protocol = load_protocol(EXAMPLE)
    check_protocol(protocol)
    assert [b.condition for b in protocol.blocks] == ["blind", "suggest"] and len(protocol.probes) == 2


@pytest.mark.parametrize("n", range(1, 9))
def test_each_block_takes_each_position_equally_often(n):
    design = williams_design(n)
    assert len(design) == (n if n % 2 == 0 or n == 1 else 2 * n)
    for row in design:
        assert sorted(row) == list(range(n))
    for position in range(n):
        assert Counter(row[position] for row in design) == {block: len(design) // n for block in range(n)}


@pytest.mark.parametrize("n", range(2, 9))
def test_the_design_balances_which_block_follows_which(n):
    """Williams: every ordered pair of different blocks is adjacent equally often across the
    design's sequences (once for even n; twice for odd n, whose design is two squares). The
    cyclic square used for odd n before made only n of the n(n-1) pairs adjacent."""
    pairs = Counter((row[i], row[i + 1]) for row in williams_design(n) for i in range(n - 1))
    every_pair = {(a, b) for a in range(n) for b in range(n) if a != b}
    assert set(pairs) == every_pair
    assert set(pairs.values()) == {1 if n % 2 == 0 else 2}


def test_three_blocks_cycle_through_six_orders():
    blocks = [dict(BLOCK, name=name) for name in "ABC"]
    protocol = parse_protocol({"blocks": blocks})
    orders = ["".join(i.block for i in protocol.items_for(k)) for k in range(7)]
    assert len(set(orders[:6])) == 6 and orders[6] == orders[0]


def test_participants_cycle_through_the_orders():
    protocol = parse_protocol({"blocks": [BLOCK, dict(BLOCK, name="B", condition="suggest")]})
    first, second, third = (protocol.items_for(i) for i in range(3))
    assert [i.block for i in first] == ["A", "B"] and [i.block for i in second] == ["B", "A"]
    assert [i.block for i in third] == ["A", "B"]


@pytest.mark.parametrize("data, words", [
    ({}, "blocks"),
    ({"blocks": [dict(BLOCK, condition="peek")]}, "condition must be one of blind, suggest"),
    ({"blocks": [dict(BLOCK, colour="red")]}, "unknown key 'colour'"),
    ({"blocks": [BLOCK, BLOCK]}, "unique"),
    ({"blocks": [dict(BLOCK, episodes=[{"scene": "x", "goal": "sofa", "start": [1, 2]}])]}, "start must be"),
    ({"blocks": [BLOCK], "completion_code": "<script>"}, "completion_code"),
    ({"blocks": [BLOCK], "decisions_per_episode": 0}, "decisions_per_episode"),
])
def test_a_mistake_is_one_line_naming_the_key(data, words):
    with pytest.raises(UserError) as error:
        parse_protocol(data)
    assert words in str(error.value) and "\n" not in str(error.value)


def test_a_goal_the_scene_lacks_is_refused_before_anyone_connects():
    from vlmnav_app.studies.host import check_protocol

    protocol = parse_protocol({"blocks": [dict(BLOCK, episodes=[{"scene": "family_flat", "goal": "piano"}])]})
    with pytest.raises(UserError, match="not located"):
        check_protocol(protocol)


EPISODE = {"scene": "family_flat", "goal": "sofa"}


def with_episode(**fields) -> dict:
    return {"blocks": [dict(BLOCK, episodes=[dict(EPISODE, **fields)])]}


@pytest.mark.parametrize("data, message", [
    # a wrong type
    ({"blocks": [dict(BLOCK, reveal="yes")]}, "study: blocks[0]: reveal must be true or false"),
    ({"blocks": [BLOCK], "probes": [EPISODE], "repeat_probes": 1}, "study: repeat_probes must be true or false"),
    (with_episode(seed=True), "study: blocks[0].episodes[0]: seed must be a whole number from 0 to 2147483647"),
    (with_episode(seed=3.0), "study: blocks[0].episodes[0]: seed must be a whole number from 0 to 2147483647"),
    ({"blocks": [BLOCK], "probes": [dict(EPISODE, goal=3)]}, "study: probes[0]: goal must be a"),
    ({"blocks": "A"}, "study: blocks must be a list of tables ([[blocks]])"),
    ({"blocks": [dict(BLOCK, episodes=[7])]}, "study: blocks[0].episodes[0]: must be a table"),
    ({"blocks": [BLOCK, 7]}, "study: blocks[1]: must be a table"),
    (with_episode(start=[True, 0, 0]), "study: blocks[0].episodes[0]: start must be [x, y, yaw_degrees]"),
    (with_episode(start=["1", 0, 0]), "study: blocks[0].episodes[0]: start must be [x, y, yaw_degrees]"),
    # out of range
    ({"blocks": [BLOCK], "decisions_per_episode": 101}, "study: decisions_per_episode must be a whole number from 1 to 100"),
    (with_episode(seed=-1), "study: blocks[0].episodes[0]: seed must be a whole number from 0 to 2147483647"),
    (with_episode(seed=2**31), "study: blocks[0].episodes[0]: seed must be a whole number from 0 to 2147483647"),
    (with_episode(start=[float("nan"), 0, 0]), "study: blocks[0].episodes[0]: start must be [x, y, yaw_degrees]"),
    (with_episode(start=[0, float("inf"), 0]), "study: blocks[0].episodes[0]: start must be [x, y, yaw_degrees]"),
    # an unknown key, at each depth
    ({"blocks": [BLOCK], "colour": "red"}, "study: unknown key 'colour' (allowed: "),
    ({"blocks": [BLOCK, dict(BLOCK, name="B", episodes=[dict(EPISODE, foo=1)])]},
     "study: blocks[1].episodes[0]: unknown key 'foo' (allowed: goal, scene, seed, start)"),
    ({"blocks": [BLOCK], "probes": [dict(EPISODE, foo=1)]}, "study: probes[0]: unknown key 'foo'"),
    ({"blocks": [dict(BLOCK, **{"a\nb": 1})]}, "study: blocks[0]: unknown key 'a\\nb'"),
    # a value not among those allowed
    ({"blocks": [dict(BLOCK, condition="peek")]}, "study: blocks[0]: condition must be one of blind, suggest"),
    ({"blocks": [dict(BLOCK, show=["map", "x-ray"])]}, "study: blocks[0]: show must be a list of "),
    # text too long, blank, or not of the name's characters; a key left out
    ({"blocks": [BLOCK], "title": "x" * 201}, "study: title is longer than 200 characters"),
    ({"blocks": [BLOCK], "instructions": "x" * 4001}, "study: instructions is longer than 4000 characters"),
    (with_episode(goal="x" * 201), "study: blocks[0].episodes[0]: goal is longer than 200 characters"),
    ({"blocks": [BLOCK], "method": "  "}, "study: method must be a non-empty string"),
    ({"blocks": [BLOCK], "model": "  "}, "study: model must be a non-empty string"),
    ({"blocks": [dict(BLOCK, name="a b")]}, "study: blocks[0]: name must be 1-32 characters of A-Z a-z 0-9 _ -"),
    ({"blocks": [BLOCK], "completion_code": "A B"}, "study: completion_code must be 1-32 characters of A-Z a-z 0-9 _ -"),
    ({"blocks": [dict(BLOCK, episodes=[{"goal": "sofa"}])]}, "study: blocks[0].episodes[0]: scene must be a non-empty string"),
])
def test_each_kind_of_bad_value_is_one_line_naming_its_path(data, message):
    with pytest.raises(UserError) as error:
        parse_protocol(data)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_values_keep_their_types_and_text_is_stripped_as_before():
    protocol = parse_protocol({
        "title": "  T  ", "instructions": "  kept as written  ", "completion_code": " DONE-1 ", "model": "",
        "blocks": [dict(BLOCK, reveal=False, show=["map"], episodes=[dict(EPISODE, scene=" family_flat ", start=[1, 2, 90])])],
    })
    assert (protocol.title, protocol.instructions) == ("T", "  kept as written  ")
    assert protocol.completion_code == "DONE-1" and protocol.model is None
    assert protocol.decisions_per_episode == 5 and protocol.repeat_probes is False and protocol.probes == ()
    block = protocol.blocks[0]
    assert block.reveal is False and block.show == frozenset({"map"}) and block.condition == "blind"
    episode = block.episodes[0]
    assert episode.scene == "family_flat" and episode.seed == 0
    assert episode.start == (1.0, 2.0, 90.0) and all(type(v) is float for v in episode.start)  # ints given
    assert parse_protocol({"blocks": [BLOCK], "completion_code": "  "}).completion_code == ""  # a random code each



@pytest.mark.parametrize("data, message", [
    ({"blocks": [BLOCK], "completion_code": 12345}, "study: completion_code must be a string"),
    ({"blocks": [BLOCK], "model": False}, "study: model must be a string"),
])
def test_values_read_loosely_before_are_refused(data, message):
    """Before the schema, a completion_code was str()-ed (12345 became "12345", true "True") and
    any false-ish model (false, 0) meant none: now each must be a string, as docs/STUDIES.md says."""
    with pytest.raises(UserError) as error:
        parse_protocol(data)
    assert message in str(error.value) and "\n" not in str(error.value)
