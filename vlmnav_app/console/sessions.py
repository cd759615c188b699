"""`serve --sessions per-client`: each browser gets its own world, agent, episode, mode and
recording stream.

One viser server, its server-level pieces installed once (guards, theme, connection limit:
`app.install_server_pieces`). For each connecting client the host finds that browser's session
by its cookie (session_cookie.py) or makes a new one (an `EpisodeSession`, the same one the
shared console drives, over its own core stepper), and builds a `ConsoleApp` on that client's
own GUI and scene handles (`client_scope.ClientScope`) with a GUI guard of its own. A reload is
a new client: the session stays, a new `ConsoleApp` is drawn for it. Beyond `max_sessions` the
next visitor gets a page saying the console is full. A session nobody touched for
`idle_timeout_s` is freed (its episode line is written, its simulator closed); its tab, or the
same browser coming back, is told so.

`shared` mode does not use this module: it is `ConsoleApp(settings)`, as it always was.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import viser

from . import safe_text
from vlmnav_app.lab.quiz import QuizClass, QuizSeat

from .app import ConsoleApp, install_server_pieces, quiet_server
from .client_scope import ClientScope
from .gui_guard import GuiGuard
from .recording import Recorder
from .safe_text import add_markdown, markdown
from .session import EpisodeSession
from .session_cookie import SessionCookie
from .settings import ConsoleSettings, GuardLimits, UploadLimits

log = logging.getLogger(__name__)

REMEMBERED_EXPIRED = 1000  # freed session ids remembered, to tell a returning browser why


@dataclass
class ClientSession:
    """One browser's session: it outlives the connections (reloads) that show it."""

    sid: str
    number: int  # 1, 2, ... in order of arrival
    session: EpisodeSession
    last_active: float = field(default_factory=time.monotonic)
    client_id: int | None = None  # the connection showing it now
    app: object | None = None  # its ConsoleApp on that connection
    guard: GuiGuard | None = None
    extra: dict = field(default_factory=dict)  # what a study keeps per participant

    def touch(self) -> None:
        self.last_active = time.monotonic()


