"""The episode flags every CLI shares (`episode`, `eval`, `serve`), with choices from the plugin
registries and defaults from `EpisodeSettings`: one definition, so the front ends cannot drift.

    add_episode_arguments(parser)                     # --method --vlm --model ... --seed
    settings = episode_settings_from_args(args)       # -> EpisodeSettings
    add_switch(parser, "replay-images", REPLAY_IMAGES, "the replay images")  # --no-replay-images
"""

from __future__ import annotations

import argparse
from typing import Any, overload

from ..defaults import PAPER_OBJECTNAV_SUCCESS_DISTANCE_M
from ..errors import UserError
from ..method.settings import MethodSettings
from ..plugins import BACKENDS, METHODS, NAVIGABILITY_MODES
from ..scenes.mesh_home import is_mesh_reference, with_up
from ..sim.camera import CameraConfig
from ..vlm.gemini import DEFAULT_GEMINI_MODEL
from ..vlm.remote import RemoteSettings
from ..vlm.retry import RetryPolicy
from .settings import EpisodeSettings

# Every default a help text names comes from where it is defined, never typed again here.
DEFAULTS = EpisodeSettings()
CAMERA = CameraConfig()
METHOD = MethodSettings()
REMOTE_TIMEOUT_S = RemoteSettings(model=DEFAULT_GEMINI_MODEL).timeout_s
RETRIES = RetryPolicy().max_attempts - 1  # retries after the first attempt


def add_episode_arguments(
    parser: argparse.ArgumentParser,
    *,
    required: tuple[str, ...] = (),
    max_steps_help: str = f"steps per subtask (default {DEFAULTS.max_steps}, as the paper)",
    text_default: Any = None,
) -> None:
    """`required` names flags without a default there (e.g. eval's "method", "vlm")."""
    add = parser.add_argument
    add("--method", choices=METHODS.names(), required="method" in required,
        default=None if "method" in required else DEFAULTS.method,
        help=f"the method (default {DEFAULTS.method})" if "method" not in required else "the method")
    add("--vlm", choices=BACKENDS.names(), required="vlm" in required, default=None,
        help="the backend: " + "; ".join(f"{s.name}: {s.summary}" for s in map(BACKENDS.spec, BACKENDS.names()))
        + ("" if "vlm" in required else " (default: gemini when GEMINI_API_KEY/GOOGLE_API_KEY is set, else oracle)"))
    add("--model", default=text_default,
        help=f"model id for gemini/openai (default: the backend's, {DEFAULT_GEMINI_MODEL} for gemini)")
    add("--base-url", default=text_default,
        help="gemini/openai: another server, e.g. a local OpenAI-compatible one http://localhost:11434/v1")
    add("--timeout", type=float, default=None, metavar="S",
        help=f"gemini/openai: seconds per attempt of a call (default {REMOTE_TIMEOUT_S:g})")
    add("--retries", type=int, default=None, metavar="N",
        help="gemini/openai: retries of a failed call (timeouts, 429, 5xx, connection errors) after the "
        f"first attempt, with exponential backoff (default {RETRIES})")
    add("--vlm-max-concurrent", type=int, default=None, metavar="N",
        help="gemini/openai: at most N requests in flight at once, shared by every call in the process (default: no limit)")
    add("--vlm-rpm", type=float, default=None, metavar="R",
        help="gemini/openai: at most R requests started per minute, evenly spaced (default: no limit)")
    add("--max-steps", type=int, default=None, metavar="N", help=max_steps_help)
    add("--success-distance", type=float, default=DEFAULTS.success_distance_m, metavar="M",
        help=f"success region: metres from the object's footprint (default {DEFAULTS.success_distance_m}; "
        f"paper ObjectNav: {PAPER_OBJECTNAV_SUCCESS_DISTANCE_M})")
    add_switch(parser, "slide", DEFAULTS.allow_slide, "sliding along obstacles (off: a move stops at contact)",
               dest="allow_slide")
    add("--hfov", type=float, default=None, metavar="DEG", help=f"camera horizontal FOV (default {CAMERA.hfov_deg:g})")
    add("--width", type=int, default=None, help=f"image width (default: the simulator's, {CAMERA.width})")
    add("--height", type=int, default=None, help=f"image height (default: the simulator's, {CAMERA.height})")
    add("--navigability", choices=NAVIGABILITY_MODES.names(), default=None,
        help=f"VLMnav's navigability (default: the method's, {NAVIGABILITY_MODES.names()[0]})")
    add("--history", type=int, default=None, metavar="K",
        help=f"frames of history in the prompt (default {METHOD.history.frames})")
    add("--depth-noise", type=float, default=None, metavar="S",
        help=f"Gaussian depth noise std in metres (default {METHOD.navigability.depth_noise_std:g})")
    add("--seed", type=int, default=0, help="seeds the start pose and the policies (default 0)")
    add("--set", dest="method_set", action="append", default=[], metavar="SECTION.NAME=VALUE",
        help="any other method setting (vlmnav_app/method/settings.py), e.g. --set proposer.r_max=1.2 "
        "--set projection.line_color=0,0,255; repeatable")


