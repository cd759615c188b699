"""A study protocol: `serve --study FILE.toml` (format in docs/STUDIES.md, example in
studies/example.toml).

A study is blocks of episodes (scene, goal, start), each block with a condition:

- `blind`: the human picks first; the VLM's answer is computed beforehand (no wait after the
  click) and shown only afterwards, and only if the block says `reveal = true`;
- `suggest`: the VLM's choice is shown first, the human accepts or overrides it.

A block of `kind = "episode"` is a human baseline (Habitat-Web's): the participant drives whole
episodes through the method's candidate arrows (and Stop here, and teleop if the block allows it),
the model is not asked, and the report gives human SR / SPL / steps beside an eval run's on the
same episodes. Its episodes are written inline or named in an eval episode file
(`episode_file` + `episode_ids`, read with the evaluation's own reader, so starts, goals and
seeds are eval's).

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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from vlmnav_app.defaults import MAX_STEPS
from vlmnav_app.errors import UserError
from vlmnav_app.evaluation.episode_io import load_episode_set
from vlmnav_app.evaluation.resources import episode_seed
from vlmnav_app.evaluation.runner import bundled_episodes_dir
from vlmnav_app.scenes.catalog import is_scene_file

from .assignment import block_order

Condition = Literal["blind", "suggest", "human"]  # "human": an episode block (no model)
CONDITIONS: tuple[Condition, ...] = ("blind", "suggest")  # what a decisions block may say
BlockKind = Literal["decisions", "episode"]
BLOCK_KINDS: tuple[BlockKind, ...] = ("decisions", "episode")
EPISODE_BLOCK_ONLY = ("teleop", "max_steps", "episode_file", "episode_ids")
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
    # From an eval episode file (episode blocks): its id and the evaluation's own Episode (start
    # pose in radians, goal spec, scene), used as eval uses them; None for inline episodes.
    episode_id: str | None = None
    source: Any = field(default=None, compare=False, repr=False)  # evaluation.episode_set.Episode


@dataclass(frozen=True)
class Block:
    name: str
    condition: Condition
    reveal: bool  # blind: show the VLM's choice after the human chose
    episodes: tuple[EpisodeSpec, ...]
    # Beyond what the model receives (information parity, studies/page.py): SHOWABLE's names.
    show: frozenset[str] = frozenset()
    kind: BlockKind = "decisions"
    teleop: bool = False  # episode blocks: free teleop moves allowed
    max_steps: int | None = None  # episode blocks: the step budget (the episode set's / eval's)
    episode_file: str | None = None  # episode blocks: the eval episode file the episodes come from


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
    block_kind: BlockKind = "decisions"  # "episode": the person drives the whole episode
    teleop: bool = False
    max_steps: int | None = None  # episode blocks' step budget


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
                                       show=block.show, block_kind=block.kind, teleop=block.teleop,
                                       max_steps=block.max_steps))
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
                "blocks": [_block_json(b) for b in self.blocks],
                "probes": len(self.probes), "repeat_probes": self.repeat_probes}


def _block_json(block: Block) -> dict:
    data = {"name": block.name, "condition": block.condition, "reveal": block.reveal,
            "episodes": len(block.episodes), "show": sorted(block.show)}
    if block.kind == "episode":  # decision blocks' entries stay as they were
        data.update(kind="episode", teleop=block.teleop, max_steps=block.max_steps,
                    episode_file=block.episode_file, episode_ids=[e.episode_id for e in block.episodes])
    return data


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
    return parse_protocol(data, str(path), limits, base_dir=path.parent)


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


def parse_protocol(data: dict, where: str = "study", limits: ProtocolLimits = LIMITS,
                   base_dir: Path | None = None) -> StudyProtocol:
    """`base_dir`: the study file's folder (an `episode_file` is looked for there too)."""
    _only(data, {"title", "instructions", "completion_code", "method", "vlm", "model",
                 "decisions_per_episode", "blocks", "probes", "repeat_probes"}, where)
    blocks = _list(data, "blocks", where)
    if not 1 <= len(blocks) <= limits.max_blocks:
        raise UserError(f"{where}: a study needs 1 to {limits.max_blocks} [[blocks]]")
    parsed = tuple(_block(b, f"{where}: blocks[{i}]", limits, base_dir) for i, b in enumerate(blocks))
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


def _block(data: Any, where: str, limits: ProtocolLimits, base_dir: Path | None = None) -> Block:
    if not isinstance(data, dict):
        raise UserError(f"{where}: must be a table")
    kind = data.get("kind", "decisions")
    if kind not in BLOCK_KINDS:
        raise UserError(f"{where}: kind must be one of {', '.join(BLOCK_KINDS)}")
    if kind == "episode":
        return _episode_block(data, where, limits, base_dir)
    _only(data, {"name", "condition", "reveal", "episodes", "show", "kind"} | set(EPISODE_BLOCK_ONLY), where)
    for key in EPISODE_BLOCK_ONLY:
        if key in data:
            raise UserError(f'{where}: {key} is for kind = "episode" blocks only')
    condition = data.get("condition")
    if condition not in CONDITIONS:
        raise UserError(f"{where}: condition must be one of {', '.join(CONDITIONS)}")
    episodes = _list(data, "episodes", where)
    if not 1 <= len(episodes) <= limits.max_episodes:
        raise UserError(f"{where}: a block needs 1 to {limits.max_episodes} episodes")
    reveal = data.get("reveal", True)
    if not isinstance(reveal, bool):
        raise UserError(f"{where}: reveal must be true or false")
    return Block(name=_text(data.get("name", ""), f"{where}: name", 40, pattern=CODE_PATTERN),
                 condition=condition, reveal=reveal, show=_show(data, where),
                 episodes=tuple(_episode(e, f"{where}.episodes[{i}]") for i, e in enumerate(episodes)))


