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
