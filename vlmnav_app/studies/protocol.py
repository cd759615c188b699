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

What is checked where. The file's shape is a schema, msgspec structs (`StudyFile`, `BlockTable`,
`EpisodeTable`) decoded in one `msgspec.convert` of tomllib's dict: no unknown key, each value's
type (strictly: no "5" for 5, no 1 for true), the allowed values (Literals), the number ranges,
text lengths, non-blank text, the characters of a name or code; `file_schema.schema_error` says msgspec's
error in this file's words, naming the key by its path (`blocks[1].episodes[0]: seed ...`).
Code checks what a schema cannot say: which keys a block of each kind may use, episodes or
episode_file + episode_ids, unique block names, repeat_probes needing probes, the counts against
`ProtocolLimits` (a run-time parameter), the episode file through the evaluation's reader, a
finite start; and it strips the text that was stripped before the schema.
"""

from __future__ import annotations

import math
import os
import re
import stat
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, get_args

import msgspec
from msgspec import UNSET, Meta, Struct, UnsetType

from vlmnav_app.defaults import MAX_STEPS
from vlmnav_app.errors import UserError
from vlmnav_app.file_schema import schema_error
from vlmnav_app.evaluation.episode_io import load_episode_set
from vlmnav_app.evaluation.resources import episode_seed
from vlmnav_app.evaluation.runner import bundled_episodes_dir
from vlmnav_app.scenes.catalog import is_scene_file

from .assignment import block_order

Condition = Literal["blind", "suggest", "human"]  # "human": an episode block (no model)
DecisionCondition = Literal["blind", "suggest"]  # what a decisions block may say
CONDITIONS: tuple[DecisionCondition, ...] = get_args(DecisionCondition)
BlockKind = Literal["decisions", "episode"]
EPISODE_BLOCK_ONLY = ("teleop", "max_steps", "episode_file", "episode_ids")
Showable = Literal["map", "3d", "distance"]  # what a block may show beyond what the model receives
MAX_TEXT = 4000
CODE_PATTERN = re.compile(r"[A-Za-z0-9_-]{1,32}")
CODE_WORDS = "1-32 characters of A-Z a-z 0-9 _ -"
START_WORDS = "[x, y, yaw_degrees]"

# -- the file's shape ------------------------------------------------------------------------------
# A Meta's description is what an error says the value must be, where its type does not say it
# (schema_error). msgspec searches for a `pattern` (re.search), hence the anchors.

NONBLANK = r"\S"  # text that is stripped must not strip to nothing
Line40 = Annotated[str, Meta(max_length=40, pattern=NONBLANK)]
Line200 = Annotated[str, Meta(max_length=200, pattern=NONBLANK)]
Name = Annotated[str, Meta(pattern=rf"\A{CODE_PATTERN.pattern}\Z", description=CODE_WORDS)]
# surrounding white space is stripped; empty: a random code per participant
Code = Annotated[str, Meta(pattern=rf"\A\s*(?:{CODE_PATTERN.pattern}\s*)?\Z", description=CODE_WORDS)]
Model = Annotated[str, Meta(max_length=200, pattern=rf"\A\Z|{NONBLANK}")]  # "": the backend's default
EpisodeIds = Annotated[list[Annotated[str, Meta(min_length=1)]],
                       Meta(min_length=1, description="a list of episode ids (non-empty strings)")]
EpisodeFile = Annotated[str, Meta(pattern=NONBLANK, description="the name of an eval episode file")]
Start = Annotated[tuple[float, float, float], Meta(description=START_WORDS)]  # an int is taken as a float


class EpisodeTable(Struct, forbid_unknown_fields=True):
    scene: Line200
    goal: Line200
    seed: Annotated[int, Meta(ge=0, le=2**31 - 1)] = 0
    start: Start | UnsetType = UNSET


class BlockTable(Struct, forbid_unknown_fields=True):
    """Both kinds' keys; which kind may use which is code's (_block, _episode_block), in words of
    its own. UNSET: the key is not in the file (condition is needed, reveal true, for decisions)."""

    name: Name
    kind: BlockKind = "decisions"
    condition: DecisionCondition | UnsetType = UNSET
    reveal: bool | UnsetType = UNSET
    episodes: list[EpisodeTable] | UnsetType = UNSET
    show: list[Showable] = []
    teleop: bool | UnsetType = UNSET
    max_steps: Annotated[int, Meta(ge=1, le=500)] | UnsetType = UNSET  # UNSET: the episode set's budget
    episode_file: EpisodeFile | UnsetType = UNSET
    episode_ids: EpisodeIds | UnsetType = UNSET


class StudyFile(Struct, forbid_unknown_fields=True):
    blocks: list[BlockTable]
    title: Line200 = "VLMnav study"
    instructions: Annotated[str, Meta(max_length=MAX_TEXT)] = ""  # may be empty; kept as written
    completion_code: Code = ""
    method: Line40 = "vlmnav"
    vlm: Line40 = "oracle"
    model: Model = ""
    decisions_per_episode: Annotated[int, Meta(ge=1, le=100)] = 5
    probes: list[EpisodeTable] = []
    repeat_probes: bool = False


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
    try:
        study = msgspec.convert(data, StudyFile)  # strict: no "5" for 5, no 1 for true
    except msgspec.ValidationError as error:
        raise schema_error(error, StudyFile, where) from None
    if not 1 <= len(study.blocks) <= limits.max_blocks:
        raise UserError(f"{where}: a study needs 1 to {limits.max_blocks} [[blocks]]")
    blocks = tuple(_block(b, f"{where}: blocks[{i}]", limits, base_dir) for i, b in enumerate(study.blocks))
    names = [b.name for b in blocks]
    if len(set(names)) != len(names) or "probe" in names:
        raise UserError(f"{where}: block names must be unique and not 'probe'")
    if len(study.probes) > limits.max_probes:
        raise UserError(f"{where}: at most {limits.max_probes} [[probes]] (each is one more decision for every "
                        "participant)")
    if study.repeat_probes and not study.probes:
        raise UserError(f"{where}: repeat_probes = true needs [[probes]] to repeat")
    return StudyProtocol(
        title=study.title.strip(), instructions=study.instructions, completion_code=study.completion_code.strip(),
        method=study.method.strip(), vlm=study.vlm.strip(), model=study.model.strip() or None,
        decisions_per_episode=study.decisions_per_episode, blocks=blocks,
        probes=tuple(_episode(p, f"{where}: probes[{i}]") for i, p in enumerate(study.probes)),
        repeat_probes=study.repeat_probes,
    )


def _block(block: BlockTable, where: str, limits: ProtocolLimits, base_dir: Path | None) -> Block:
    if block.kind == "episode":
        return _episode_block(block, where, limits, base_dir)
    for key in EPISODE_BLOCK_ONLY:
        if getattr(block, key) is not UNSET:
            raise UserError(f'{where}: {key} is for kind = "episode" blocks only')
    if isinstance(block.condition, UnsetType):  # the schema allows it out: an episode block has none
        raise UserError(f"{where}: condition must be one of {', '.join(CONDITIONS)}")
    return Block(name=block.name, condition=block.condition, reveal=block.reveal is not False,  # true if left out
                 show=frozenset(block.show), episodes=_episodes(block.episodes, where, limits))


def _episode_block(block: BlockTable, where: str, limits: ProtocolLimits, base_dir: Path | None) -> Block:
    """A human baseline block: whole episodes driven by the person, the model not asked."""
    for key in ("condition", "reveal"):
        if getattr(block, key) is not UNSET:
            raise UserError(f'{where}: {key} is for decision blocks; a kind = "episode" block never asks the model')
    if block.episode_file is not UNSET or block.episode_ids is not UNSET:
        if block.episodes is not UNSET:
            raise UserError(f"{where}: give either episodes or episode_file + episode_ids, not both")
        episodes, task, source = _file_episodes(block, where, limits, base_dir)
    else:
        episodes, task, source = _episodes(block.episodes, where, limits), "objectnav", None
    max_steps = MAX_STEPS[task] if isinstance(block.max_steps, UnsetType) else block.max_steps
    return Block(name=block.name, condition="human", reveal=False, episodes=episodes, show=frozenset(block.show),
                 kind="episode", teleop=block.teleop is True, max_steps=max_steps, episode_file=source)


def _episodes(tables: list[EpisodeTable] | UnsetType, where: str, limits: ProtocolLimits) -> tuple[EpisodeSpec, ...]:
    if isinstance(tables, UnsetType):  # optional in the schema: an episode block may name a file instead
        raise UserError(f"{where}: episodes must be a list of tables ([[episodes]])")
    if not 1 <= len(tables) <= limits.max_episodes:
        raise UserError(f"{where}: a block needs 1 to {limits.max_episodes} episodes")
    return tuple(_episode(e, f"{where}.episodes[{i}]") for i, e in enumerate(tables))


def _episode(table: EpisodeTable, where: str) -> EpisodeSpec:
    start = None if isinstance(table.start, UnsetType) else table.start
    if start is not None and not all(math.isfinite(v) for v in start):  # TOML has nan and inf
        raise UserError(f"{where}: start must be {START_WORDS}")
    return EpisodeSpec(scene=table.scene.strip(), goal=table.goal.strip(), seed=table.seed, start=start)


def _file_episodes(block: BlockTable, where: str, limits: ProtocolLimits, base_dir: Path | None):
    """The named episodes of an eval episode file, read by the evaluation's reader."""
    name, ids = block.episode_file, block.episode_ids
    if isinstance(name, UnsetType):
        raise UserError(f"{where}: episode_file must name an eval episode file (episode_ids needs one)")
    if isinstance(ids, UnsetType):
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
