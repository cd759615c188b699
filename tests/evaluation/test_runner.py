"""The eval runner end to end on a real scene, simulator, agent and offline backend: a run killed
with SIGKILL midway and resumed equals an uninterrupted run; a raising episode counts as a
failure; a changed configuration is refused. Small images and few steps keep it quick."""

import json
import os
import signal
import time
from pathlib import Path

import pytest

from vlmnav_app.evaluation.episode_io import load_episode_set, save_episode_set
from vlmnav_app.evaluation.generate import GenerateSettings, generate_to_file
from vlmnav_app.evaluation.runner import evaluate
from vlmnav_app.evaluation.settings import EvalSettings
from vlmnav_app.evaluation.store import read_lines
from vlmnav_app.evaluation.summary import TIMING_FIELDS
from vlmnav_app.types import Pose2D

from tests.conftest import start_cli

pytestmark = pytest.mark.slow
SCENE = "compact_flat"
EPISODES = 5
FLAGS = ["--method", "vlmnav", "--vlm", "oracle", "--width", "128", "--height", "72", "--max-steps", "8", "--quiet"]


@pytest.fixture(scope="module")
def episode_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("episodes") / "tiny.json"
    generate_to_file(GenerateSettings(task="objectnav", per_scene=EPISODES, scenes=(SCENE,), seed=5), path)
    return path


def settings_for(episode_file: Path, **changes) -> EvalSettings:
    base = EvalSettings.of(method="vlmnav", vlm="oracle", width=128, height=72, max_steps=8, episode_file=str(episode_file))
    return base.with_(**changes)


def without_timing(record: dict) -> dict:
    record = {k: v for k, v in record.items() if k not in TIMING_FIELDS}
    if "record" in record:  # a step line: the method's own timings vary too
        record["record"] = {k: v for k, v in record["record"].items() if k not in ("timings_ms", "latency_s")}
        record["record"]["calls"] = [{k: v for k, v in c.items() if k != "latency_s"} for c in record["record"]["calls"]]
    if "event" in record:  # the replay's copy of the step event carries its wall time
        record["event"] = {k: v for k, v in record["event"].items() if k != "wall_time_s"}
    return record


@pytest.fixture(scope="module")
def reference(episode_file, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reference")
    evaluate(settings_for(episode_file), out, progress=False, print_table=False)
    return out


def test_a_killed_run_resumes_to_the_same_results(episode_file, reference, tmp_path):
    out = tmp_path / "killed"
    args = [*FLAGS, "--episode-file", str(episode_file), "--out", str(out)]
    process = start_cli("eval", *args, "--workers", "2", start_new_session=True)
    deadline = time.monotonic() + 120
    while len(read_lines(out / "episodes.jsonl")) < 2:
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "no episode finished in time"
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)  # the runner and its workers, mid-run
    process.wait()
    done_before = len(read_lines(out / "episodes.jsonl"))
    assert done_before < EPISODES, "the run finished before it could be killed"

    resumed = start_cli("eval", *args)  # resumed with one worker: the result must not depend on it
    stdout, stderr = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, stderr
    assert stdout.startswith("| Method ") and "| SR " in stdout.splitlines()[0]

    expected = json.loads((reference / "summary.json").read_text())
    actual = json.loads((out / "summary.json").read_text())
    assert without_timing(actual) == without_timing(expected)
    assert actual["episodes_run"] == EPISODES and actual["episodes_failed"] == 0

    def by_id(lines):
        return {r["episode_id"]: without_timing(r) for r in lines}

    assert by_id(read_lines(out / "episodes.jsonl")) == by_id(read_lines(reference / "episodes.jsonl"))
    steps = sorted((s["episode_id"], s["event"]["subtask"], s["event"]["index"]) for s in read_lines(out / "steps.jsonl"))
    assert len(steps) == len(set(steps)), "a resumed episode left duplicate steps"

    def step_map(path):
        return {(s["episode_id"], s["event"]["subtask"], s["event"]["index"]): without_timing(s) for s in read_lines(path)}

    assert step_map(out / "steps.jsonl") == step_map(reference / "steps.jsonl")


