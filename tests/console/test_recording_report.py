"""Recorder (JSONL + JPEG, crash-safe, confined to its directory) and `vlmnav-app report`."""

import csv
import json
import math

import numpy as np
import pytest

from vlmnav_app.web.agreement import AgreementTally, angle_difference_deg
from vlmnav_app.core.recorder import DECISIONS_FILE, Recorder, read_jsonl
from vlmnav_app.console.report import EXPORT_COLUMNS, export, format_summary, load_recording, summarise
from vlmnav_app.errors import UserError

from tests.conftest import run_cli

CANDIDATES = [
    {"number": 0, "theta": math.pi, "r": 0.0},
    {"number": 1, "theta": 0.8, "r": 1.2},
    {"number": 2, "theta": 0.0, "r": 1.5},
    {"number": 3, "theta": -0.7, "r": 1.1},
]


def decision(scene, kind, vlm, human, distance=3.0):
    thetas = {c["number"]: c["theta"] for c in CANDIDATES}
    angle = angle_difference_deg(thetas[vlm], thetas[human]) if vlm is not None else None
    return {
        "scene": scene, "method": "vlmnav", "backend": "oracle", "model": "", "mode": "suggest",
        "goal": {"kind": kind, "text": "sofa"}, "pose": [1.0, 2.0, 0.5], "candidates": CANDIDATES,
        "prompt": "which action?", "raw_answer": "{'action': 2}", "vlm_choice": vlm, "human_choice": human,
        "angle_difference_deg": angle, "distance_to_goal_before": distance,
        "outcome": {"collided": False, "distance_to_goal": float("inf")},
    }


def image(value):
    return np.full((36, 64, 3), value, np.uint8)


@pytest.fixture
def recording(tmp_path):
    recorder = Recorder(tmp_path / "rec", session_id="S1")
    rows = [("flat", "object", 2, 2), ("flat", "object", 1, 3), ("flat", "image", 3, 3), ("loft", "description", None, 1)]
    for step, (scene, kind, vlm, human) in enumerate(rows):
        recorder.record_decision(decision(scene, kind, vlm, human), episode=1, step=step,
                                 images={"annotated": image(200), "raw": image(50)})
    recorder.record_episode({"episode": 1, "scene": "flat", "success": True, "steps": 4})
    return tmp_path / "rec"


def test_recorder_writes_lines_and_images(recording):
    rows, bad = read_jsonl(recording / DECISIONS_FILE)
    assert bad == 0 and [row["step"] for row in rows] == [0, 1, 2, 3]
    first = rows[0]
    assert first["session"] == "S1" and first["schema"].startswith("vlmnav-console-decision/")
    for name in first["images"].values():
        path = recording / name
        assert path.exists() and path.read_bytes()[:2] == b"\xff\xd8"  # JPEG magic
    assert first["outcome"]["distance_to_goal"] is None  # inf is not JSON: stored as null
    assert not list(recording.glob("images/*.part"))


def test_recorder_refuses_paths_outside_its_directory(tmp_path):
    recorder = Recorder(tmp_path / "rec")
    with pytest.raises(ValueError):
        recorder.write_image("../escape.jpg", image(1))
    with pytest.raises(ValueError):
        recorder.image_name(1, 1, "../x")
    assert not (tmp_path / "escape.jpg").exists()


def test_torn_last_line_is_skipped(recording):
    with open(recording / DECISIONS_FILE, "a") as handle:
        handle.write('{"scene": "flat", "vlm_ch')  # a kill in the middle of a write
    loaded = load_recording(recording)
    assert len(loaded.decisions) == 4 and loaded.skipped_lines == 1


def test_summary_counts_agreement_per_scene_and_goal_type(recording):
    summary = summarise(load_recording(recording))
    assert summary.overall.decisions == 4 and summary.overall.agreed == 2
    assert summary.by_scene["flat"].agreed == 2 and summary.by_scene["loft"].agreed == 0
    assert summary.by_goal_kind["object"].decisions == 2
    # angles: 0, |0.8 - (-0.7)| = 1.5 rad, 0; the unusable answer has none
    assert summary.overall.mean_angle_deg == pytest.approx(math.degrees(1.5) / 3)
    assert summary.overall.confusion[("1", "3")] == 1 and summary.overall.confusion[("none", "1")] == 1
    text = format_summary(load_recording(recording), summary)
    assert "top-1 agreement 2/4 (50%)" in text and "vlm \\ human" in text


def test_export_csv_and_jsonl(recording, tmp_path):
    loaded = load_recording(recording)
    assert export(loaded, tmp_path / "out.csv") == 4
    with open(tmp_path / "out.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0]) == EXPORT_COLUMNS
    assert rows[1]["vlm_choice"] == "1" and rows[1]["human_choice"] == "3" and rows[1]["agreed"] == "False"
    assert float(rows[1]["human_theta_deg"]) == pytest.approx(math.degrees(-0.7), abs=1e-3)
    assert rows[3]["vlm_choice"] == ""
    export(loaded, tmp_path / "out.jsonl")
    lines = [json.loads(line) for line in open(tmp_path / "out.jsonl")]
    assert lines[0]["agreed"] is True and lines[3]["vlm_choice"] is None
    with pytest.raises(UserError, match=".csv or .jsonl"):
        export(loaded, tmp_path / "out.xlsx")


def test_report_command_line(recording, tmp_path):
    out = run_cli("report", str(recording), "--export", str(tmp_path / "x.csv"), timeout=60)
    assert out.returncode == 0, out.stderr
    assert "top-1 agreement 2/4" in out.stdout and "exported 4 rows" in out.stdout
    missing = run_cli("report", str(tmp_path / "nothing"), timeout=60)
    assert missing.returncode == 2 and "Traceback" not in missing.stderr
    assert missing.stderr.strip().splitlines()[-1].startswith("error: ") and "not a directory" in missing.stderr


def test_tally_treats_unusable_answers_as_disagreement():
    tally = AgreementTally().extend([{"vlm_choice": None, "human_choice": None}])
    assert tally.top1 == 0.0 and tally.mean_angle_deg is None
    assert angle_difference_deg(math.pi, -math.pi) == pytest.approx(0.0)
    assert angle_difference_deg(3.0, -3.0) == pytest.approx(math.degrees(2 * math.pi - 6.0))