def _show(data: dict, where: str) -> frozenset[str]:
    show = data.get("show", [])
    if not (isinstance(show, list) and all(v in SHOWABLE for v in show)):
        raise UserError(f"{where}: show must be a list of {', '.join(repr(v) for v in SHOWABLE)}")
    return frozenset(show)


def _episode_block(data: dict, where: str, limits: ProtocolLimits, base_dir: Path | None) -> Block:
    """A human baseline block: whole episodes driven by the person, the model not asked."""
    for key in ("condition", "reveal"):
        if key in data:
            raise UserError(f'{where}: {key} is for decision blocks; a kind = "episode" block never asks the model')
    _only(data, {"name", "kind", "episodes", "show", "teleop", "max_steps", "episode_file", "episode_ids"}, where)
    teleop = data.get("teleop", False)
    if not isinstance(teleop, bool):
        raise UserError(f"{where}: teleop must be true or false")
    name = _text(data.get("name", ""), f"{where}: name", 40, pattern=CODE_PATTERN)
    if "episode_file" in data or "episode_ids" in data:
        if "episodes" in data:
            raise UserError(f"{where}: give either episodes or episode_file + episode_ids, not both")
        episodes, task, source = _file_episodes(data, where, limits, base_dir)
    else:
        tables = _list(data, "episodes", where)
        if not 1 <= len(tables) <= limits.max_episodes:
            raise UserError(f"{where}: a block needs 1 to {limits.max_episodes} episodes")
        episodes = tuple(_episode(e, f"{where}.episodes[{i}]") for i, e in enumerate(tables))
        task, source = "objectnav", None
    max_steps = data.get("max_steps", MAX_STEPS[task])
    max_steps = _int(max_steps, f"{where}: max_steps", 1, 500)
    return Block(name=name, condition="human", reveal=False, episodes=episodes, show=_show(data, where),
                 kind="episode", teleop=teleop, max_steps=max_steps, episode_file=source)


def _file_episodes(data: dict, where: str, limits: ProtocolLimits, base_dir: Path | None):
    """The named episodes of an eval episode file, read by the evaluation's reader."""
    name = data.get("episode_file")
    if not isinstance(name, str) or not name.strip():
        raise UserError(f"{where}: episode_file must name an eval episode file (episode_ids needs one)")
    ids = data.get("episode_ids")
    if not (isinstance(ids, list) and ids and all(isinstance(i, str) and i for i in ids)):
        raise UserError(f"{where}: episode_ids must be a list of episode ids from {name}")
    if len(ids) > limits.max_episodes:
        raise UserError(f"{where}: a block needs 1 to {limits.max_episodes} episodes")
    if len(set(ids)) != len(ids):
        raise UserError(f"{where}: episode_ids names an episode twice")
    path = find_episode_file(name, base_dir)
    try:
        episode_set = load_episode_set(path)
    except UserError as error:
        raise UserError(f"{where}: episode_file: {error}") from None
    if episode_set.task != "objectnav":
        raise UserError(f"{where}: episode_file {name} holds {episode_set.task} episodes; an episode block runs "
                        "ObjectNav episodes (one goal each)")
    by_id = {e.id: e for e in episode_set.episodes}
    unknown = [i for i in ids if i not in by_id]
    if unknown:
        raise UserError(f"{where}: episode_ids: {unknown[0]!r} is not an episode of {name} "
                        f"({len(by_id)} episodes, e.g. {next(iter(by_id), '?')!r})")
    specs = []
    for episode_id in ids:
        episode = by_id[episode_id]
        # a scene file is relative to the episode file's folder, as eval reads it
        scene = str((path.parent / episode.scene).resolve()) if is_scene_file(episode.scene) \
            and not Path(episode.scene).is_absolute() else episode.scene
        goal = episode.goals[0]
        start = (episode.start.x, episode.start.y, math.degrees(episode.start.yaw))
        # eval's seed for this episode (EvalSettings.seed 0): the same reset as an eval run
        specs.append(EpisodeSpec(scene=scene, goal=goal.text or goal.category, seed=episode_seed(0, episode_id),
                                 start=start, episode_id=episode_id, source=episode))
    return tuple(specs), episode_set.task, name


def find_episode_file(name: str, base_dir: Path | None) -> Path:
    """`name` as given (from the working directory, as `eval --episode-file`), else next to the
    study file, else the bundled episode sets (`episodes/objectnav_v1.json`)."""
    given = Path(name)
    candidates = [given]
    if base_dir is not None and not given.is_absolute():
        candidates.append(Path(base_dir) / given)
    if not given.is_absolute():
        candidates += [bundled_episodes_dir().parent / given, bundled_episodes_dir() / given.name]
    return next((c for c in candidates if c.is_file()), given)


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
