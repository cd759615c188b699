"""file_schema.schema_error: msgspec's errors said as one line naming the key by its path, read
from the schema the file was decoded into (a schema of its own here, not the study file's)."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec
import pytest
from msgspec import Meta, Struct

from vlmnav_app.file_schema import Located, locate, schema_error


class Room(Struct, forbid_unknown_fields=True):
    name: Annotated[str, Meta(max_length=8)]
    doors: Annotated[int, Meta(ge=0, le=4)] = 1
    kind: Literal["kitchen", "bath"] = "kitchen"
    code: Annotated[str, Meta(pattern=r"\A[a-z]+\Z", description="lower-case letters")] = "a"


class House(Struct, forbid_unknown_fields=True):
    rooms: list[Room]
    lit: bool = True


def message(data: object) -> str:
    with pytest.raises(msgspec.ValidationError) as caught:
        msgspec.convert(data, House)
    return str(schema_error(caught.value, House, "house.toml"))


@pytest.mark.parametrize("data, expected", [
    ({"rooms": [{"name": "a", "doors": 9}]}, "house.toml: rooms[0]: doors must be a whole number from 0 to 4"),
    ({"rooms": [{"name": "a"}, {"name": "b", "doors": True}]},
     "house.toml: rooms[1]: doors must be a whole number from 0 to 4"),
    ({"rooms": [{"name": "a", "kind": "attic"}]}, "house.toml: rooms[0]: kind must be one of bath, kitchen"),
    ({"rooms": [{"name": "much too long"}]}, "house.toml: rooms[0]: name is longer than 8 characters"),
    ({"rooms": [{"name": 3}]}, "house.toml: rooms[0]: name must be a string"),
    ({"rooms": [{"name": "a", "code": "A1"}]}, "house.toml: rooms[0]: code must be lower-case letters"),
    ({"rooms": [{"name": "a", "window": 1}]},
     "house.toml: rooms[0]: unknown key 'window' (allowed: code, doors, kind, name)"),
    ({"rooms": [{"doors": 1}]}, "house.toml: rooms[0]: name must be a non-empty string"),  # left out
    ({"rooms": [], "lit": "yes"}, "house.toml: lit must be true or false"),
    ({"rooms": ["kitchen"]}, "house.toml: rooms[0]: must be a table"),
    ({"rooms": {"name": "a"}}, "house.toml: rooms must be a list of tables ([[rooms]])"),
    ({}, "house.toml: rooms must be a list of tables ([[rooms]])"),
])
def test_each_error_is_one_line_naming_its_key(data, expected):
    assert message(data) == expected


def test_a_key_with_a_newline_stays_on_one_line():
    assert "\n" not in message({"rooms": [], "a\nb": 1})


class Lamp(Struct, forbid_unknown_fields=True):
    watts: Annotated[int, Meta(ge=1, le=100)]


class Hall(Struct, forbid_unknown_fields=True):
    rooms: list[Room]
    lamp: Lamp


def located(data: object) -> Located:
    with pytest.raises(msgspec.ValidationError) as caught:
        msgspec.convert(data, Hall)
    return locate(caught.value, Hall)


@pytest.mark.parametrize("data, dotted, table, key", [
    ({"rooms": [{"name": "a", "doors": 9}], "lamp": {"watts": 5}}, "rooms[0].doors", Room, "doors"),
    ({"rooms": [], "lamp": {"watts": 500}}, "lamp.watts", Lamp, "watts"),  # a table that is a key's value
    ({"rooms": [], "lamp": {}}, "lamp.watts", Lamp, "watts"),  # missing: the path names the key
    ({"rooms": [], "lamp": {"watts": 5, "x": 1}}, "lamp", Lamp, None),  # unknown: the table's keys are meant
    ({"rooms": [3], "lamp": {"watts": 5}}, "rooms[0]", Room, None),
    ({"rooms": []}, "lamp", Hall, "lamp"),
])
def test_locate_gives_the_dotted_path_the_table_and_the_key(data, dotted, table, key):
    at = located(data)
    assert (at.dotted, at.table.cls, at.key) == (dotted, table, key)


def test_a_table_that_is_a_keys_value_is_named_in_the_place():
    with pytest.raises(msgspec.ValidationError) as caught:
        msgspec.convert({"rooms": [], "lamp": {"watts": 0}}, Hall)
    assert str(schema_error(caught.value, Hall, "hall.toml")) == "hall.toml: lamp: watts must be a whole number from 1 to 100"


class Porch(Struct, forbid_unknown_fields=True):
    lamp: Lamp | None = None  # null: no lamp


@pytest.mark.parametrize("data, dotted, key", [
    ({"lamp": {"watts": 500}}, "lamp.watts", "watts"),
    ({"lamp": {}}, "lamp.watts", "watts"),
    ({"lamp": {"watts": 5, "x": 1}}, "lamp", None),
])
def test_a_table_that_may_be_null_is_still_a_table(data, dotted, key):
    with pytest.raises(msgspec.ValidationError) as caught:
        msgspec.convert(data, Porch)
    at = locate(caught.value, Porch)
    assert (at.dotted, at.table.cls, at.key) == (dotted, Lamp, key)
