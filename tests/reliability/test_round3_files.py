"""Round three (issue 25), what the product writes and prints from outside text:

- 7, CSV formula injection: every CSV writer (console `report --export`, the study's `--csv`
  and its summary CSV) gave a cell beginning with =, +, -, @ verbatim to the spreadsheet that
  opens it; now such a text cell starts with a single quote, and numbers stay numbers;
- 11, the full-disk status counted each unrecorded decision twice (its steps line and its
  decision line both failed): "6 decision(s) were not recorded" after 3;
- 13, terminal escapes: `export RUN --list` and its "no episode" error printed a recorded
  session id raw, so ESC ] 0;TITLE BEL retitled the terminal and ESC [2J cleared it.
"""

from __future__ import annotations

import csv
import io
import json
import re
from pathlib import Path

import pytest

import vlmnav_app
from vlmnav_app.core.recorder import STEPS_FILE, Recorder
from vlmnav_app.console.report import export, load_recording
from vlmnav_app.web.episode_session import EpisodeSession
from vlmnav_app.web.serve_settings import console_settings
from vlmnav_app.testing.console import console_app
from vlmnav_app.csv_cells import safe_cell
from vlmnav_app.studies.cli import report_study
from vlmnav_app.terminal import TerminalStream, for_terminal

from tests.conftest import run_cli
from tests.reliability.test_full_disk import fill, small_disk  # noqa: F401 - small_disk is a fixture

HYPERLINK = '=HYPERLINK("http://attacker.example/?d="&A1,"click")'
FORMULAS = [HYPERLINK, "+1+1", "-2+3+cmd|' /C calc'!A0", "@SUM(1+1)*cmd|' /C calc'!A0", "\t=1+1", "\r=1+1",
            "\uff1d1+1"]
HOSTILE_ID = "S\x1b]0;TITLE\x07\x1b[2J"  # retitle the terminal, then clear it


