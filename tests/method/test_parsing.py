import time

import pytest

from vlmnav_app.method.parsing import parse_action, parse_labels, parse_stop

VALID = (0, 1, 2, 3)


@pytest.mark.parametrize(
    "text, expected",
    [
        ("{'action': 2}", 2),
        ('{"action": 3}', 3),
        ("{'action': '3'}", 3),
        ('{"action": "1"}', 1),
        ("```json\n{\"action\": 2}\n```", 2),
        ("```python\n{'action': 0}\n```\nThat is my answer.", 0),
        ("I see a hallway. {'action': 1} Trailing notes about why.", 1),
        ("First {'action': 1}, no wait: {'action': 3}", 3),  # the last answer wins
        ("{'reason': 'it's by the door', 'action': 2}", 2),  # apostrophe inside single quotes
        ("{'Action': 2.0}", 2),
        ('{"done": 0, "action": 3}', 3),
        ("Action: 3", 3),
        ("**Action:** 2", 2),
        ("action = 1", 1),
        ("I considered action 2 and action 3.\nFinal answer -> action: 0", 0),
        ("{'action': 9} oops, {'action': 2}", 2),
        ("{'action': 'forward'} then {'action': 1}", 1),
    ],
)
def test_action_forms(text, expected):
    result = parse_action(text, VALID)
    assert result.valid, result.reason
    assert result.value == expected


@pytest.mark.parametrize(
    "text, reason_part",
    [
        ("", "empty"),
        (None, "empty"),
        ("I cannot decide.", "no {'action'"),
        ("{'action': 7}", "not one of the valid actions (0, 1, 2, 3)"),
        ("{'action': -1}", "not one of"),
        ("{'action': 'left'}", "no {'action'"),
        ("{'action': True}", "no {'action'"),
        ("{'action': 1.5}", "no {'action'"),
        ("I would take action 2", "no {'action'"),  # prose without a separator is not an answer
        ("{'action': ３}", "no {'action'"),  # non-ASCII digits are not accepted
    ],
)
def test_action_invalid(text, reason_part):
    result = parse_action(text, VALID)
    assert not result.valid
    assert reason_part in result.reason


def test_last_well_formed_answer_decides_even_if_out_of_range():
    result = parse_action("{'action': 1} ... actually {'action': 5}", VALID)
    assert not result.valid and result.value == 5


def test_without_valid_set_any_integer_is_accepted():
    assert parse_action("{'action': 12}").value == 12


@pytest.mark.parametrize(
    "text",
    [
        "x" * 100_000 + "{'action': 2}",
        "{" * 100_000 + "{'action': 2}",
        "{" + "a" * 100_000 + " 'action': 2}",  # an unclosed giant dict, then text
        "[" * 50_000 + "]" * 50_000 + " Action: 2",
        "\u2603\u00e9\u4e2d\ufffd" * 25_000 + "\n{'action': 2}",
        "action: " * 12_000 + "{'action': 2}",
    ],
)
def test_bounded_work_on_large_answers(text):
    started = time.perf_counter()
    result = parse_action(text, VALID)
    elapsed = time.perf_counter() - started
    assert result.valid and result.value == 2
    assert elapsed < 5.0  # generous: catastrophic backtracking would take minutes


def test_garbage_is_invalid_not_an_exception():
    for text in ["\x00\x01\x02" * 1000, "}{" * 10_000, "{'action': [[[[[[" + "[" * 5000 + "}", "{'action': }"]:
        assert not parse_action(text, VALID).valid


@pytest.mark.parametrize(
    "text, expected",
    [
        ("{'done': 1}", True),
        ('{"done": 0}', False),
        ("{'done': 'yes'}", True),
        ("{'done': 'No'}", False),
        ("{'done': true}", True),
        ('{"done": false}', False),
        ("{'done': True}", True),
        ("I see a sofa right here.\n```json\n{\"done\": 1}\n```", True),
        ("Done: no", False),
    ],
)
def test_stop_answers(text, expected):
    result = parse_stop(text)
    assert result.valid, result.reason
    assert result.value is expected


def test_stop_invalid():
    assert not parse_stop("maybe?").valid
    assert not parse_stop("{'done': 2}").valid
    assert not parse_stop("").valid


def test_pivot_labels():
    result = parse_labels("Best: {'points': [3, 1, 7, 7, 12]}", range(1, 9), k=3)
    assert result.valid and result.value == (3, 1, 7)
    assert "12" in result.reason
    assert parse_labels("{'labels': ['2', '5']}", range(1, 9)).value == (2, 5)
    assert parse_labels("I choose [4, 2]", range(1, 9)).value == (4, 2)
    assert parse_labels("{'points': 6}", range(1, 9)).value == (6,)
    assert not parse_labels("{'points': [10, 11]}", range(1, 9)).valid
    assert not parse_labels("none of them", range(1, 9)).valid


def test_results_serialise():
    assert parse_labels("{'points': [1]}", [1]).to_json()["value"] == [1]
    assert parse_action("{'action': 1}", VALID).to_json() == {
        "valid": True, "value": 1, "reason": "", "source": "dict", "fragment": "{'action': 1}"
    }
