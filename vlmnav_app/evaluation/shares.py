"""Which worker process runs which episodes: each gets its own share of the scenes.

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