class SessionHost:
    """The per-client console. `on_new(cs)` / `on_show(cs, app)` let a study shape a session
    (assign its blocks, replace the controls); without them each session is a full console."""

    def __init__(self, settings: ConsoleSettings, server: viser.ViserServer | None = None,
                 build_session: Callable[[int], EpisodeSession] | None = None,
                 on_show: Callable[[ClientSession, object], None] | None = None, with_lab: bool = True):
        self.settings = settings
        self.limits = settings.sessions
        self.with_lab = with_lab
        self.quiz_class = QuizClass()  # the lab's Be-the-VLM scores of every session, for the class summary
        self.upload_limits = UploadLimits()
        self._build_session = build_session or self._default_session
        self.on_show = on_show
        self.server = server or quiet_server(settings.host, settings.port)
        self.cookie = SessionCookie(self.server.get_port())
        # Each session may have a tab open and reload it: the connection limit leaves room.
        connections = max(GuardLimits().max_connections, self.limits.max_sessions + 4)
        install_server_pieces(self.server, settings, self.upload_limits, extra_guards=[self.cookie],
                              max_connections=connections)
        self.lock = threading.RLock()
        self.sessions: dict[str, ClientSession] = {}
        self._expired: OrderedDict[str, float] = OrderedDict()
        self._arrivals = 0
        self._stop = threading.Event()
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        self._reaper = threading.Thread(target=self._reap_loop, name="console-idle-sessions", daemon=True)
        self._reaper.start()

    # -- sessions ----------------------------------------------------------------------------

    def _default_session(self, number: int) -> EpisodeSession:
        """A fresh episode; with --record DIR its decisions go to DIR/session-NNN (its own stream)."""
        directory = self.settings.record_dir
        recorder = Recorder(Path(directory) / f"session-{number:03d}") if directory else None
        session = EpisodeSession(replace(self.settings, seed=self.settings.seed + number - 1), recorder)
        session.load()
        return session

    def app_for(self, client_id: int):
        """The ConsoleApp now showing on connection `client_id` (tests drive it)."""
        with self.lock:
            return next((cs.app for cs in self.sessions.values() if cs.client_id == client_id), None)

    def _connect(self, client: viser.ClientHandle) -> None:
        sid = self._session_id(client.client_id)
        with self.lock:
            known = self.sessions.get(sid) if sid else None
            if known is None and len(self.sessions) >= self.limits.max_sessions:
                self._show_full(client)
                return
            was_freed = sid is not None and sid in self._expired
            if known is None:
                self._arrivals += 1
                number = self._arrivals
        if known is not None:
            self._show(known, client)
            return
        notice = add_markdown(client.gui, markdown("### Preparing your session...\nThis takes a few seconds."))
        try:
            session = self._build_session(number)
        except Exception as error:  # never a traceback to a browser; the server keeps serving
            log.exception("could not build a session")
            notice.content = markdown("### This session could not start\n{error}",
                                      error=f"{type(error).__name__}: {error}".splitlines()[0])
            return
        cs = ClientSession(sid=sid or f"anonymous-{number}", number=number, session=session)
        with self.lock:
            self.sessions[cs.sid] = cs
            self._expired.pop(cs.sid, None)
        notice.remove()
        self._show(cs, client)
        if was_freed:
            client.add_notification("A new session", self._freed_text() + " This is a new one.",
                                    auto_close_seconds=20.0, color="yellow")

    def _session_id(self, client_id: int) -> str | None:
        connection = self.server._websock_server._live_connections.get(client_id)
        request = getattr(connection, "request", None)
        return self.cookie.session_id(request.headers.get_all("Cookie")) if request is not None else None

    def _show(self, cs: ClientSession, client: viser.ClientHandle) -> None:
        """Draw session `cs` on `client` (a new connection; a reload or a second tab)."""
        with self.lock:
            previous = self._detach(cs)
            cs.client_id = client.client_id
            cs.touch()
        if previous is not None and previous in self.server.get_clients():
            old = self.server.get_clients()[previous]
            old.gui.reset()
            add_markdown(old.gui, markdown("### This session is open in another tab\nReload here to bring it back."))
        cs.guard = GuiGuard(self.server, self.upload_limits, GuardLimits(), client=client).install()
        # One batch: the browser never shows the full console before a study has shaped it.
        with client.atomic():
            app = ConsoleApp(replace(self.settings, mode=cs.session.mode), session=cs.session,
                             scope=ClientScope(client, self.server),
                             quiz_seat=QuizSeat(self.quiz_class, f"session {cs.number}", per_person=True),
                             with_lab=self.with_lab)
            app.on_activity = cs.touch
            if self.on_show is not None:
                self.on_show(cs, app)
        with self.lock:
            if cs.client_id != client.client_id:  # another tab took it meanwhile
                app.pause()
                app.worker.shutdown()
                return
            cs.app = app

    def _detach(self, cs: ClientSession) -> int | None:
        """Stop the session's current UI (its job finishes first); the session itself stays."""
        app, previous = cs.app, cs.client_id
        cs.app, cs.client_id = None, None
        if app is not None:
            app.pause()
            app.worker.shutdown()
        return previous

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self.lock:
            for cs in self.sessions.values():
                if cs.client_id == client.client_id:
                    self._detach(cs)
                    cs.touch()  # the idle clock starts when the tab went away

    def _show_full(self, client: viser.ClientHandle) -> None:
        n = self.limits.max_sessions
        places = "The one place is in use" if n == 1 else f"All {n} places are in use"
        add_markdown(client.gui, markdown(
            "### This console is full\n{places}. Reload this page in a few minutes; "
            "a place frees when someone leaves or after {m} minutes without activity.",
            places=places, m=f"{self.limits.idle_timeout_s / 60:g}"))

    # -- idle sessions -------------------------------------------------------------------------

    def _freed_text(self) -> str:
        return f"Your previous session was freed after {self.limits.idle_timeout_s / 60:g} minutes without activity."

    def _reap_loop(self) -> None:
        while not self._stop.wait(self.limits.idle_check_s):
            try:
                self.free_idle()
            except Exception:  # the host keeps serving; the next round tries again
                log.exception("freeing idle sessions failed")

    def free_idle(self, now: float | None = None) -> list[str]:
        """Free every session idle for longer than the timeout; returns their ids."""
        now = time.monotonic() if now is None else now
        with self.lock:
            idle = [cs for cs in self.sessions.values() if now - cs.last_active > self.limits.idle_timeout_s
                    and not (cs.app is not None and cs.app.worker.busy)]
            for cs in idle:
                self.sessions.pop(cs.sid, None)
                self._expired[cs.sid] = now
                while len(self._expired) > REMEMBERED_EXPIRED:
                    self._expired.popitem(last=False)
        for cs in idle:
            self._free(cs)
        return [cs.sid for cs in idle]

    def _free(self, cs: ClientSession) -> None:
        client_id = self._detach(cs)
        cs.session.close()
        client = self.server.get_clients().get(client_id) if client_id is not None else None
        if client is not None:
            client.gui.reset()
            client.scene.reset()
            add_markdown(client.gui, safe_text.join([
                markdown("### Session freed"),
                markdown("{text} Reload this page to start a new one.", text=self._freed_text())]))

    # -- the end -------------------------------------------------------------------------------

    def close(self) -> None:
        self._stop.set()
        with self.lock:
            sessions = list(self.sessions.values())
            self.sessions.clear()
        for cs in sessions:
            self._detach(cs)
            cs.session.close()
        self.server.stop()
