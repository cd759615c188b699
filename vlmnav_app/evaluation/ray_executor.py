"""`eval --executor ray [--address HOST:PORT]`: episode shards on a Ray cluster.

Each shard is one Ray actor holding its own share of the scenes (`shares.py`), with up to
`--concurrency` episodes in flight in it (a threaded actor). Nothing is written on a cluster
machine: an actor returns each episode's step lines and replay images with its record, and this
process writes them to the run directory, so resume, the summary and failure accounting are the local run's:
episodes.jsonl stays the source of truth. An actor that dies (its node lost, out of memory) has
the episodes it was running retried once in a new actor, then recorded as failed.

Every node needs the same vlmnav-app installed (`pip install 'vlmnav-app[ray]'`); the episode
set travels with the actor, scenes are the bundled ones or files at the same paths on each node.
Ray is an optional extra: without it, `--executor ray` is a one-line error.
"""

from __future__ import annotations

import logging
import tempfile
from pathlib import Path
from typing import Any

from ..core.replay_log import ReplayImageWriter
from ..errors import UserError
from ..sim.scene_maps import save_all
from .settings import EvalSettings
from .shares import scene_shares
from .worker import EpisodeWorker, crash_record

CRASH_RETRIES = 1  # as for a local worker process


def require_ray() -> None:
    """A one-line error where Ray is not installed."""
    _import_ray()


def _import_ray():
    try:
        import ray
    except ImportError:
        raise UserError("--executor ray needs Ray: pip install 'vlmnav-app[ray]'") from None
    return ray


class ShardWorker:
    """One shard's episodes, run on a Ray node (made a Ray actor by `run_on_ray`)."""

    def __init__(self, settings_json: dict[str, Any], episode_file: str, episode_text: str):
        self._scratch = Path(tempfile.mkdtemp(prefix="vlmnav_shard_"))
        path = Path(episode_file)
        if not path.exists():  # another machine: the shipped copy, in a folder of its own
            path = self._scratch / path.name
            path.write_text(episode_text)
        # The replay images are written here, then handed back with the episode's steps.
        self._worker = EpisodeWorker(EvalSettings.from_json(settings_json), path, steps_path=None,
                                      replay_dir=self._scratch)

    def run(self, episode_id: str) -> dict[str, Any]:
        steps: list[dict[str, Any]] = []
        record = self._worker.run(episode_id, sink=steps.extend)
        return {"record": record, "steps": steps, "images": self._take_images(steps)}

    def _take_images(self, steps: list[dict[str, Any]]) -> dict[str, bytes]:
        images = {}
        for step in steps:
            for name in (step.get("images") or {}).values():
                file = self._scratch / name
                images[name] = file.read_bytes()
                file.unlink()
        return images

    def scenes(self) -> list[str]:
        save_all()
        return sorted(self._worker.resources.scenes)


def run_on_ray(settings, path: Path, run, episode_set, todo: list[str], shards: int, concurrency: int,
               finish, address: str | None) -> list[list[str]]:
    """Run `todo` on Ray in `shards` actors; `finish(record)` as each episode ends. Returns the
    scenes each actor built."""
    ray = _import_ray()

    started_here = not ray.is_initialized()
    if started_here:
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING,
                     configure_logging=False)
        except (ConnectionError, RuntimeError, ValueError) as error:
            where = address or "a new local Ray"
            raise UserError(f"--executor ray: cannot connect to {where}: {str(error).splitlines()[0]}") from None
    try:
        return _run_shards(ray, settings, path, run, episode_set, todo, shards, concurrency, finish,
                           crash_record, scene_shares)
    finally:
        if started_here:
            ray.shutdown()


def _run_shards(ray, settings, path, run, episode_set, todo, shards, concurrency, finish, crash_record, scene_shares):
    scene_of = {e.id: e.scene for e in episode_set.episodes}
    queues = scene_shares(todo, scene_of, shards)
    actor_class = ray.remote(num_cpus=1, max_concurrency=max(1, concurrency))(ShardWorker)
    arguments = (settings.to_json(), str(path), Path(path).read_text())
    actors: list[Any] = [None] * len(queues)
    in_flight: dict[Any, tuple[int, str]] = {}
    crashes: dict[str, int] = {}
    built: list[list[str]] = []
    images = ReplayImageWriter(run.path)

    def fill(index: int) -> None:
        """Keep `concurrency` episodes in flight in shard `index` while it has any left."""
        running = sum(1 for shard, _ in in_flight.values() if shard == index)
        while queues[index] and running < concurrency:
            if actors[index] is None:
                actors[index] = actor_class.remote(*arguments)
            episode_id = queues[index].pop(0)
            in_flight[actors[index].run.remote(episode_id)] = (index, episode_id)
            running += 1

    def retire(index: int) -> None:
        """A shard with nothing left: ask what it built, then free its node's CPU."""
        if actors[index] is not None and not queues[index] and all(s != index for s, _ in in_flight.values()):
            try:
                built.append(ray.get(actors[index].scenes.remote()))
            except ray.exceptions.RayError:
                pass
            ray.kill(actors[index])
            actors[index] = None

    try:
        for index in range(len(queues)):
            fill(index)
        while in_flight:
            done, _ = ray.wait(list(in_flight), num_returns=1, timeout=0.5)
            for ref in done:
                index, episode_id = in_flight.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayActorError:  # the actor (or its node) died
                    actors[index] = None
                    crashes[episode_id] = crashes.get(episode_id, 0) + 1
                    if crashes[episode_id] > CRASH_RETRIES:
                        finish(crash_record(episode_set, episode_id, "Ray actor died (node lost or out of memory)"))
                    else:
                        queues[index].insert(0, episode_id)
                else:
                    for name, data in result["images"].items():  # before the lines that name them
                        images.write_bytes(name, data)
                    run.append_steps(result["steps"])
                    finish(result["record"])
                fill(index)
                retire(index)
    except BaseException:
        for actor in actors:
            if actor is not None:
                ray.kill(actor)
        raise
    return built
