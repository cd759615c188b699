"""msgspec's validation errors in a file's own words: one line naming the key by its path.

A file that comes from outside (a study protocol, studies/protocol.py) is decoded into msgspec
structs in one `msgspec.convert`; what it gets wrong is a `msgspec.ValidationError` such as
"Expected `int` >= 1 - at `$.blocks[0].max_steps`". `schema_error` reads the schema the value was
decoded into and says it as the product says every file error: `study.toml: blocks[0]: max_steps
must be a whole number from 1 to 500`. A `Meta(description=...)` says what a value must be where
its type does not (a pattern's words, say).

`locate` is the part that reads the place: the key by its path in the file (`Located.path`, and
`dotted` for it as one field name, `episodes[2].goals[4].image`), the innermost table and the key
in it. A reader whose errors have words of their own (evaluation/episode_io.py, `FILE: FIELD:
PROBLEM`) says the problem itself from there.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, cast

import msgspec
from msgspec.inspect import BoolType, IntType, LiteralType, Metadata, StrType, StructType, type_info

from .errors import UserError

STEP = re.compile(r"\.(\w+)|\[(\d+)\]")  # in msgspec's path: `$.blocks[0].episodes[1].seed`
UNKNOWN, MISSING = "Object contains unknown field `", "Object missing required field `"


def schema_error(error: msgspec.ValidationError, schema: type, where: str) -> UserError:
    """One line naming the key by its path in the file (`where`, the file's name, first):
    msgspec's "Expected `int` >= 1 - at `$.blocks[0].max_steps`", from a `schema` (a Struct) whose
    max_steps is `Annotated[int, Meta(ge=1, le=500)]`, is "study.toml: blocks[0]: max_steps must be a
    whole number from 1 to 500"."""
    at = locate(error, schema)
    text, table, key = at.text, at.table, at.key
    place = ": ".join([where, ".".join(at.tables)]) if at.tables else where
    if text.startswith(UNKNOWN):  # the key as repr() writes it: a TOML key may hold a newline
        allowed = ", ".join(sorted(f.name for f in table.fields))
        return UserError(f"{place}: unknown key {text[len(UNKNOWN):-1]!r} (allowed: {allowed})")
    if key is None:
        return UserError(f"{place}: must be a table")
    return UserError(f"{place}: {key} {_wording(*key_type(table, key), key, text)}")


@dataclass(frozen=True)
class Located:
    """Where in the file a msgspec error is, read against the schema the file was decoded into."""

    text: str  # msgspec's words without the path: "Expected `float`, got `str`"
    path: tuple[str | int, ...]  # keys and list indexes from the top: ("episodes", 0, "start", "x")
    table: StructType  # the innermost table on the path (a Struct of the schema)
    key: str | None  # the key in it the error is about (a missing key's name); None: the table itself
    tables: tuple[str, ...]  # the tables on the path, as schema_error names them: blocks[1], episodes[0]

    def value_in(self, data: Any) -> Any:
        """The value the error is about, found in the decoded file `data` by the path."""
        for step in self.path:
            data = data[step]
        return data

    @property
    def dotted(self) -> str:
        """The path as one field name: `episodes[2].goals[4].image` ("" for the top level)."""
        return "".join(f"[{step}]" if isinstance(step, int) else f".{step}" for step in self.path).lstrip(".")


def locate(error: msgspec.ValidationError, schema: type) -> Located:
    """msgspec's error split into its words and its place: the path, the table and the key."""
    text, found, at = str(error).rpartition(" - at `")
    if not found:  # every error of msgspec.convert has its path; should one not, it is the file's
        text, at = at, ""
    table, key = cast(StructType, type_info(schema)), None  # the innermost table on the path, and the key in it
    tables: list[str] = []
    path: list[str | int] = []
    for name, index in STEP.findall(at):
        if name:
            if (inner := table_of(key_type(table, key)[0]) if key else None) is not None:
                tables.append(cast(str, key))  # into a table that is a key's value (a pose)
                table = inner
            key = name
            path.append(name)
        else:
            if isinstance(item := getattr(key_type(table, key)[0], "item_type", None), StructType):
                tables.append(f"{key}[{index}]")  # into one table of a list of tables
                table, key = item, None
            # else an element of a list of values (show, episode_ids, start): the key's value is wrong
            path.append(int(index))
    about_table = text.startswith((UNKNOWN, MISSING))  # the error is about the table at the path's end
    if about_table and key and (inner := table_of(key_type(table, key)[0])) is not None:
        tables.append(key)  # a table that is a key's value: its own keys are the ones meant
        table, key = inner, None
    if text.startswith(MISSING):
        key = text[len(MISSING):-1]
        path.append(key)
    return Located(text, tuple(path), table, key, tuple(tables))


def table_of(info: Any) -> StructType | None:
    """The table a key's value is: its Struct, also where null is allowed instead (`Table | None`)."""
    if isinstance(info, StructType):
        return info
    tables = [option for option in getattr(info, "types", ()) if isinstance(option, StructType)]
    return tables[0] if len(tables) == 1 else None


def key_type(table: StructType, key: str | None) -> tuple[Any, str | None]:
    """The key's type in the table's schema and its Meta description, if any."""
    info = next(f.type for f in table.fields if f.name == key)
    if isinstance(info, Metadata):
        return info.type, (info.extra_json_schema or {}).get("description")
    return info, None


def _wording(info: Any, description: str | None, key: str, text: str) -> str:
    """What the key must be, said from its type in the schema (msgspec's `text` says which check)."""
    if isinstance(info, StrType) and "length <=" in text:
        return f"is longer than {info.max_length} characters"
    if isinstance(info, StrType) and ", got `" in text:
        return "must be a string"
    if description:
        return f"must be {description}"
    if isinstance(info, BoolType):
        return "must be true or false"
    if isinstance(info, IntType):
        return f"must be a whole number from {info.ge} to {info.le}"
    if isinstance(info, LiteralType):
        return f"must be one of {', '.join(map(str, info.values))}"
    item = getattr(info, "item_type", None)
    if isinstance(item, LiteralType):
        return f"must be a list of {', '.join(map(repr, item.values))}"
    if isinstance(item, StructType):
        return f"must be a list of tables ([[{key}]])"
    return "must be a non-empty string"  # the text kept after stripping would be empty
