"""`serve --study FILE.toml`: per-client sessions (web/sessions.py's `SessionHost`, on a server
set up as the console's is: web/server_pieces.py) with a `Participant` per session, drawn on a
`StudyPage` (page.py) instead of the console: a participant's page is sent only what the model
receives (issue 27). The record directory gets `study.json` (the protocol as run), one folder
per participant (`pNNN-CODE/`: decisions.jsonl, images, participant.json; roster.py) that
`vlmnav-app report DIR` reads, and `.study-cookie-secret`, so that a browser's session cookie
still names it after a restart (resume.py)."""

from __future__ import annotations

import json
import os
import secrets
import shutil
from dataclasses import replace
from pathlib import Path

import viser

from vlmnav_app.web.episode_session import EpisodeSession
from vlmnav_app.web.serve_settings import ConsoleSettings
from vlmnav_app.core.build import resolve_scene
from vlmnav_app.errors import UserError
from vlmnav_app.scenes.goals import resolve_goal
from vlmnav_app.scenes.schema import Scene
from vlmnav_app.web.client_scope import ClientScope
from vlmnav_app.web.server_pieces import quiet_server
from vlmnav_app.web.sessions import ClientSession, SessionHost

from .page import StudyPage
from .participant import Participant
from .poses import check_starts
from .protocol import StudyProtocol, load_protocol
from .roster import Roster, browser_digest

STUDY_FILE = "study.json"
SECRET_FILE = ".study-cookie-secret"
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
    scenes: dict[str, Scene] = {}
    for _, spec in specs:
        scene = scenes.get(spec.scene) or scenes.setdefault(spec.scene, resolve_scene(spec.scene))
        resolution = resolve_goal(scene, spec.goal)
        if not resolution.located:
            raise UserError(f"study: goal {spec.goal!r} is not located in scene {spec.scene!r}: {resolution.problem}")
    # Episodes from an eval episode file start where eval starts them (that file was checked
    # when it was generated and validated), so only the protocol's own starts are checked here.
    check_starts([(where, spec) for where, spec in specs if spec.source is None], scenes)


class StudyHost(SessionHost):
    def __init__(self, settings: ConsoleSettings, protocol: StudyProtocol, source: Path | None = None, server=None):
        check_protocol(protocol)
        self.protocol = protocol
        # Served as a console is (the same guards, GUI guard and theme); its pages draw a 3D
        # view only in blocks that show one (information parity).
        self.draws_3d_view = any("3d" in block.show for block in protocol.blocks)
        settings = study_settings(settings, protocol)
        assert settings.record_dir is not None  # study_settings gives the default
        self.record_root = Path(settings.record_dir).resolve()
        self.record_root.mkdir(parents=True, exist_ok=True)
        (self.record_root / STUDY_FILE).write_text(json.dumps(protocol.to_json(), indent=2), encoding="utf-8")
        if source is not None:
            shutil.copyfile(source, self.record_root / "protocol.toml")
        # No teaching lab for a participant: its Ask all, Explain and Reveal outcomes would show
        # the VLM's answer (and the ground truth) before the human chooses.
        self.roster = Roster(self.record_root)
        super().__init__(settings, server or quiet_server(settings.host, settings.port), self._participant_session)
        # The session cookie's key outlives the process (the console's is made per start), so a
        # participant's browser is still known after a restart and can resume (participant.py).
        if hasattr(self.cookie, "_secret"):
            self.cookie._secret = cookie_secret(self.record_root)

    def _participant_session(self, number: int) -> EpisodeSession:
        first = self.protocol.items_for(0)[0].episode  # any scene: Start loads the participant's own
        session = EpisodeSession(self.settings)  # its recorder is set once the code is entered
        session.load(scene=first.scene)
        return session

    def _front_end(self, cs: ClientSession, client: viser.ClientHandle) -> StudyPage:
        """A StudyPage instead of a ConsoleApp: the console's panels and 3D view are never built
        for a participant, so nothing of them is sent."""
        participant = cs.extra.get("participant")
        if participant is None:
            participant = cs.extra["participant"] = Participant(self.protocol, self.roster,
                                                                browser=browser_digest(cs.sid))
        page = StudyPage(self.settings, cs.session, ClientScope(client, self.server))
        page.on_activity = cs.use
        participant.show(page)
        return page

    def participants(self) -> list[Participant]:
        with self.lock:
            return [cs.extra["participant"] for cs in self.sessions.values() if "participant" in cs.extra]


def cookie_secret(root: Path) -> bytes:
    """The study's cookie key, made once per record directory (owner-only)."""
    path = root / SECRET_FILE
    try:
        return bytes.fromhex(path.read_text(encoding="ascii").strip())
    except (OSError, ValueError):
        pass
    secret = secrets.token_bytes(32)
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(descriptor, "w", encoding="ascii") as handle:
        handle.write(secret.hex())
    return secret


def start_study(settings: ConsoleSettings, path: Path) -> StudyHost:
    return StudyHost(settings, load_protocol(path), source=path)