def read_csv(path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


# -- 7: CSV formula injection ------------------------------------------------------------------


@pytest.mark.parametrize("text", FORMULAS)
def test_a_cell_that_could_start_a_formula_gets_a_quote(text):
    assert safe_cell(text) == "'" + text


@pytest.mark.parametrize("value", [-1, -0.5, 3, 2.5e-7, float("-inf"), True, "-0.5", "+3", "-1e-3", ".5",
                                   "sofa", "a=b", "", "'=x"])
def test_numbers_and_plain_text_are_left_as_they_are(value):
    assert safe_cell(value) == value and safe_cell(None) == ""


def _console_recording(directory, goal: str, model: str, scene: str):
    recorder = Recorder(directory, session_id="-S1")
    row = {"scene": scene, "method": "vlmnav", "backend": "oracle", "model": model, "mode": "suggest",
           "goal": {"kind": "description", "text": goal}, "pose": [-1.25, 2.0, -0.5],
           "candidates": [{"number": 1, "theta": -0.7}], "vlm_choice": -1, "human_choice": 1,
           "angle_difference_deg": -12.5}
    recorder.record_decision(row, episode=1, step=0, images={})
    return load_recording(directory)


def test_console_export_csv_neutralises_typed_goals_and_names(tmp_path):
    export(_console_recording(tmp_path / "rec", goal=HYPERLINK, model="@SUM(1)", scene="+scene"), tmp_path / "x.csv")
    (row,) = read_csv(tmp_path / "x.csv")
    assert row["goal_text"] == "'" + HYPERLINK
    assert row["model"] == "'@SUM(1)" and row["scene"] == "'+scene" and row["session"] == "'-S1"
    # numbers stay numbers: a negative coordinate, yaw, angle and STOP (-1) are not quoted
    assert (row["x"], row["vlm_choice"], row["angle_difference_deg"]) == ("-1.25", "-1", "-12.5")
    assert float(row["yaw_deg"]) < 0


def _study_directory(root, code: str, scene: str, goal: str):
    """A study's record directory as `serve --study` writes it: study.json, a participant folder
    with participant.json and decisions.jsonl (written by the console's Recorder)."""
    root.mkdir()
    (root / "study.json").write_text(json.dumps({"title": "t", "blocks": [], "probes": 0}))
    folder = root / f"p001-{code}"
    recorder = Recorder(folder, session_id="S")
    (folder / "participant.json").write_text(json.dumps({"code": code, "number": 1, "started_at": 1.7e9}))
    for step, (human, vlm) in enumerate([(1, 1), (2, 1), (1, 2)]):
        recorder.record_decision({"participant": code, "participant_number": 1, "block": "A", "condition": "blind",
                                  "item": 0, "probe": None, "scene": scene, "goal": {"text": goal},
                                  "vlm_choice": vlm, "human_choice": human, "angle_difference_deg": -5.0 * step,
                                  "time": 1.7e9 + step}, episode=1, step=step, images={})
    return root


def test_study_csv_and_summary_csv_neutralise_codes_goals_and_scenes(tmp_path, capsys):
    study = _study_directory(tmp_path / "study", code="-cmd", scene="@scene", goal="=1+1")
    assert report_study(study, csv_path=tmp_path / "d.csv") == 0
    decisions = read_csv(tmp_path / "d.csv")
    assert {(r["participant"], r["scene"], r["goal"]) for r in decisions} == {("'-cmd", "'@scene", "'=1+1")}
    assert decisions[2]["angle_difference_deg"] == "-10.0"  # a negative number stays a number
    summary = read_csv(tmp_path / "d.summary.csv")
    assert "'-cmd" in {r["scope"] for r in summary}
    assert not any(cell.startswith(("=", "+", "@")) or cell.startswith("-") and not _is_number(cell)
                   for r in decisions + summary for cell in r.values())


def test_no_module_but_csv_cells_writes_csv():
    """One helper for every CSV the product writes: a new writer cannot forget the rule."""
    package = Path(vlmnav_app.__file__).parent
    writers = [str(path.relative_to(package)) for path in package.rglob("*.py")
               if re.search(r"csv\.(writer|DictWriter)\b|\.to_csv\(|\.write_csv\(", path.read_text(encoding="utf-8"))]
    assert writers == ["csv_cells.py"]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


# -- 11: the full-disk count --------------------------------------------------------------------


def test_a_full_disk_counts_each_unrecorded_decision_once(small_disk):  # noqa: F811
    with console_app(mode="manual", record_dir=small_disk / "rec", scene="compact_flat") as app:
        session = app.session

        def choose() -> None:
            number = max(c.number for c in session.pending.candidates)
            assert app.choose(number).result(timeout=120) is True, session.message

        choose()
        filler = fill(small_disk)
        for _ in range(3):
            choose()
        assert "1 decision(s) saved, 3 not" in session.view().message, session.view().message
        filler.unlink()
        choose()
        assert "recording resumed (3 decision(s) were not recorded)" in session.view().message


# -- 13: terminal escapes ----------------------------------------------------------------------


def test_for_terminal_escapes_every_control_character():
    assert for_terminal(HOSTILE_ID) == "S\\x1b]0;TITLE\\x07\\x1b[2J"
    assert for_terminal("a\nb\rc\td\x7fe\x9bf\u202eg") == "a\\nb\\rc\\td\\x7fe\\x9bf\\u202eg"
    assert for_terminal("canapé 沙发") == "canapé 沙发"


def test_the_cli_streams_escape_what_a_print_forgot():
    out = io.StringIO()
    stream = TerminalStream(out)
    stream.write(f"line {HOSTILE_ID}\n\tcol\rfake\n")
    stream.write("\r 50%|#####     | 5/10")  # tqdm's redraw keeps its carriage return
    assert out.getvalue() == "line S\\x1b]0;TITLE\\x07\\x1b[2J\n\tcol\\rfake\n\r 50%|#####     | 5/10"


@pytest.fixture(scope="module")
def hostile_recording(tmp_path_factory):
    """A real console recording (two auto steps) whose session id is a terminal escape."""
    out = tmp_path_factory.mktemp("round3") / "rec"
    session = EpisodeSession(console_settings(port=0, vlm="oracle", mode="auto", seed=5), Recorder(out))
    session.load(scene="compact_flat")
    try:
        session.auto_step()
        session.auto_step()
    finally:
        session.close()
    steps = out / STEPS_FILE
    lines = [json.loads(line) for line in steps.read_text().splitlines()]
    hostile_scene = "flat\x1b[31m\tfake\ncolumn"
    steps.write_text("".join(json.dumps({**line, "episode_id": f"{HOSTILE_ID} #1", "scene": hostile_scene,
                                         "extras": {**line["extras"], "session": HOSTILE_ID, "scene_name": hostile_scene}})
                             + "\n"
                             for line in lines))
    return out


def _no_escape(text: str) -> None:
    assert "\x1b" not in text and "\x07" not in text, repr(text)


def test_export_list_prints_a_recorded_id_escaped(hostile_recording):
    done = run_cli("export", str(hostile_recording), "--list", timeout=120)
    assert done.returncode == 0, done.stderr
    _no_escape(done.stdout)
    assert "S\\x1b]0;TITLE\\x07\\x1b[2J #" in done.stdout and "flat\\x1b[31m\\tfake\\ncolumn" in done.stdout
    # one line per episode, four tab-separated columns: the recording's tab and newline are escaped
    assert all(len(line.split("\t")) == 4 for line in done.stdout.splitlines())


def test_the_no_episode_error_prints_the_ids_escaped(hostile_recording, tmp_path):
    done = run_cli("export", str(hostile_recording), "--episode", "nope\x1b[2J", "--out", str(tmp_path / "x.gif"),
                   timeout=120)
    assert done.returncode == 2 and "no episode" in done.stderr, done.stderr
    _no_escape(done.stderr)
    assert "S\\x1b]0;TITLE" in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_a_user_error_and_every_print_of_the_cli_are_escaped(tmp_path):
    """The report's tables print scene names (a recording's text) and no call site escapes them
    one by one: cli.main's streams do. A UserError's message is escaped where it is printed."""
    _console_recording(tmp_path / "rec", goal="sofa", model="m", scene=f"{HOSTILE_ID}\rfake\nline")
    done = run_cli("report", str(tmp_path / "rec"), timeout=120)
    assert done.returncode == 0, done.stderr
    _no_escape(done.stdout)
    assert "S\\x1b]0;TITLE\\x07\\x1b[2J\\rfake\\nline" in done.stdout
    assert "\r" not in done.stdout and not any(line.startswith("line") for line in done.stdout.splitlines())
    missing = run_cli("report", str(tmp_path / f"no-{HOSTILE_ID}"), timeout=120)
    assert missing.returncode == 2 and "not a directory" in missing.stderr
    _no_escape(missing.stderr)
