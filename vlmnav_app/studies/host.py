"""`serve --study FILE.toml`: the per-client console (console/sessions.py) with a `Participant`
per session. The record directory gets `study.json` (the protocol as run) and one folder per
participant (`pNNN-CODE/`: decisions.jsonl, images, participant.json) that `vlmnav-app report
DIR` reads."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

from vlmnav_app.console.session import EpisodeSession
from vlmnav_app.console.sessions import ClientSession, SessionHost
from vlmnav_app.console.settings import ConsoleSettings
from vlmnav_app.core.build import resolve_scene
from vlmnav_app.errors import UserError
from vlmnav_app.scenes.goals import resolve_goal

from .participant import Participant
from .poses import check_starts
from .protocol import StudyProtocol, load_protocol

STUDY_FILE = "study.json"
DEFAULT_RECORD_DIR = Path("study-records")


def study_settings(settings: ConsoleSettings, protocol: StudyProtocol) -> ConsoleSettings:
    """The console's settings for a study: the protocol's method and backend, per-client."""
    episode = settings.episode.with_(method=protocol.method, vlm=protocol.vlm, model=protocol.model,
                                     max_steps=protocol.decisions_per_episode)
    return replace(settings, episode=episode, mode="manual",
                   record_dir=settings.record_dir or DEFAULT_RECORD_DIR,
                   sessions=replace(settings.sessions, kind="per-client"))


def check_protocol(protocol: StudyProtocol) -> None:
    """Every scene loads, every goal is located and every explicit start is on the scene's
    navigable floor (poses.py) before anyone connects (one line if not)."""
    specs = [(f"blocks[{i}].episodes[{j}]", e) for i, b in enumerate(protocol.blocks) for j, e in enumerate(b.episodes)]
    specs += [(f"probes[{i}]", p) for i, p in enumerate(protocol.probes)]
    scenes = {}
    for _, spec in specs:
        scene = scenes.get(spec.scene) or scenes.setdefault(spec.scene, resolve_scene(spec.scene))
        resolution = resolve_goal(scene, spec.goal)
        if not resolution.located:
            raise UserError(f"study: goal {spec.goal!r} is not located in scene {spec.scene!r}: {resolution.problem}")
    check_starts(specs, scenes)


class StudyHost(SessionHost):
    def __init__(self, settings: ConsoleSettings, protocol: StudyProtocol, source: Path | None = None, server=None):
        check_protocol(protocol)
        self.protocol = protocol
        settings = study_settings(settings, protocol)
        self.record_root = Path(settings.record_dir).resolve()
        self.record_root.mkdir(parents=True, exist_ok=True)
        (self.record_root / STUDY_FILE).write_text(json.dumps(protocol.to_json(), indent=2), encoding="utf-8")
        if source is not None:
            shutil.copyfile(source, self.record_root / "protocol.toml")
        # No teaching lab for a participant: its Ask all, Explain and Reveal outcomes would show
        # the VLM's answer (and the ground truth) before the human chooses.
        super().__init__(settings, server=server, build_session=self._participant_session, on_show=self._show_study,
                         with_lab=False)

    def _participant_session(self, number: int) -> EpisodeSession:
        first = Participant(self.protocol, number, self.record_root).items[0].episode
        session = EpisodeSession(self.settings)  # its recorder is set once the code is entered
        session.load(scene=first.scene)
        return session

    def _show_study(self, cs: ClientSession, app) -> None:
        participant = cs.extra.get("participant")
        if participant is None:
            participant = cs.extra["participant"] = Participant(self.protocol, cs.number, self.record_root)
        participant.show(app)

    def participants(self) -> list[Participant]:
        with self.lock:
            return [cs.extra["participant"] for cs in self.sessions.values() if "participant" in cs.extra]


def start_study(settings: ConsoleSettings, path: Path) -> StudyHost:
    return StudyHost(settings, load_protocol(path), source=path)
