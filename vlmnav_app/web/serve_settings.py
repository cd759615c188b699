"""Every number and default of `vlmnav-app serve`, in one place: the console and a study
(studies/) start from the same `ConsoleSettings`, and an `EpisodeSession` (episode_session.py)
reads its modes and teleop steps here, so they sit on the web shell under both."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Literal, Mapping

from vlmnav_app.core.settings import EpisodeSettings

Mode = Literal["auto", "suggest", "manual"]
MODES: tuple[Mode, ...] = ("auto", "suggest", "manual")
SessionKind = Literal["shared", "per-client"]
SESSION_KINDS: tuple[SessionKind, ...] = ("shared", "per-client")


@dataclass(frozen=True)
class SessionSettings:
    """`serve --sessions`: one episode every tab drives (`shared`, a presenter's screen), or one
    world, agent, episode, mode and recording per browser (`per-client`, sessions.py)."""

    kind: SessionKind = "shared"
    max_sessions: int = 20  # per-client: the next visitor gets a "console full" page
    idle_timeout_s: float = 1800.0  # per-client: a session nobody touched this long is freed
    idle_check_s: float = 5.0  # how often idle sessions are looked for
    # per-client: a session nobody pressed anything in is freed this long after its tab closed
    # (a reload comes back within seconds; a script fetching pages must not hold places for 30 min)
    unused_timeout_s: float = 120.0
    build_wait_s: float = 300.0  # a second tab of the same new session waits this long for its build


@dataclass(frozen=True)
class ConsoleSettings:
    """What `vlmnav-app serve` starts with. Anything left None is chosen at start-up
    (first bundled scene, best available backend)."""

    host: str = "127.0.0.1"  # never 0.0.0.0 by default: viser has no authentication
    # Access token every browser must present (access.py); required for a non-loopback host.
    token: str | None = field(default=None, repr=False)
    # Host names a loopback console answers to besides localhost, 127.0.0.1 and ::1 (origin.py).
    allowed_hosts: tuple[str, ...] = ()
    port: int = 8080
    scene: str | None = None
    # Method, backend, camera, step budget, success distance...: the core's settings, the same
    # as `episode` and `eval` take (the Load panel changes method, backend and model).
    episode: EpisodeSettings = field(default_factory=EpisodeSettings)
    record_dir: Path | None = None
    # Where the Record tab's toggle writes when no --record was given: a per-user data folder,
    # not the working directory (user_recordings_dir).
    recordings_home: Path = field(default_factory=lambda: user_recordings_dir())
    mode: Mode = "auto"
    seed: int = 0  # the first episode's start; each New episode advances it
    run_rate_hz: float = 1.0  # continuous run: at most this many steps per second
    jpeg_quality: int = 80  # images sent to the browser
    # Sidebar images are downscaled to this width before sending; the default camera's width
    # (512 px), so the agent's images go as they are.
    sidebar_image_width: int = 512
    # After each step the 3D view's update is sent this long after the panels', so that a
    # browser drawing WebGL in software paints the panels before it redraws the 3D view
    # (app.ConsoleApp.publish). 0 sends both at once.
    scene_after_panels_s: float = 0.05
    sessions: SessionSettings = field(default_factory=SessionSettings)


RECORDINGS_ENV = "VLMNAV_RECORDINGS"
APP_DIR_NAME = "vlmnav-console"


def user_recordings_dir(env: dict[str, str] | None = None) -> Path:
    """$VLMNAV_RECORDINGS, else the platform's per-user data folder: $XDG_DATA_HOME or
    ~/.local/share on Linux, ~/Library/Application Support on macOS, %LOCALAPPDATA% on Windows;
    then vlmnav-console/recordings."""
    import os
    import sys

    variables: Mapping[str, str] = os.environ if env is None else env
    if variables.get(RECORDINGS_ENV):
        return Path(variables[RECORDINGS_ENV]).expanduser()
    home = Path.home()
    if sys.platform == "win32":
        base = Path(variables.get("LOCALAPPDATA") or home / "AppData" / "Local")
    elif sys.platform == "darwin":
        base = home / "Library" / "Application Support"
    else:
        base = Path(variables.get("XDG_DATA_HOME") or home / ".local" / "share")
    return base / APP_DIR_NAME / "recordings"


def console_settings(**values: Any) -> ConsoleSettings:
    """ConsoleSettings from flat keywords: EpisodeSettings' names (vlm="oracle", max_steps=10,
    hfov_deg=90...) go to `episode`, the rest to the console."""
    episode_names = {f.name for f in fields(EpisodeSettings)}
    episode = {k: values.pop(k) for k in list(values) if k in episode_names}
    base = values.pop("episode", EpisodeSettings())
    return ConsoleSettings(episode=base.with_(**episode), **values)


@dataclass(frozen=True)
class TeleopSettings:
    """Free teleoperation (not a VLM candidate): small turns and short moves."""

    turn_deg: float = 15.0
    forward_m: float = 0.25
    # Key presses that wait behind a running move (more are refused: a held key must not pile
    # up moves that keep running after it is released).
    queue_max: int = 4