def test_resuming_with_other_settings_is_refused(episode_file, reference):
    process = start_cli("eval", *FLAGS, "--no-slide", "--episode-file", str(episode_file), "--out", str(reference))
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 2
    lines = [line for line in stderr.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "different settings (allow_slide: True before, False now)" in lines[0]
    assert "Traceback" not in stderr


def test_a_raising_episode_is_recorded_as_a_failure(episode_file, tmp_path):
    episode_set = load_episode_set(episode_file)
    bad = episode_set.episodes[1]
    walled = type(bad)(id=bad.id, scene=bad.scene, start=Pose2D(-50.0, -50.0, 0.0), goals=bad.goals)  # off the floor
    broken = type(episode_set)(
        name="broken", task="objectnav", episodes=(episode_set.episodes[0], walled), scene_digests=episode_set.scene_digests
    )
    path = tmp_path / "broken.json"
    save_episode_set(broken, path)
    result = evaluate(settings_for(path), tmp_path / "run", progress=False, print_table=False)
    summary = result.summary
    assert summary["episodes_run"] == 2 and summary["episodes_failed"] == 1
    records = {r["episode_id"]: r for r in read_lines(tmp_path / "run" / "episodes.jsonl")}
    failed = records[bad.id]
    assert failed["status"] == "error" and "start pose" in failed["error"]
    assert failed["success"] == 0.0 and failed["spl"] == 0.0
    good = records[episode_set.episodes[0].id]
    assert summary["sr"] == pytest.approx(good["success"] / 2)  # the failure stays in the average


def _worker_pids(parent: int) -> list[int]:
    """The multiprocessing workers the eval process started, forked or spawned (not the resource
    tracker that a spawned pool starts)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ")
        except (OSError, IndexError, ValueError):
            continue  # gone meanwhile
        if ppid == parent and b"resource_tracker" not in cmdline:
            pids.append(int(entry.name))
    return pids


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find the worker processes")
def test_a_worker_killed_mid_episode_is_retried_to_the_same_results(episode_file, reference, tmp_path):
    """SIGKILL of one worker process (what the out-of-memory killer does) while it runs an
    episode: the run goes on, the episodes that were running are run again, and the results
    equal an uninterrupted run's, with no duplicate steps."""
    out = tmp_path / "crashed"
    process = start_cli("eval", *FLAGS, "--episode-file", str(episode_file), "--out", str(out), "--workers", "2")
    deadline = time.monotonic() + 120
    while not (read_lines(out / "steps.jsonl") and len(_worker_pids(process.pid)) == 2):
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "no worker started an episode in time"
        time.sleep(0.02)
    assert len(read_lines(out / "episodes.jsonl")) < EPISODES, "the run finished before a worker could be killed"
    os.kill(_worker_pids(process.pid)[0], signal.SIGKILL)
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 0, stderr
    assert "Traceback" not in stderr

    actual = json.loads((out / "summary.json").read_text())
    expected = json.loads((reference / "summary.json").read_text())
    assert without_timing(actual) == without_timing(expected)
    records = read_lines(out / "episodes.jsonl")
    assert sorted(r["episode_id"] for r in records) == sorted(r["episode_id"] for r in read_lines(reference / "episodes.jsonl"))
    steps = sorted((s["episode_id"], s["event"]["subtask"], s["event"]["index"]) for s in read_lines(out / "steps.jsonl"))
    assert len(steps) == len(set(steps)), "a retried episode left duplicate steps"


def assert_summary_matches_disk(out: Path) -> dict:
    """summary.json counts exactly the episodes on disk, once each, and steps.jsonl holds
    exactly their steps, once each."""
    summary = json.loads((out / "summary.json").read_text())
    records = read_lines(out / "episodes.jsonl")
    ids = [r["episode_id"] for r in records]
    assert len(ids) == len(set(ids)), "an episode was recorded twice"
    assert summary["episodes_run"] == len(records)
    steps = [(s["episode_id"], s["event"]["subtask"], s["event"]["index"]) for s in read_lines(out / "steps.jsonl")]
    assert len(steps) == len(set(steps)), "duplicate steps"
    assert {s[0] for s in steps} <= set(ids), "steps of an episode that is not recorded"
    assert summary["steps"] == len(steps) == sum(r["steps"] for r in records)
    return summary


def test_a_second_eval_on_the_same_out_is_refused_while_the_first_runs(episode_file, reference, tmp_path):
    """Two real processes on one --out: the second is refused in one line and touches nothing;
    the first finishes with a summary that equals the lines on disk (and the reference)."""
    out = tmp_path / "shared"
    args = [*FLAGS, "--episode-file", str(episode_file), "--out", str(out)]
    first = start_cli("eval", *args)
    deadline = time.monotonic() + 120
    while not (out / "config.json").exists():  # written once the run directory is open (and locked)
        assert first.poll() is None, first.communicate()
        assert time.monotonic() < deadline, "the first run opened no run directory in time"
        time.sleep(0.02)
    # Hold the first run still (SIGSTOP keeps its lock, as a slow episode would) while the
    # second starts, however long that takes on a loaded machine; then let it go on.
    os.kill(first.pid, signal.SIGSTOP)
    try:
        second = start_cli("eval", *args)
        _, second_stderr = second.communicate(timeout=300)
    finally:
        os.kill(first.pid, signal.SIGCONT)
    _, first_stderr = first.communicate(timeout=300)
    assert first.returncode == 0, first_stderr
    assert second.returncode == 2, second_stderr
    lines = [line for line in second_stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "another eval is running" in lines[0], second_stderr
    summary = assert_summary_matches_disk(out)
    expected = json.loads((reference / "summary.json").read_text())
    assert without_timing(summary) == without_timing(expected)


@pytest.mark.parametrize("signum, to_group", [(signal.SIGTERM, False), (signal.SIGHUP, True)],
                         ids=["SIGTERM to the runner", "SIGHUP to its process group"])
def test_a_stop_signal_ends_eval_like_ctrl_c(episode_file, tmp_path, signum, to_group):
    """kill PID, or a closed terminal (SIGHUP to the runner and its workers), mid-run: eval
    says how far it got, writes a summary that equals the lines on disk and ends its workers."""
    out = tmp_path / "stopped"
    args = [*FLAGS, "--episode-file", str(episode_file), "--out", str(out), "--workers", "2"]
    process = start_cli("eval", *args, start_new_session=True)
    deadline = time.monotonic() + 120
    while not read_lines(out / "episodes.jsonl"):
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "no episode finished in time"
        time.sleep(0.02)
    if to_group:
        os.killpg(process.pid, signum)
    else:
        process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "interrupted:" in stderr and "Traceback" not in stderr, stderr
    assert _worker_pids(process.pid) == []
    summary = assert_summary_matches_disk(out)
    assert summary["episodes_run"] < EPISODES, "the run finished before the signal"
