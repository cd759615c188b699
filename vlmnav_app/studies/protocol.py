"""A study protocol: `serve --study FILE.toml` (format in docs/STUDIES.md, example in
studies/example.toml).

A study is blocks of episodes (scene, goal, start), each block with a condition:

- `blind`: the human picks first; the VLM's answer is computed beforehand (no wait after the
  click) and shown only afterwards, and only if the block says `reveal = true`;
- `suggest`: the VLM's choice is shown first, the human accepts or overrides it.

Blocks are assigned to participants in a counterbalanced order (assignment.py). Probes are
fixed observations (scene, goal, start) that every participant sees, blind and unrevealed, after
the blocks: one decision each, for human-human agreement; with `repeat_probes = true` every
probe is shown a second time, after all of them (intra-rater agreement). Everything here is
checked when the file is read; a mistake is one line naming the key. Starts are checked against
their scenes at start-up (poses.py, from host.check_protocol).

A study file comes from outside, so reading it is bounded (`ProtocolLimits`): it must be a
regular file (checked before opening: a FIFO would block, a symlink to /dev/zero be read
forever) of at most `max_file_bytes`; TOML nesting too deep for the parser is one line; a
study has at most `max_blocks` blocks of at most `max_episodes` episodes, and `max_probes` probes.
"""

from __future__ import annotations

import math
import os
import re
import stat
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from vlmnav_app.errors import UserError

from .assignment import block_order

Condition = Literal["blind", "suggest"]
CONDITIONS: tuple[Condition, ...] = ("blind", "suggest")
MAX_TEXT = 4000
CODE_PATTERN = re.compile(r"[A-Za-z0-9_-]{1,32}")
SHOWABLE = ("map", "3d", "distance")  # what a block may show beyond what the model receives


@dataclass(frozen=True)
class ProtocolLimits:
    max_file_bytes: int = 256 * 1024  # the example is 2 KB; 12 blocks of 50 episodes about 60 KB
    max_blocks: int = 12
    max_episodes: int = 50  # per block
    max_probes: int = 50  # each is one more decision for every participant


LIMITS = ProtocolLimits()


@dataclass(frozen=True)
class EpisodeSpec:
    scene: str
    goal: str
    seed: int = 0
    start: tuple[float, float, float] | None = None  # x, y (m), yaw (degrees); None: seed's start


@dataclass(frozen=True)
class Block:
    name: str
    condition: Condition
    reveal: bool  # blind: show the VLM's choice after the human chose
    episodes: tuple[EpisodeSpec, ...]
    # Beyond what the model receives (information parity, studies/page.py): SHOWABLE's names.
    show: frozenset[str] = frozenset()


@dataclass(frozen=True)
class StudyItem:
    """One episode of one participant's run, in order."""

    kind: Literal["block", "probe"]
    block: str  # the block's name; "probe" for probes
    condition: Condition
    reveal: bool
    episode: EpisodeSpec
    index: int  # position in the participant's run
    probe: int | None = None  # which probe (the same for every participant)
    decisions: int | None = None  # probes: one decision
    repeat: int = 0  # probes: 0 the first showing, 1 the second (repeat_probes)
    show: frozenset[str] = frozenset()  # the block's `show` (probes: nothing beyond parity)


@dataclass(frozen=True)
class StudyProtocol:
    title: str
    instructions: str
    completion_code: str
    method: str
    vlm: str
    model: str | None
    decisions_per_episode: int
    blocks: tuple[Block, ...]
    probes: tuple[EpisodeSpec, ...]
    repeat_probes: bool = False

    def items_for(self, participant_index: int) -> list[StudyItem]:
        """The participant's episodes: blocks in their Latin-square order, then the probes."""
        items: list[StudyItem] = []
        for b in block_order(participant_index, len(self.blocks)):
            block = self.blocks[b]
            for episode in block.episodes:
                items.append(StudyItem("block", block.name, block.condition, block.reveal, episode, len(items),
                                       show=block.show))
        # The second showing comes after every probe was seen once, in the same order, so the
        # same view is never shown twice in a row.
        for repeat in range(2 if self.repeat_probes else 1):
            for number, episode in enumerate(self.probes):
                items.append(StudyItem("probe", "probe", "blind", False, episode, len(items), probe=number,
                                       decisions=1, repeat=repeat))
        return items

    def to_json(self) -> dict:
        return {"title": self.title, "method": self.method, "vlm": self.vlm, "model": self.model,
                "decisions_per_episode": self.decisions_per_episode,
                "blocks": [{"name": b.name, "condition": b.condition, "reveal": b.reveal,
                            "episodes": len(b.episodes), "show": sorted(b.show)} for b in self.blocks],
                "probes": len(self.probes), "repeat_probes": self.repeat_probes}


