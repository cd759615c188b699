"""Which order of blocks a participant gets: the sequences of a Williams design, one per
participant in order of arrival (participant k gets sequence k mod the number of sequences).

Williams (1949): each block appears in each position equally often, and each block is
immediately followed by every other block equally often, which balances first-order carry-over
(what a block leaves behind in the next one: practice, fatigue, anchoring on the VLM).

- even n: one square of n sequences, the cyclic shifts of the first row 0, 1, n-1, 2, n-2, ...;
  every ordered pair of different blocks is adjacent exactly once;
- odd n: no single n x n square can balance (n(n-1) ordered pairs over n(n-1) adjacent places
  would need each once, which is impossible for odd n), so the design is two squares, 2n
  sequences: the cyclic shifts of that first row and the same sequences reversed. Every ordered
  pair is then adjacent exactly twice, and each block is in each position twice.
  A study with an odd number of blocks is balanced after every 2n participants.
"""

from __future__ import annotations


def williams_first_row(n: int) -> list[int]:
    """0, 1, n-1, 2, n-2, ...: the first row of a Williams square."""
    row, low, high = [0], 1, n - 1
    while len(row) < n:
        row.append(low)
        low += 1
        if len(row) < n:
            row.append(high)
            high -= 1
    return row


def williams_design(n: int) -> list[list[int]]:
    """The design's sequences of block indices: n of them for even n, 2n for odd n."""
    if n < 1:
        raise ValueError("a Williams design needs at least one block")
    first = williams_first_row(n)
    square = [[(value + shift) % n for value in first] for shift in range(n)]
    if n % 2 == 0 or n == 1:
        return square
    return square + [row[::-1] for row in square]


def block_order(participant_index: int, n_blocks: int) -> list[int]:
    """The block order of the participant who arrived `participant_index`-th (0-based)."""
    design = williams_design(n_blocks)
    return design[participant_index % len(design)]
