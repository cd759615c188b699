"""Which worker process runs which episodes: each gets its own share of the scenes, handed out
an episode at a time (`EpisodeDispatch`), and takes over the others' last ones once its own are done.

A worker builds a scene (its pybullet world, textures and scene maps) the first time one of its
episodes needs it, so a worker that is handed episodes of every scene builds every scene. Shares
keep a scene in one worker, balanced by episodes, while whole scenes balance well enough; where
they do not (fewer scenes than workers, or 5 scenes' episodes onto 2 workers: 3 scenes' against
2, so one worker idles for the last fifth of a run that the CPU limits), the shares are cut to
even sizes and a scene cut between two workers is built by both. Within a share the episodes
keep the run's order.

Scenes rarely split evenly (5 scenes' episodes onto 2 workers are 3 scenes' against 2), so the
run's episodes in flight (`--workers W --concurrency N`: W x N) are divided among the shares by
their size: with N in each, the larger share's last episodes would run a round of their own
while the other worker sat idle (64 episodes, shares of 39 and 25, 32 at once in each: 7
episodes' whole second round with 57 slots empty).
"""

from __future__ import annotations

from typing import Mapping, Sequence


# A whole-scene split may leave the largest share this much over an even one before a scene is
# cut in two: a cut builds that scene in a second worker (its world, textures and maps: tens of
# MB and a second or so), worth it only when a worker would otherwise idle for a fifth of the run.
CUT_ABOVE_EVEN = 0.10


def scene_shares(todo: Sequence[str], scene_of: Mapping[str, str], workers: int) -> list[list[str]]:
    """Split the episode ids `todo` into at most `workers` non-empty shares, by scene."""
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    groups: dict[str, list[str]] = {}
    for episode_id in todo:
        groups.setdefault(scene_of[episode_id], []).append(episode_id)
    units = sorted(groups.values(), key=len, reverse=True)
    count = min(workers, len(todo))
    # Largest first onto the least-loaded share (ties by share index): balanced by episodes.
    shares: list[list[str]] = [[] for _ in range(min(count, len(units)))]
    for unit in units:
        min(shares, key=len).extend(unit)
    even = -(-len(todo) // count) if count else 0
    if len(shares) < count or max(map(len, shares), default=0) > even * (1 + CUT_ABOVE_EVEN):
        shares = _cut(units, count, even)
    position = {episode_id: i for i, episode_id in enumerate(todo)}
    return [sorted(share, key=position.__getitem__) for share in shares]


def _cut(units: list[list[str]], count: int, even: int) -> list[list[str]]:
    """`count` shares of `even` episodes (the last one the rest), filled scene after scene, largest
    first, a scene cut where a share is full: at most count - 1 scenes are built twice."""
    episodes = [episode_id for unit in units for episode_id in unit]
    return [share for share in (episodes[i * even:(i + 1) * even] for i in range(count)) if share]


def share_concurrency(sizes: Sequence[int], in_flight: int) -> list[int]:
    """Episodes at once for each share of `sizes` episodes, `in_flight` in all: at least one each,
    the rest in proportion to the shares' sizes (largest remainder), never more than a share has."""
    if in_flight < len(sizes):
        raise ValueError(f"{in_flight} episodes in flight cannot run {len(sizes)} shares")
    total = sum(sizes)
    if total <= in_flight:
        return list(sizes)  # everything at once
    spare = in_flight - len(sizes)
    exact = [spare * size / total for size in sizes]
    counts = [1 + int(share) for share in exact]
    by_remainder = sorted(range(len(sizes)), key=lambda i: (int(exact[i]) - exact[i], i))
    for i in by_remainder[: in_flight - sum(counts)]:
        counts[i] += 1
    return [min(count, size) for count, size in zip(counts, sizes)]


# Taking another worker's episode of a scene the taker has not built costs that scene's build (its
# world, textures and maps: about a third of a second and tens of MB): done only while the owner
# still has this many episodes not yet started, so that the build is shared by more than one.
STEAL_NEW_SCENE_AT_LEAST = 2


class EpisodeDispatch:
    """Hands out the episodes of a run in worker processes one at a time, as each worker's
    threads come free: a worker's own share first, in the run's order; once that is done, the
    last episodes not yet started of the worker with the most left, those of a scene the taker
    has built first (a new scene only while the owner has STEAL_NEW_SCENE_AT_LEAST left). Shares
    by scene keep builds few; episodes do not all take the same time (a share of short ones ends
    early), and without taking over, the worker done first would idle while the other's last
    episodes ran one after another. Pure bookkeeping: which episode goes where, never how it runs."""

    def __init__(self, shares: Sequence[Sequence[str]], scene_of: Mapping[str, str]):
        self._queues = [list(share) for share in shares]
        self._scene_of = scene_of
        self.built: list[set[str]] = [set() for _ in shares]  # the scenes each worker was handed
        self.handed: list[list[str]] = [[] for _ in shares]  # each worker's episodes, in order

    def left(self, worker: int) -> int:
        """Episodes of `worker`'s share not yet handed out."""
        return len(self._queues[worker])

    def next(self, worker: int) -> str | None:
        """The next episode for a free thread of `worker`; None: nothing left for it (the thread ends)."""
        queue = self._queues[worker]
        episode_id = queue.pop(0) if queue else self._take_over(worker)
        if episode_id is not None:
            self.built[worker].add(self._scene_of[episode_id])
            self.handed[worker].append(episode_id)
        return episode_id

    def _take_over(self, taker: int) -> str | None:
        owners = sorted((i for i in range(len(self._queues)) if i != taker and self._queues[i]),
                        key=lambda i: (-len(self._queues[i]), i))
        for owner in owners:
            queue = self._queues[owner]
            for position in range(len(queue) - 1, -1, -1):  # the last first: the owner keeps its next ones
                if self._scene_of[queue[position]] in self.built[taker]:
                    return queue.pop(position)
            if len(queue) >= STEAL_NEW_SCENE_AT_LEAST:
                return queue.pop()
        return None
