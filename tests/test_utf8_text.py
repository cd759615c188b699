"""Lone surrogates from outside text (utf8_text.py): each place text leaves for a file or a
terminal writes it, and the text reads back."""

from __future__ import annotations

import csv
import dataclasses
import io
import json

from vlmnav_app.utf8_text import REPLACEMENT, utf8_safe, utf8_text

LONE = "answer \ud800 and \udcff"


def test_utf8_text_replaces_only_lone_surrogates():
    assert utf8_text(LONE) == f"answer {REPLACEMENT} and {REPLACEMENT}"
    kept = "plain text, é, 中文, 😀"  # a pair of surrogates in UTF-16 is one character here
    assert utf8_text(kept) is kept


@dataclasses.dataclass(frozen=True)
class Message:
    name: str
    updates: dict
    payload: bytes = b"\xff"


def test_utf8_safe_walks_containers_and_dataclasses_and_copies_only_what_changes():
    clean = Message("a", {"value": ["x", ("y", 1.5)]})
    assert utf8_safe(clean) is clean
    dirty = Message("a", {"value": ["x", ("y\udc80", 1.5)], "k\ud800": 2})
    cleaned = utf8_safe(dirty)
    assert cleaned is not dirty and dirty.updates["value"][1][0] == "y\udc80"  # the original is left as it was
    assert cleaned.updates == {"value": ["x", (f"y{REPLACEMENT}", 1.5)], f"k{REPLACEMENT}": 2}
    assert cleaned.payload == b"\xff" and cleaned.name == "a"
    json.dumps(dataclasses.asdict(cleaned)["updates"], ensure_ascii=False).encode("utf-8")
    # a change past the first items keeps everything before and after it, in order
    later = {"a": 1, "b": ["p", "q", "r\ud800", "s"], "c\udc00": None, "d": (1, "t")}
    assert utf8_safe(later) == {"a": 1, "b": ["p", "q", f"r{REPLACEMENT}", "s"], f"c{REPLACEMENT}": None, "d": (1, "t")}
    assert list(utf8_safe(later)) == ["a", "b", f"c{REPLACEMENT}", "d"]


def test_a_json_line_with_a_lone_surrogate_is_written_and_reads_back_the_same(tmp_path):
    from vlmnav_app.jsonl import dumps_line, read_jsonl_objects

    plain = dumps_line({"goal": "chaise longue, é"})
    assert "é" in plain  # UTF-8 as it reads where it can
    path = tmp_path / "lines.jsonl"
    path.write_bytes((dumps_line({"answer": LONE}) + plain).encode("utf-8"))  # raised before
    rows = read_jsonl_objects(path).rows
    assert rows == [{"answer": LONE}, {"goal": "chaise longue, é"}]


def test_the_console_recorder_keeps_a_decision_whose_answer_has_a_lone_surrogate(tmp_path):
    from vlmnav_app.core.recorder import DECISIONS_FILE, Recorder, read_jsonl

    recorder = Recorder(tmp_path)
    recorder.record_decision({"vlm_answer": LONE, "human_choice": 2}, 0, 0, {})
    rows, bad = read_jsonl(tmp_path / DECISIONS_FILE)
    assert bad == 0 and [row["vlm_answer"] for row in rows] == [LONE] and recorder.decisions_written == 1


def test_a_csv_cell_with_a_lone_surrogate_is_written(tmp_path):
    from vlmnav_app.csv_cells import write_csv

    path = tmp_path / "rows.csv"
    write_csv(path, ["answer"], [{"answer": LONE}, {"answer": "=\udcff1+1"}])
    with open(path, encoding="utf-8", newline="") as handle:
        cells = [row["answer"] for row in csv.DictReader(handle)]
    assert cells == [utf8_text(LONE), f"'={REPLACEMENT}1+1"]


def test_the_terminal_shows_a_lone_surrogate_as_an_escape():
    from vlmnav_app.terminal import TerminalStream, for_terminal

    assert for_terminal("scene-\udcff.json") == "scene-\\udcff.json"  # a file name that is not UTF-8
    target = io.TextIOWrapper(io.BytesIO(), encoding="utf-8")
    stream = TerminalStream(target)
    stream.write(f"loaded {LONE}\n")  # raised UnicodeEncodeError before
    stream.flush()
    assert target.buffer.getvalue().decode("utf-8") == "loaded answer \\ud800 and \\udcff\n"
