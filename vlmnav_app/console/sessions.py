"""`serve --sessions per-client`: each browser gets its own console, over its own world, agent,
episode, mode and recording stream (web/sessions.py's `SessionHost` keeps the sessions: cookie,
places, take-over, idle timeout).

Here the console's part: the server (web/server_pieces.py's `quiet_server`) and its pieces,
installed once (`install_server_pieces`); for each session a fresh `EpisodeSession` (the same
one the shared console drives, over its own core stepper), drawn as a `ConsoleApp` on that
client's own GUI and scene handles (`ClientScope`), with a seat in the lab's class summary.

`shared` mode does not use this module: it is `ConsoleApp(settings)`, as it always was.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import viser

from vlmnav_app.core.recorder import Recorder
from vlmnav_app.lab.quiz import QuizClass, QuizSeat
from vlmnav_app.web.client_scope import ClientScope
from vlmnav_app.web.episode_session import EpisodeSession
from vlmnav_app.web.serve_settings import ConsoleSettings
from vlmnav_app.web.server_pieces import quiet_server
from vlmnav_app.web.sessions import ClientSession, SessionHost

from .app import ConsoleApp


class ConsoleSessions(SessionHost):
    """The per-client console: each session a full console (a study's host, studies/host.py, is
    another SessionHost: it draws its own page)."""

    def __init__(self, settings: ConsoleSettings, server: viser.ViserServer | None = None):
        self.quiz_class = QuizClass()  # the lab's Be-the-VLM scores of every session, for the class summary
        super().__init__(settings, server or quiet_server(settings.host, settings.port), self._default_session)

    def _default_session(self, number: int) -> EpisodeSession:
        """A fresh episode; with --record DIR its decisions go to DIR/session-NNN (its own stream)."""
        directory = self.settings.record_dir
        recorder = Recorder(Path(directory) / f"session-{number:03d}") if directory else None
        session = EpisodeSession(replace(self.settings, seed=self.settings.seed + number - 1), recorder)
        session.load()
        return session

    def _front_end(self, cs: ClientSession, client: viser.ClientHandle):
        """What a session is drawn as on `client`: the console."""
        app = ConsoleApp(replace(self.settings, mode=cs.session.mode), session=cs.session,
                         scope=ClientScope(client, self.server),
                         quiz_seat=QuizSeat(self.quiz_class, f"session {cs.number}", per_person=True))
        app.on_activity = cs.use
        return app

    def _retire(self, cs: ClientSession) -> None:
        self.quiz_class.retire(f"session {cs.number}")
