"""`eval --executor ray --address ...` on a real local Ray cluster started by the test
(`ray start --head`): shards by scene, the same episodes, steps and summary as a local run, a
resumed run picks up where a local one stopped, and a killed shard actor is retried."""

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

from vlmnav_app.evaluation.generate import GenerateSettings, generate_to_file
from vlmnav_app.evaluation.runner import evaluate
from vlmnav_app.evaluation.settings import EvalSettings
from vlmnav_app.evaluation.store import read_lines

from tests.conftest import REPO, start_cli
from tests.evaluation.test_runner import without_timing

ray = pytest.importorskip("ray")
pytestmark = pytest.mark.slow
SCENES = ("compact_flat", "corner_flat")
FLAGS = ["--method", "vlmnav", "--vlm", "oracle", "--width", "128", "--height", "72", "--max-steps", "6", "--quiet"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A one-node Ray cluster in its own processes; its workers import this checkout."""
    ray_cli = shutil.which("ray") or str(Path(sys.executable).parent / "ray")
    port = _free_port()
    # Ray's clusters authenticate with a token: every node and every driver gets the same one.
    token = secrets.token_hex(32)
    previous = os.environ.get("RAY_AUTH_TOKEN")
    os.environ["RAY_AUTH_TOKEN"] = token
    env = dict(os.environ, PYTHONPATH=str(REPO), RAY_USAGE_STATS_ENABLED="0")
    temp = tmp_path_factory.mktemp("ray")
    start = subprocess.run([ray_cli, "start", "--head", f"--port={port}", "--num-cpus=2", "--include-dashboard=false",
                            f"--temp-dir={temp}", "--disable-usage-stats"], env=env, capture_output=True, text=True,
                           timeout=180)
    assert start.returncode == 0, start.stderr
    try:
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([ray_cli, "stop", "--force"], env=env, capture_output=True, timeout=120)
        if previous is None:
            os.environ.pop("RAY_AUTH_TOKEN", None)
        else:
            os.environ["RAY_AUTH_TOKEN"] = previous


@pytest.fixture(scope="module")
def episode_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("episodes") / "two_scenes.json"
    generate_to_file(GenerateSettings(task="objectnav", per_scene=2, scenes=SCENES, seed=5), path)
    return path


def _settings(episode_file) -> EvalSettings:
    return EvalSettings.of(method="vlmnav", vlm="oracle", width=128, height=72, max_steps=6, episode_file=str(episode_file))


def _read(out: Path):
    episodes = {r["episode_id"]: without_timing(r) for r in read_lines(out / "episodes.jsonl")}
    steps = sorted((s["episode_id"], s["event"]["subtask"], s["event"]["index"], str(without_timing(s)))
                   for s in read_lines(out / "steps.jsonl"))
    return episodes, steps


def _images(out: Path) -> dict[str, bytes]:
    return {path.relative_to(out).as_posix(): path.read_bytes() for path in sorted((out / "images").glob("*"))}


@pytest.fixture(scope="module")
def reference(episode_file, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reference")
    evaluate(_settings(episode_file), out, progress=False, print_table=False)
    return out


def test_shards_on_ray_equal_a_local_run(cluster, episode_file, reference, tmp_path):
    result = evaluate(_settings(episode_file), tmp_path / "ray", executor="ray", address=cluster, concurrency=2,
                      progress=False, print_table=False)
    assert Counter(name for scenes in result.worker_scenes for name in scenes) == Counter(SCENES)  # one shard each
    assert _read(tmp_path / "ray") == _read(reference)
    # The replay images came back from the actors: the same files, byte for byte.
    assert _images(tmp_path / "ray") == _images(reference) != {}
    expected = json.loads((reference / "summary.json").read_text())
    assert without_timing(result.summary) == without_timing(expected)


def test_a_local_run_cut_short_resumes_on_ray_to_the_same_results(cluster, episode_file, reference, tmp_path):
    out = tmp_path / "resumed"
    shutil.copytree(reference, out)
    records = read_lines(out / "episodes.jsonl")
    (out / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records[:1]))  # 3 of 4 lost
    # Opening the run drops the steps of the three episodes without a record (store.py).
    result = evaluate(_settings(episode_file), out, executor="ray", address=cluster, progress=False, print_table=False)
    assert result.summary["episodes_run"] == 4
    assert _read(out) == _read(reference)


def _shard_pids() -> list[int]:
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if b"ray::ShardWorker" in (entry / "cmdline").read_bytes():
                    pids.append(int(entry.name))
            except OSError:
                continue
    return pids


@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="needs /proc to find the shard actors")
def test_a_killed_shard_actor_is_retried_to_the_same_results(cluster, episode_file, reference, tmp_path):
    out = tmp_path / "killed"
    process = start_cli("eval", *FLAGS, "--episode-file", str(episode_file), "--out", str(out),
                        "--executor", "ray", "--address", cluster, env=dict(os.environ, PYTHONPATH=str(REPO)))
    deadline = time.monotonic() + 180
    while not _shard_pids():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "no shard actor started in time"
        time.sleep(0.05)
    os.kill(_shard_pids()[0], signal.SIGKILL)
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 0, stderr
    assert "Traceback" not in stderr
    assert _read(out) == _read(reference)
