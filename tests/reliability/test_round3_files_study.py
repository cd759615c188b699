"""Round three (issue 25), hostile and damaged study files:

- 8, `vlmnav-app report STUDY_DIR` gave a traceback on a study.json that is a list, a string or
  nested 200k deep, and on decision lines whose fields had the wrong types (`participant` a
  list, an int or null; `human_choice` or `probe` a list; an angle a string), and read a 1 GiB
  sparse participant.json whole (2.17 GB RSS). Now: one line and exit 2 for the study file; a
  damaged participant file or line is skipped and counted; every read is bounded;
- 9, `serve --study FILE`: a symlink to /dev/zero was read forever, a FIFO hung, arrays nested
  5,000 deep gave a RecursionError traceback, 2,000 probes were accepted, and a start of
  [1e6, -1e6, 0] passed the start-up check and then failed that episode for every participant.
"""

from __future__ import annotations

import json
import os
import tracemalloc

import numpy as np
import pytest

from vlmnav_app.cli import main
from vlmnav_app.core.recorder import Recorder
from vlmnav_app.core.build import resolve_scene
from vlmnav_app.errors import UserError
from vlmnav_app.studies.host import check_protocol
from vlmnav_app.studies.poses import FloorCheck
from vlmnav_app.studies.protocol import load_protocol, parse_protocol
from vlmnav_app.studies.report import load_study

from tests.conftest import run_cli
from tests.reliability.conftest import assert_one_line_error

GOOD_ROW = {"participant": "P1", "participant_number": 1, "block": "A", "condition": "blind", "item": 0,
            "probe": None, "scene": "s", "goal": {"text": "sofa"}, "vlm_choice": 1, "human_choice": 1,
            "angle_difference_deg": 0.0, "time": 1.7e9}
DAMAGED_ROWS = [{"participant": ["P1"]}, {"participant": 7}, {"participant": None}, {"human_choice": [1]},
                {"probe": [0], "block": "probe"}, {"angle_difference_deg": "12"}, {"time": "yesterday"},
                {"participant_number": "1"}]


def study_directory(root, rows=(GOOD_ROW,) * 3, study: object = None):
    root.mkdir()
    (root / "study.json").write_text(json.dumps({"title": "t", "blocks": [], "probes": 0} if study is None else study))
    folder = root / "p001-P1"
    recorder = Recorder(folder, session_id="S")
    (folder / "participant.json").write_text(json.dumps({"code": "P1", "number": 1}))
    for step, row in enumerate(rows):
        recorder.record_decision(row, episode=1, step=step, images={})
    return root


def report(directory, capsys) -> tuple[int, str, str]:
    status = main(["report", str(directory)])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


# -- 8: the study report ------------------------------------------------------------------------


@pytest.mark.parametrize("content", [json.dumps([1, 2]), json.dumps("study"), "[" * 200_000 + "]" * 200_000,
                                     "null", "{not json"])
def test_a_damaged_study_file_is_one_line(tmp_path, capsys, content):
    directory = study_directory(tmp_path / "s")
    (directory / "study.json").write_text(content)
    status, out, err = report(directory, capsys)
    assert status == 2 and out == ""
    assert err.startswith("error: ") and "study.json: not a study file" in err and len(err.strip().splitlines()) == 1


def test_a_study_file_that_is_a_fifo_or_a_device_is_refused_unopened(tmp_path):
    directory = study_directory(tmp_path / "s")
    (directory / "study.json").unlink()
    os.mkfifo(directory / "study.json")
    assert_one_line_error(run_cli("report", str(directory), timeout=60), "study.json", "not a regular file")
    (directory / "study.json").unlink()
    (directory / "study.json").symlink_to("/dev/zero")
    assert_one_line_error(run_cli("report", str(directory), timeout=60), "study.json", "not a regular file")


@pytest.mark.parametrize("damage", DAMAGED_ROWS, ids=lambda d: "-".join(f"{k}={v!r}" for k, v in d.items()))
def test_a_decision_line_with_wrong_types_is_skipped_and_counted(tmp_path, capsys, damage):
    directory = study_directory(tmp_path / "s", rows=[GOOD_ROW, {**GOOD_ROW, **damage}, GOOD_ROW])
    status, out, err = report(directory, capsys)
    assert status == 0, err
    assert "2 decision(s), 1 damaged line(s) or file(s) skipped" in out