def load_protocol(path: Path, limits: ProtocolLimits = LIMITS) -> StudyProtocol:
    path = Path(path)
    try:
        data = tomllib.loads(read_study_file(path, limits))
    except UnicodeDecodeError as error:
        raise UserError(f"cannot read the study file {path}: {error}") from None
    except tomllib.TOMLDecodeError as error:
        raise UserError(f"{path}: not valid TOML: {error}") from None
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise UserError(f"{path}: nested too deeply to be a study file") from None
    return parse_protocol(data, str(path), limits)


def read_study_file(path: Path, limits: ProtocolLimits = LIMITS) -> str:
    """The file's text, if it is a regular file of at most `limits.max_file_bytes` (the kind
    is checked before opening: open() on a FIFO blocks until a writer comes)."""
    try:
        info = os.stat(path)  # follows symlinks: a link to /dev/zero is a device
    except FileNotFoundError:
        raise UserError(f"no study file {path}") from None
    except OSError as error:
        raise UserError(f"cannot read the study file {path}: {error.strerror}") from None
    if not stat.S_ISREG(info.st_mode):
        raise UserError(f"{path}: not a regular file (a directory, a device or a pipe?)")
    if info.st_size > limits.max_file_bytes:
        raise UserError(f"{path}: {info.st_size:,} bytes, more than the {limits.max_file_bytes:,} a study file "
                        "may have")
    try:
        # O_NONBLOCK: should the path have been swapped for a FIFO since the check, open()
        # returns at once instead of waiting for a writer (and the read finds nothing)
        descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        with os.fdopen(descriptor, "rb") as handle:
            raw = handle.read(limits.max_file_bytes + 1)
    except OSError as error:
        raise UserError(f"cannot read the study file {path}: {error.strerror}") from None
    if len(raw) > limits.max_file_bytes:
        raise UserError(f"{path}: more than the {limits.max_file_bytes:,} bytes a study file may have")
    return raw.decode("utf-8")


def parse_protocol(data: dict, where: str = "study", limits: ProtocolLimits = LIMITS) -> StudyProtocol:
    _only(data, {"title", "instructions", "completion_code", "method", "vlm", "model",
                 "decisions_per_episode", "blocks", "probes", "repeat_probes"}, where)
    blocks = _list(data, "blocks", where)
    if not 1 <= len(blocks) <= limits.max_blocks:
        raise UserError(f"{where}: a study needs 1 to {limits.max_blocks} [[blocks]]")
    parsed = tuple(_block(b, f"{where}: blocks[{i}]", limits) for i, b in enumerate(blocks))
    names = [b.name for b in parsed]
    if len(set(names)) != len(names) or "probe" in names:
        raise UserError(f"{where}: block names must be unique and not 'probe'")
    probe_tables = _list(data, "probes", where, required=False)
    if len(probe_tables) > limits.max_probes:
        raise UserError(f"{where}: at most {limits.max_probes} [[probes]] (each is one more decision for every "
                        "participant)")
    probes = tuple(_episode(p, f"{where}: probes[{i}]") for i, p in enumerate(probe_tables))
    repeat_probes = data.get("repeat_probes", False)
    if not isinstance(repeat_probes, bool):
        raise UserError(f"{where}: repeat_probes must be true or false")
    if repeat_probes and not probes:
        raise UserError(f"{where}: repeat_probes = true needs [[probes]] to repeat")
    decisions = _int(data.get("decisions_per_episode", 5), f"{where}: decisions_per_episode", 1, 100)
    code = str(data.get("completion_code", "")).strip()
    if code and not CODE_PATTERN.fullmatch(code):
        raise UserError(f"{where}: completion_code must be 1-32 characters of A-Z a-z 0-9 _ -")
    return StudyProtocol(
        title=_text(data.get("title", "VLMnav study"), f"{where}: title", 200),
        instructions=_text(data.get("instructions", ""), f"{where}: instructions", MAX_TEXT),
        completion_code=code, method=_text(data.get("method", "vlmnav"), f"{where}: method", 40),
        vlm=_text(data.get("vlm", "oracle"), f"{where}: vlm", 40),
        model=(_text(data["model"], f"{where}: model", 200) if data.get("model") else None),
        decisions_per_episode=decisions, blocks=parsed, probes=probes, repeat_probes=repeat_probes,
    )


