"""Every number of the VLMnav method and its baselines, with the paper's / public code's default.

Angles are radians in code; a setting given in degrees carries a `_deg` suffix and is converted
where it is read (the `..._rad` properties). Where a default deviates from the paper or its public
code, the comment beside it says so and why. docs/METHOD.md explains the choices at length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, is_dataclass, replace
from typing import Any, Literal

from vlmnav_app.plugins import NAVIGABILITY_MODES

NavigabilityMode = str  # a name registered in vlmnav_app.plugins.NAVIGABILITY_MODES
TurnAroundPolicy = Literal["cooldown", "when_stuck", "always", "never"]
AfterFirstYes = Literal["fixed_navigable", "fixed"]
FallbackPolicy = Literal["longest_unexplored", "turn_around", "stay"]


@dataclass(frozen=True)
class NavigabilitySettings:
    """Depth image -> floor mask -> free distance r per direction theta (paper section 3.1)."""

    # "footprint" (default, ours): obstacles and unseen space in a top-down grid, inflated by the
    # agent's radius; "ray" (the paper's code): one-pixel rays in the image; "floor-seg": the
    # instance mask's "floor" category instead of depth (the paper's Segformer ablation), rays as
    # in "ray", distances from the floor plane. The default deviates from the paper because
    # one-pixel rays ignore the 0.17 m body (REFERENCE.md section 1).
    mode: NavigabilityMode = NAVIGABILITY_MODES.default  # "footprint"
    num_directions: int = 60  # code: num_theta
    direction_span: float = 1.5  # directions cover +-direction_span * hfov/2 (code: 1.5)
    probe_distance_m: float = 2.0  # a direction is usable iff its floor point this far is in view
    floor_height_tolerance: float = 0.2  # code: navigability_height_threshold
    floor_offset: float = 0.04  # code compares heights with (floor height - 0.04 m)
    # "ray" / "floor-seg": the obstacle is the first `window` consecutive samples holding at
    # most `max_floor_in_window` floor pixels (code: 4 and 2), and an obstacle within the first
    # `min_free_samples` samples means r = 0 (code: 5).
    window: int = 4
    max_floor_in_window: int = 2
    min_free_samples: int = 5
    # "footprint" only.
    agent_radius: float = 0.17  # paper: cylinder of radius 0.17 m
    agent_height: float = 1.5  # points higher than this cannot hit the agent
    # Footprint: a point higher than this is an obstacle even inside the paper's floor band (which
    # reaches 0.16 m, so lamp bases and low plinths pass as floor); the simulator's body is
    # blocked by anything on the floor (3 cm lamp bases too). Raise it with depth noise.
    footprint_floor_max_height: float = 0.02
    clearance_margin: float = 0.03  # added to the radius: covers the grid's quantisation
    # Ours: when the proposer has no move with this navigability (a pocket whose way out is a gap
    # only a few cm wider than the body, which the 5 cm grid cannot resolve), the moves are
    # proposed from the paper's one-pixel rays instead ("ray"; sliding takes the body through the
    # gap; the step record's navigability mode then reads "ray"). Footprint mode only. None: off
    # (only turns are offered there).
    stuck_fallback: NavigabilityMode | None = "ray"
    grid_cell_m: float = 0.05
    max_range_m: float = 5.0  # footprint r is capped here (the code's rays have no maximum)
    behind_m: float = 1.0  # how far behind the agent the top-down grid reaches
    bearing_bin_deg: float = 1.0  # bins for the camera's near blind zone (see navigability.py)
    # Unseen cells this close to the agent count as free (beside the body, where no pixel looks).
    unseen_free_radius_m: float = 0.5
    pixel_stride: int | None = None  # None: ceil(width / 320), so ~320 columns are used
    obstacle_min_points: int = 1  # points in a cell needed to call it an obstacle
    # Depth corruption applied before navigability (the paper's ZoeDepth ablation, measured with
    # a simple model instead): additive Gaussian noise (metres) and a fraction of pixels dropped.
    depth_noise_std: float = 0.0
    depth_dropout: float = 0.0
    depth_noise_seed: int = 0

    def __post_init__(self) -> None:
        if self.mode not in NAVIGABILITY_MODES:
            raise ValueError(f"navigability mode must be one of {', '.join(NAVIGABILITY_MODES.names())}, got {self.mode!r}")
        if self.num_directions < 1:
            raise ValueError("num_directions must be >= 1")
        if not 0.0 <= self.depth_dropout < 1.0:
            raise ValueError("depth_dropout must be in [0, 1)")
        if self.depth_noise_std < 0.0:
            raise ValueError("depth_noise_std must be >= 0")


@dataclass(frozen=True)
class MapSettings:
    """The top-down explored map (paper section 3.1; code: voxel map at 100 px/m)."""

    cell_m: float = 0.01  # code: 1 cm cells
    tile_cells: int = 256  # the map grows by tiles of tile_cells x tile_cells (never overflows)
    explore_fraction: float = 0.8  # each ray paints explored out to min(0.8 r, explore_max_m)
    explore_max_m: float = 1.7
    brush_m: float = 0.6  # code: voxel_ray_size 60 px at 1 cm
    # The "seen navigable" layer (drawn only, as the code's green voxels) reaches r - 0.5 m,
    # capped at seen_max_m so that a painted patch stays small.
    seen_offset_m: float = 0.5
    seen_max_m: float = 3.0
    probe_fraction: float = 0.8  # an action is probed at 0.8 r along it
    probe_offsets_m: tuple[float, ...] = (0.01, 0.02)  # a cross of 8 samples (+-1, +-2 cm)
    probe_min_explored: int = 3  # fewer explored samples than this -> unexplored


@dataclass(frozen=True)
class ProposerSettings:
    """A_initial -> A_final (paper section 3.2)."""

    # Spacing. The code computes 131/360 = 0.364 and uses it as radians (20.85 deg), times 0.9
    # for unexplored actions (18.8 deg) and times explore_bias = 4 for explored ones (83.4 deg).
    theta_delta_deg: float = 18.8
    theta_Delta_deg: float = 83.4
    explore_bias: bool = True  # False: every candidate is treated as explored-equal (history ablation)
    # When no candidate is unexplored, the code spaces explored candidates by its min_angle
    # (131/360 "rad" = 20.85 deg, without the 0.9 of theta_delta), not theta_Delta (the paper's
    # formula would leave 2-3 arrows). We use theta_delta's 18.8 deg there too (one fine spacing;
    # ObjectNav oracle 100% / SPL 0.567 vs 97.5% / 0.552 at the code's 20.85, docs/METHOD.md).
    all_explored_uses_delta: bool = True
    all_explored_spacing_deg: float = 18.8
    # The paper adds an explored action only theta_Delta away from EVERY action kept, unexplored
    # ones included ("to sufficiently cover all directions"); with usable directions spanning
    # about +-78 deg, one unexplored action near the middle then leaves no explored one at all:
    # the only options are that one move and turn-around (the oracle's back-and-forth,
    # docs/METHOD.md). False (ours): explored actions keep theta_Delta among themselves and
    # theta_delta from unexplored ones, so the bias towards unexplored space stays.
    explored_Delta_from_unexplored: bool = False
    clip_fraction: float = 2.0 / 3.0  # paper: 2/3 (code: 0.66)
    r_max: float = 1.7
    min_length: float = 0.75  # candidates of this length or less are dropped
    # Turn-around (action 0). "cooldown": offered unless the agent turned around in the last
    # `turn_around_cooldown - 1` steps, and always when no move is left (ours; the code's cooldown
    # without being stuck without options); "when_stuck": only when no move is left (the paper's
    # text); "always"; "never". See docs/METHOD.md.
    turn_around: TurnAroundPolicy = "cooldown"
    turn_around_cooldown: int = 3
    # Side turns (ours; neither the paper nor the code has them): when no move is offered and the
    # previous action already turned in place (turn-around or a side turn), two extra actions
    # rotate by +-side_turn_deg in place. Without them a pose that offers no move on both facings
    # flips 180 deg back and forth until the step limit (12 of 200 random starts, docs/METHOD.md).
    side_turns: bool = True
    side_turn_deg: float = 90.0

    def __post_init__(self) -> None:
        if not 0.0 < self.side_turn_deg < 180.0:
            raise ValueError(f"side_turn_deg must be in (0, 180), got {self.side_turn_deg}")

    @property
    def theta_delta_rad(self) -> float:
        return math.radians(self.theta_delta_deg)

    @property
    def theta_Delta_rad(self) -> float:
        return math.radians(self.theta_Delta_deg)

    @property
    def all_explored_spacing_rad(self) -> float:
        return math.radians(self.all_explored_spacing_deg)

    @property
    def side_turn_rad(self) -> float:
        return math.radians(self.side_turn_deg)


@dataclass(frozen=True)
class ProjectionSettings:
    """Drawing actions on the image (paper section 3.3). Sizes are for 1080 px images and scale
    with H/1080, as the code."""

    border_fraction: float = 0.04  # endpoints closer than 4% to a border are not drawn / offered
    line_width: float = 5.0
    circle_padding: float = 15.0
    outline_width: float = 2.0
    text_scale: float = 2.4
    text_thickness: float = 3.0
    turn_text_scale: float = 3.1
    turn_center_x_fraction: float = 0.05
    # Side turns (proposer.side_turns): circles at the left / right edge (x = turn_center_x_fraction
    # from each border), this fraction of the height from the top, above turn-around's mid-height.
    side_turn_center_y_fraction: float = 0.2
    # Where along each arrow its numbered circle sits: 1.0 at the endpoint (the paper, the code);
    # smaller puts it nearer the agent's foot (the teaching lab's "label position").
    label_fraction: float = 1.0
    line_color: tuple[int, int, int] = (255, 0, 0)  # RGB red
    circle_color: tuple[int, int, int] = (255, 255, 255)
    chosen_color: tuple[int, int, int] = (0, 255, 0)
    text_color: tuple[int, int, int] = (0, 0, 0)


@dataclass(frozen=True)
class StopSettings:
    """Termination (paper section 3.5)."""

    consecutive_yes: int = 2  # stop after two yes answers in a row
    # After the first yes, the code swaps the arrows for 4 fixed 1.5 m arrows at +-0.7 hfov/2 and
    # +-0.7 hfov/8; the paper says navigability and explore bias are turned off. "fixed_navigable"
    # (ours) keeps those 4 directions but clips each by navigability to min(1.5, 2/3 r) and keeps
    # it if at least `min_move_m`: the goal object is usually right ahead at that moment, and a
    # blind 1.5 m arrow walks into it. "fixed" is the code's behaviour.
    after_first_yes: AfterFirstYes = "fixed_navigable"
    # The public code runs the stop call first and, on a first yes, redraws the SAME step with the
    # confirmation arrows. We run both calls concurrently (half the latency); with
    # `first_yes_redraw` (default, the code's order) a first yes drops the concurrent exploring
    # answer and asks the action question again on the same view with the confirmation moves (one
    # more call, on first-yes steps only). False executes the exploring answer (up to a 1.7 m move
    # away from what the model just said it reached: 37 m over 40 oracle episodes, docs/METHOD.md).
    first_yes_redraw: bool = True
    move_m: float = 1.5  # code: stopping_action_dist
    direction_fractions: tuple[float, ...] = (0.7, 0.175)  # of hfov/2: 0.7 and 0.7/4
    min_move_m: float = 0.25


@dataclass(frozen=True)
class PromptSettings:
    """Prompt options (texts live in prompts.py)."""

    chain_of_thought: bool = True  # describe the view, plan a direction, then answer
    # Image goals: the paper passes only the image ("the specific object shown in the goal
    # image"); the public code's prompt and the goal image's caption also name its category.
    # True names it ("the specific CHAIR shown in the goal image"): GOAT's image goals then carry
    # their category as object goals do. Default as the paper.
    image_goal_names_object: bool = False


@dataclass(frozen=True)
class HistorySettings:
    """Observation-action history in the action prompt (paper section 4.3; default off)."""

    frames: int = 0  # K most recent steps: their annotated images + the actions taken


@dataclass(frozen=True)
class StaticArrowSettings:
    """Fixed actions of the two ablations (code: max_action_dist = 1.7)."""

    length_m: float = 1.7
    wo_nav_angles_deg: tuple[float, ...] = (64.8, 50.4, 0.0, -50.4, -64.8)  # +-0.36 pi, +-0.28 pi
    prompt_only_angles_deg: tuple[float, ...] = (50.4, 0.0, -50.4)  # left, forward, right
    # The public code's prompt-only baseline lists "0: turn around" every step: no cooldown.
    prompt_only_turn_around: TurnAroundPolicy = "always"
    # After a first yes the public code swaps in 4 fixed 1.5 m arrows only when navigability is on;
    # w/o nav keeps its static arrows (False, as the code). True: the 4 arrows, blind.
    wo_nav_confirm_arrows: bool = False


@dataclass(frozen=True)
class PivotSettings:
    """The PIVOT baseline (Nasiriany et al. 2024) as the VLMnav code runs it."""

    iterations: int = 3
    parallel_calls: int = 3
    samples: tuple[int, ...] = (8, 6, 4)
    picks: tuple[int, ...] = (4, 3, 2)
    std_fraction: tuple[float, float] = (0.25, 0.25)  # initial std: W/4, H/4
    min_std_px: float = 10.0  # the refit never collapses below this
    r: float = 1.7  # final move toward the chosen pixel's bearing
    seed: int = 0

    def __post_init__(self) -> None:
        if not (len(self.samples) == len(self.picks) == self.iterations):
            raise ValueError("pivot samples and picks need one entry per iteration")


@dataclass(frozen=True)
class MethodSettings:
    """All settings of one agent. `fallback` is what an invalid action answer executes:
    "longest_unexplored" (the longest unexplored move, else the longest move, else turn-around),
    "turn_around", or "stay" (no motion). The choice is named in every step record."""

    navigability: NavigabilitySettings = field(default_factory=NavigabilitySettings)
    map: MapSettings = field(default_factory=MapSettings)
    proposer: ProposerSettings = field(default_factory=ProposerSettings)
    projection: ProjectionSettings = field(default_factory=ProjectionSettings)
    stop: StopSettings = field(default_factory=StopSettings)
    prompt: PromptSettings = field(default_factory=PromptSettings)
    history: HistorySettings = field(default_factory=HistorySettings)
    static: StaticArrowSettings = field(default_factory=StaticArrowSettings)
    pivot: PivotSettings = field(default_factory=PivotSettings)
    fallback: FallbackPolicy = "longest_unexplored"

    def to_dict(self) -> dict[str, Any]:
        return _to_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "MethodSettings":
        """Build from a (possibly partial) nested dict, e.g. parsed JSON. Unknown keys fail."""
        return _from_dict(cls, data)

    def with_overrides(self, **sections: dict[str, Any]) -> "MethodSettings":
        """`settings.with_overrides(navigability={"mode": "ray"})`."""
        changes: dict[str, Any] = {}
        for name, values in sections.items():
            current = getattr(self, name)
            # a section (a dataclass instance, never a class) takes field overrides; `fallback` its value
            section = is_dataclass(current) and not isinstance(current, type)
            changes[name] = replace(current, **values) if section else values
        return replace(self, **changes)


def _to_dict(value: Any) -> Any:
    if is_dataclass(value):
        return {f.name: _to_dict(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, tuple):
        return [_to_dict(v) for v in value]
    return value


def _from_dict(cls: type, data: dict[str, Any]) -> Any:
    known = {f.name: f for f in fields(cls)}
    unknown = set(data) - set(known)
    if unknown:
        raise ValueError(f"unknown {cls.__name__} settings: {', '.join(sorted(unknown))}")
    defaults = cls()
    kwargs = {}
    for name, value in data.items():
        current = getattr(defaults, name)
        if is_dataclass(current) and isinstance(value, dict):
            kwargs[name] = _from_dict(type(current), value)
        elif isinstance(current, tuple) and isinstance(value, list):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return cls(**kwargs)
