"""Runs written before the one run format still replay (replay/legacy.py). Each of the three old
layouts is written here by hand from a real run's steps, in the shape the old writers gave their
lines (runner/episode.py's, evaluation/episode_loop.py's and the console recorder's at 2b9d585),
and must open to the same episode: the same events, the same images, the same words."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from vlmnav_app.replay.reader import open_run, run_kind
from vlmnav_app.replay.texts import step_texts

LABEL = "oracle (privileged, not a VLM)"


def new_lines(run: Path) -> tuple[list[dict], dict]:
    steps = [json.loads(line) for line in (run / "steps.jsonl").read_text().splitlines()]
    [summary] = [json.loads(line) for line in (run / "episodes.jsonl").read_text().splitlines()]
    return steps, summary


def replay_fields(line: dict) -> dict:
    """What every old step line carried for a replay (core/replay_log.replay_fields then)."""
    return {"replay": "vlmnav-replay/1", "event": line["event"], "images": line["images"], "scene": line["scene"],
            "scene_digest": line["scene_digest"], "record": line["record"]}


def old_episode_run(source: Path, out: Path) -> None:
    steps, summary = new_lines(source)
    rows = [{"schema": "vlmnav-episode-step/1", "type": "step", "step": s["event"]["index"],
             "pose": s["event"]["outcome"]["pose"], "image": s["images"].get("annotated"), **replay_fields(s)}
            for s in steps]
    rows.append({"schema": "vlmnav-episode/1", "type": "episode", "success": summary["success"],
                 "end_reason": summary["end_reason"], "spl": summary["spl"], "backend": LABEL,
                 "metadata": {"scene": "compact_flat", "method": "vlmnav", "vlm": "oracle",
                              "goal": {"kind": "object", "text": "bed", "category": "bed", "instance_id": None}}})
    write(out, source, "steps.jsonl", rows)


def old_eval_run(source: Path, out: Path) -> None:
    steps, summary = new_lines(source)
    rows = [{"episode_id": "ep_000", "subtask": s["event"]["subtask"], "step": s["event"]["index"],
             "in_region": s["event"]["outcome"]["in_region"], **replay_fields(s)} for s in steps]
    write(out, source, "steps.jsonl", rows)
    write(out, source, "episodes.jsonl", [{"episode_id": "ep_000", "scene": "compact_flat", "status": "ok",
                                            "success": float(summary["success"]), "spl": summary["spl"],
                                            "subtasks": [{"stopped": True}]}])
    (out / "config.json").write_text(json.dumps({"settings": {"method": "vlmnav", "vlm": "oracle", "model": ""}}))


def old_console_run(source: Path, out: Path) -> None:
    steps, summary = new_lines(source)
    goal = {"kind": "object", "text": "bed", "category": "bed", "instance_id": None}
    rows = [{"schema": "vlmnav-console-step/1", "session": "S1", "episode": 1, "subtask": s["event"]["subtask"],
             "step": s["event"]["index"], "scene_name": "compact_flat", "method": "vlmnav", "backend": "oracle",
             "mode": "auto", "goal": goal, "max_steps": 5, **replay_fields(s)} for s in steps]
    write(out, source, "steps.jsonl", rows)
    write(out, source, "episodes.jsonl", [{"schema": "vlmnav-console-episode/1", "session": "S1", "episode": 1,
                                            "outcome": "budget", "success": summary["success"]}])


def write(out: Path, source: Path, name: str, rows: list[dict]) -> None:
    out.mkdir(exist_ok=True)
    if not (out / "images").exists():
        shutil.copytree(source / "images", out / "images")
    (out / name).write_text("".join(json.dumps(row) + "\n" for row in rows))


@pytest.mark.parametrize("kind, make, episode_id", [
    ("episode", old_episode_run, "episode"),
    ("eval", old_eval_run, "ep_000"),
    ("console", old_console_run, "S1 #1"),
])
def test_a_run_of_each_old_layout_replays_as_its_run_format_twin(episode_run, tmp_path, kind, make, episode_id):
    old = tmp_path / kind
    make(episode_run, old)
    assert not (old / "run.json").exists() and run_kind(old) == kind
    twin, run = open_run(episode_run).episodes[0], open_run(old)
    assert run.kind == kind and [e.id for e in run.episodes] == [episode_id]
    episode = run.episodes[0]
    assert [s.event for s in episode.steps] == [s.event for s in twin.steps]
    assert [s.record for s in episode.steps] == [s.record for s in twin.steps]
    assert [{k: p.read_bytes() for k, p in s.images.items()} for s in episode.steps] == \
        [{k: p.read_bytes() for k, p in s.images.items()} for s in twin.steps]
    assert episode.scene_digest == twin.scene_digest and episode.method == "vlmnav"
    assert episode.goals == twin.goals == ["bed"]
    # an old run that stored only the label still words its chooser as the oracle
    assert [step_texts(s, episode.chooser).chosen for s in episode.steps] == \
        [step_texts(s, twin.chooser).chosen for s in twin.steps]
    assert all("by the oracle" in step_texts(s, episode.chooser).chosen for s in episode.steps)
