"""`export --format rrd`: a Rerun recording per episode, read back with rerun-sdk's own RRD reader:
every step's images (the stored bytes), texts, pose and scalars are on the "step" timeline."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import pytest

from vlmnav_app.replay.reader import open_run

from tests.conftest import run_cli

rr = pytest.importorskip("rerun", reason="rerun-sdk is not installed (pip install -e '.[rerun]')")


def read_back(path: Path) -> dict[str, dict[int, dict]]:
    """entity path -> step -> the component columns logged there (one value each)."""
    found: dict[str, dict[int, dict]] = defaultdict(dict)
    for chunk in rr.chunk.RrdReader(path).stream():
        if "step" not in chunk.timeline_names:
            found[chunk.entity_path].setdefault(-1, {})
            continue
        table = chunk.to_record_batch().to_pylist()
        for row in table:
            found[chunk.entity_path][row["step"]] = row
    return found


def first(value):
    while isinstance(value, list):
        value = value[0]
    return value


@pytest.mark.parametrize("fixture", ["eval_run", "console_run"])
def test_every_step_has_its_images_and_scalars(fixture, request, tmp_path):
    run = open_run(request.getfixturevalue(fixture))
    out = tmp_path / "rrd"
    done = run_cli("export", str(run.path), "--format", "rrd", "--out", str(out))
    assert done.returncode == 0, done.stderr
    files = sorted(out.glob("*.rrd"))
    assert len(files) == len(run.episodes)
    for episode, file in zip(run.episodes, files):
        found = read_back(file)
        assert -1 in found["/episode"] and -1 in found["/world/scene"]  # the summary, the scene's meshes
        for position, step in enumerate(episode.steps):
            for kind, entity in (("raw", "/camera"), ("annotated", "/annotated"), ("map", "/map")):
                if kind in step.images:
                    blob = found[entity][position]["EncodedImage:blob"][0]  # the one image of the row
                    assert bytes(blob) == step.images[kind].read_bytes()
            executed = step.event["executed"]
            assert first(found["/scalars/action/theta"][position]["Scalars:scalars"]) == pytest.approx(executed["theta"])
            assert first(found["/scalars/action/r"][position]["Scalars:scalars"]) == pytest.approx(executed["r"])
            assert first(found["/scalars/action/stop"][position]["Scalars:scalars"]) == float(executed["stop"])
            distance = step.event["outcome"]["distance_to_goal_m"]
            if distance is not None:
                assert first(found["/scalars/measures/distance_to_goal"][position]["Scalars:scalars"]) == \
                    pytest.approx(distance)
            assert position in found["/world/agent"] and position in found["/world/path"]
            assert position in found["/text/prompt"] and position in found["/text/answer"]
        teleop = [p for p, s in enumerate(episode.steps) if s.event["executed"]["chooser"] == "teleop"]
        for position in teleop:  # a teleop move stores no drawing: nothing is logged for it
            assert position not in found["/annotated"]


def test_rrd_needs_a_folder_or_one_episode(eval_run, tmp_path):
    bad = run_cli("export", str(eval_run), "--format", "rrd", "--out", str(tmp_path / "x.rrd"))
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "one .rrd holds one episode" in bad.stderr
    run = open_run(eval_run)
    one = run_cli("export", str(eval_run), "--episode", run.episodes[1].id, "--out", str(tmp_path / "x.rrd"))
    assert one.returncode == 0, one.stderr
    assert len(read_back(tmp_path / "x.rrd")["/camera"]) == len(run.episodes[1].steps)