def add_switch(parser: argparse.ArgumentParser, name: str, default: bool, what: str, *,
               dest: str | None = None, aliases: tuple[str, ...] = ()) -> None:
    """A yes/no setting's flag, its sense taken from the setting's default (never typed twice):
    `--no-NAME` turns off what is on by default, `--NAME` turns on what is off; `what` names the
    setting, the help adds which. `aliases`: older spellings of the same flag, still accepted."""
    flag = f"--no-{name}" if default else f"--{name}"
    parser.add_argument(flag, *aliases, dest=dest or name.replace("-", "_"), default=default,
                        action="store_false" if default else "store_true",
                        help=f"{what}: {'on' if default else 'off'} by default, this flag turns it "
                        f"{'off' if default else 'on'}")


def add_up_argument(parser: argparse.ArgumentParser) -> None:
    """`--up y|z` beside a `--scene` flag: a mesh home's up axis (docs/SCENES.md)."""
    parser.add_argument("--up", choices=("y", "z"), default=None,
                        help="a mesh home's up axis (default: detected from its large horizontal surfaces)")


@overload
def scene_with_up(scene: str, up: str | None) -> str: ...
@overload
def scene_with_up(scene: None, up: str | None) -> None: ...
def scene_with_up(scene: str | None, up: str | None) -> str | None:
    """The scene reference with `--up` applied (`home.glb#up=z`); other scenes as they are."""
    if scene is None or up is None or not is_mesh_reference(scene):
        return scene
    return with_up(scene, up)


def episode_fields_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The EpisodeSettings fields the shared flags set (max_steps only when given)."""
    fields = dict(
        method=args.method,
        vlm=args.vlm,
        model=args.model,
        base_url=args.base_url,
        vlm_timeout_s=args.timeout,
        vlm_retries=args.retries,
        vlm_max_concurrent=args.vlm_max_concurrent,
        vlm_requests_per_minute=args.vlm_rpm,
        success_distance_m=args.success_distance,
        allow_slide=args.allow_slide,
        hfov_deg=args.hfov,
        width=args.width,
        height=args.height,
        navigability=args.navigability,
        history=args.history,
        depth_noise=args.depth_noise,
    )
    if args.max_steps is not None:
        fields["max_steps"] = args.max_steps
    overrides = method_overrides(getattr(args, "method_set", None) or [])
    if overrides:
        fields["method_overrides"] = overrides
    return fields


def method_overrides(assignments: list[str]) -> dict[str, dict[str, Any]]:
    """`["proposer.r_max=1.2", "projection.line_color=0,0,255"]` -> {"proposer": {"r_max": 1.2},
    "projection": {"line_color": (0, 0, 255)}}. Values are numbers, booleans, comma-separated
    tuples of numbers, or text; names are checked when the settings are built."""
    overrides: dict[str, dict[str, Any]] = {}
    for assignment in assignments:
        name, equals, value = assignment.partition("=")
        section, dot, field = name.strip().partition(".")
        if not (equals and dot and section and field):
            raise UserError(f"--set: expected SECTION.NAME=VALUE, got {assignment[:80]!r}")
        overrides.setdefault(section, {})[field] = setting_value(value.strip())
    return overrides


def setting_value(text: str) -> Any:
    """One --set value as typed: 1.2 -> float, 3 -> int, true/false -> bool, 0,0,255 -> tuple."""
    if "," in text:
        return tuple(setting_value(part.strip()) for part in text.split(","))
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def format_setting_value(value: Any) -> str:
    """The inverse of `setting_value`, for printing a --set flag."""
    if isinstance(value, (tuple, list)):
        return ",".join(format_setting_value(v) for v in value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}" if float(f"{value:g}") == value else repr(value)
    return str(value)


def episode_settings_from_args(args: argparse.Namespace) -> EpisodeSettings:
    return EpisodeSettings(**episode_fields_from_args(args))