def _block(data: Any, where: str, limits: ProtocolLimits) -> Block:
    if not isinstance(data, dict):
        raise UserError(f"{where}: must be a table")
    _only(data, {"name", "condition", "reveal", "episodes", "show"}, where)
    condition = data.get("condition")
    if condition not in CONDITIONS:
        raise UserError(f"{where}: condition must be one of {', '.join(CONDITIONS)}")
    episodes = _list(data, "episodes", where)
    if not 1 <= len(episodes) <= limits.max_episodes:
        raise UserError(f"{where}: a block needs 1 to {limits.max_episodes} episodes")
    reveal = data.get("reveal", True)
    if not isinstance(reveal, bool):
        raise UserError(f"{where}: reveal must be true or false")
    show = data.get("show", [])
    if not (isinstance(show, list) and all(v in SHOWABLE for v in show)):
        raise UserError(f"{where}: show must be a list of {', '.join(repr(v) for v in SHOWABLE)}")
    return Block(name=_text(data.get("name", ""), f"{where}: name", 40, pattern=CODE_PATTERN),
                 condition=condition, reveal=reveal, show=frozenset(show),
                 episodes=tuple(_episode(e, f"{where}.episodes[{i}]") for i, e in enumerate(episodes)))


def _episode(data: Any, where: str) -> EpisodeSpec:
    if not isinstance(data, dict):
        raise UserError(f"{where}: must be a table")
    _only(data, {"scene", "goal", "seed", "start"}, where)
    start = data.get("start")
    if start is not None:
        if not (isinstance(start, list) and len(start) == 3 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in start)):
            raise UserError(f"{where}: start must be [x, y, yaw_degrees]")
        start = tuple(float(v) for v in start)
    return EpisodeSpec(scene=_text(data.get("scene", ""), f"{where}: scene", 200),
                       goal=_text(data.get("goal", ""), f"{where}: goal", 200),
                       seed=_int(data.get("seed", 0), f"{where}: seed", 0, 2**31 - 1), start=start)


def _only(data: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise UserError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})")


def _list(data: dict, key: str, where: str, required: bool = True) -> list:
    value = data.get(key, None if required else [])
    if not isinstance(value, list):
        raise UserError(f"{where}: {key} must be a list of tables ([[{key}]])")
    return value


def _text(value: Any, where: str, limit: int, pattern: re.Pattern | None = None) -> str:
    if not isinstance(value, str) or not value.strip() and limit < MAX_TEXT:
        raise UserError(f"{where} must be a non-empty string")
    if len(value) > limit:
        raise UserError(f"{where} is longer than {limit} characters")
    if pattern is not None and not pattern.fullmatch(value):
        raise UserError(f"{where} must be 1-32 characters of A-Z a-z 0-9 _ -")
    return value.strip() if limit < MAX_TEXT else value


def _int(value: Any, where: str, low: int, high: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
        raise UserError(f"{where} must be a whole number from {low} to {high}")
    return value