@pytest.mark.parametrize("content", [json.dumps([1]), "7", "null", "[" * 100_000])
def test_a_damaged_participant_file_is_skipped_and_counted(tmp_path, capsys, content):
    directory = study_directory(tmp_path / "s")
    (directory / "p001-P1" / "participant.json").write_text(content)
    status, out, err = report(directory, capsys)
    assert status == 0, err
    assert "0 participant(s), 3 decision(s), 1 damaged line(s) or file(s) skipped" in out


def test_a_huge_sparse_participant_file_is_not_read(tmp_path):
    directory = study_directory(tmp_path / "s")
    with open(directory / "p001-P1" / "participant.json", "wb") as handle:
        handle.truncate(1024**3)  # 1 GiB of holes: costs no disk, but a whole read costs 1 GiB of memory
    tracemalloc.start()
    try:
        data = load_study(directory)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20 * 1024**2, f"loading the study allocated {peak / 1024**2:.0f} MB"
    assert data.participants == [] and data.bad_lines == 1 and len(data.decisions) == 3


# -- 9: hostile study TOML ------------------------------------------------------------------------

BLOCK = {"name": "A", "condition": "blind", "episodes": [{"scene": "compact_flat", "goal": "bed"}]}
VALID = ('title = "t"\n[[blocks]]\nname = "A"\ncondition = "blind"\n'
         '[[blocks.episodes]]\nscene = "compact_flat"\ngoal = "bed"\n')


def test_a_study_file_that_is_a_symlink_to_dev_zero_or_a_fifo_is_refused(tmp_path):
    link = tmp_path / "zero.toml"
    link.symlink_to("/dev/zero")
    assert_one_line_error(run_cli("serve", "--study", str(link), "--port", "0", timeout=60), "not a regular file")
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    assert_one_line_error(run_cli("serve", "--study", str(fifo), "--port", "0", timeout=60), "not a regular file")


def test_a_study_file_nested_5000_deep_is_one_line(tmp_path):
    deep = tmp_path / "deep.toml"
    deep.write_text(VALID + "x = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(UserError, match="nested too deeply"):
        load_protocol(deep)


def test_a_study_file_past_the_size_limit_is_refused(tmp_path):
    big = tmp_path / "big.toml"
    big.write_text(VALID + "instructions = '''" + "x" * 300_000 + "'''\n")
    with pytest.raises(UserError, match="more than the 262,144 a study file may have"):
        load_protocol(big)


def test_two_thousand_probes_are_refused():
    probes = [{"scene": "compact_flat", "goal": "bed", "seed": i} for i in range(2000)]
    with pytest.raises(UserError, match="at most 50 \\[\\[probes\\]\\]"):
        parse_protocol({"blocks": [BLOCK], "probes": probes})


@pytest.fixture(scope="module")
def floor():
    return FloorCheck(resolve_scene("compact_flat"))


def test_a_start_off_the_floor_is_refused_at_start_up(tmp_path, floor):
    x0, y0 = floor.grid.origin
    for start, words in (([1e6, -1e6, 0], "outside the scene"),
                         ([x0 + 0.01, y0 + 0.01, 0], "inside an obstacle")):
        protocol = parse_protocol({"blocks": [{**BLOCK, "episodes": [{**BLOCK["episodes"][0], "start": start}]}]})
        with pytest.raises(UserError, match=words):
            check_protocol(protocol)
    bad = tmp_path / "far.toml"
    bad.write_text(VALID + "start = [1e6, -1e6, 0]\n")
    assert_one_line_error(run_cli("serve", "--study", str(bad), "--port", "0", timeout=120),
                          "blocks[0].episodes[0]", "outside the scene")


def test_a_start_on_the_floor_is_accepted_and_the_episode_starts_there(floor):
    from vlmnav_app.sim import NavEnv
    from vlmnav_app.types import Pose2D

    rows, cols = np.nonzero(floor.grid.components == floor.floor)
    xs, ys = floor.grid.cell_to_world(rows, cols)
    pick = int(np.argmax(floor.grid.clearance[rows, cols]))  # the roomiest floor cell
    start = [float(xs[pick]), float(ys[pick]), 90.0]
    check_protocol(parse_protocol({"blocks": [{**BLOCK, "episodes": [{**BLOCK["episodes"][0], "start": start}]}]}))
    env = NavEnv(resolve_scene("compact_flat"))
    try:
        env.reset(start=Pose2D(start[0], start[1], np.pi / 2))
        assert (env.pose.x, env.pose.y) == (start[0], start[1])
    finally:
        env.close()
