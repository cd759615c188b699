"""Which worker process runs which episodes: each gets its own share of the scenes.

A worker builds a scene (its pybullet world, textures and scene maps) the first time one of its
episodes needs it, so a worker that is handed episodes of every scene builds every scene. Shares
keep a scene in one worker; only when there are fewer scenes than workers is a scene split, so
that no worker sits idle (then two workers build that scene). Within a share the episodes keep
the run's order.

Scenes rarely split evenly (5 scenes' episodes onto 2 workers are 3 scenes' against 2), so the
run's episodes in flight (`--workers W --concurrency N`: W x N) are divided among the shares by
their size: with N in each, the larger share's last episodes would run a round of their own
while the other worker sat idle (64 episodes, shares of 39 and 25, 32 at once in each: 7
episodes' whole second round with 57 slots empty).
"""

from __future__ import annotations

from typing import Mapping, Sequence


def scene_shares(todo: Sequence[str], scene_of: Mapping[str, str], workers: int) -> list[list[str]]:
    """Split the episode ids `todo` into at most `workers` non-empty shares, by scene."""
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    groups: dict[str, list[str]] = {}
    for episode_id in todo:
        groups.setdefault(scene_of[episode_id], []).append(episode_id)
    units = list(groups.values())
    # Fewer scenes than workers: halve the largest group until every worker has work.
    while len(units) < workers:
        largest = max(units, key=len, default=[])
        if len(largest) < 2:
            break
        units.remove(largest)
        half = (len(largest) + 1) // 2
        units += [largest[:half], largest[half:]]
    # Largest first onto the least-loaded share (ties by share index): balanced by episodes.
    shares: list[list[str]] = [[] for _ in range(min(workers, len(units)))]
    for unit in sorted(units, key=len, reverse=True):
        min(shares, key=len).extend(unit)
    position = {episode_id: i for i, episode_id in enumerate(todo)}
    return [sorted(share, key=position.__getitem__) for share in shares]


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
