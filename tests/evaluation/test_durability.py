"""eval's durability order: an episode's step lines and replay images are fsynced before its line
in episodes.jsonl is written (once for the episode, not after every step)."""

import os
from pathlib import Path

import pytest

from vlmnav_app.evaluation import store, worker
from vlmnav_app.evaluation.generate import GenerateSettings, generate_to_file
from vlmnav_app.evaluation.runner import evaluate
from vlmnav_app.evaluation.settings import EvalSettings

pytestmark = pytest.mark.slow
EPISODES = 3


@pytest.fixture(scope="module")
def episode_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("episodes") / "tiny.json"
    generate_to_file(GenerateSettings(task="objectnav", per_scene=EPISODES, scenes=("compact_flat",), seed=5), path)
    return path


@pytest.mark.parametrize("concurrency", [1, 2])
def test_steps_and_images_are_fsynced_before_their_episodes_line(episode_file, tmp_path, monkeypatch, concurrency):
    events: list[tuple[str, str]] = []
    real_fsync, real_replace, real_append = os.fsync, os.replace, store.RunDirectory.append_episode
    real_write_steps = worker.append_lines

    def fsync(fd):
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}").removesuffix(".part")))
        real_fsync(fd)

    def replace(source, target, *args, **kwargs):
        real_replace(source, target, *args, **kwargs)
        if str(target).endswith(".jpg"):
            events.append(("image", str(Path(target).resolve())))

    def write_steps(path, lines, **options):
        real_write_steps(path, lines, **options)
        events.append(("steps", str(Path(path).resolve())))

    def append_episode(self, record):
        events.append(("episode", f"e{record['index']:05d}_"))
        real_append(self, record)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    monkeypatch.setattr(worker, "append_lines", write_steps)
    monkeypatch.setattr(store.RunDirectory, "append_episode", append_episode)
    settings = EvalSettings.of(method="vlmnav", vlm="oracle", width=128, height=72, max_steps=6, episode_file=str(episode_file))
    evaluate(settings, tmp_path / "run", concurrency=concurrency, progress=False, print_table=False)

    lines = [e for e in events if e[0] == "episode"]
    assert len(lines) == EPISODES
    steps_file = str((tmp_path / "run" / "steps.jsonl").resolve())
    for at, event in enumerate(events):
        if event[0] != "episode":
            continue
        before = events[:at]
        synced = {path for kind, path in before if kind == "fsync"}
        own = {path for kind, path in before if kind == "image" and Path(path).name.startswith(event[1])}
        assert own and own <= synced
        last_steps = max(i for i, e in enumerate(before) if e[0] == "steps")
        assert ("fsync", steps_file) in before[last_steps:]
    images = [path for kind, path in events if kind == "image"]
    assert len(images) > 3 * EPISODES and len(set(images)) == len(images)
    # each image once, and steps.jsonl once an episode, not once a step
    assert sorted(path for kind, path in events if kind == "fsync" and path.endswith(".jpg")) == sorted(images)
    assert [e for e in events if e == ("fsync", steps_file)] == [("fsync", steps_file)] * EPISODES
    assert sum(e[0] == "steps" for e in events) > EPISODES


def test_a_deferred_sync_skips_images_given_back(tmp_path):
    """An image given back by `remove` (its line was not written) is not there to fsync."""
    import numpy as np

    from vlmnav_app.core.replay_log import ReplayImageWriter

    writer = ReplayImageWriter(tmp_path)
    writer.defer_sync()
    written = writer.write("e00001_t00_s0000", {"raw": np.zeros((8, 8, 3), np.uint8), "map": np.zeros((8, 8, 3), np.uint8)})
    writer.remove({"raw": written["raw"]})
    writer.sync()
    assert (tmp_path / written["map"]).is_file() and not (tmp_path / written["raw"]).exists()
