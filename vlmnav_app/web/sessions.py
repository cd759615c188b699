"""Per-client sessions on one viser server: each browser gets a session of its own (its world,
agent, episode, mode and recording stream), found again after a reload by its cookie.

One viser server, its server-level pieces installed once (server_pieces.install_server_pieces:
guards, theme, connection limit; a front end whose pages draw no 3D view says so in
`draws_3d_view`). For each connecting client the host
finds that browser's session by its cookie (session_cookie.py) or makes a new one
(`build_session`), and draws it on that client's own GUI and scene handles
(`client_scope.ClientScope`) with a GUI guard of its own (`_front_end`: the console's
`ConsoleApp` in console/sessions.py, a study's page in studies/host.py). A reload is a new
client: the session stays, its front end is drawn anew. Beyond `max_sessions` the next visitor
gets a page saying the console is full. A session nobody touched for `idle_timeout_s` is freed
(its episode line is written, its simulator closed); its tab, or the same browser coming back,
is told so.

What holds a place (issue 25, items 2-6):
- only a session id this server issued (session_cookie.py) finds a session again; a connection
  without one (no cookie, a self-chosen or planted one) gets a session that is freed the moment
  its connection closes, since nothing could ever bring it back;
- a session nobody pressed anything in is freed `unused_timeout_s` after its tab closed;
- the place is reserved under the lock before the session is built (released if the build
  fails), so browsers arriving together cannot pass `max_sessions`;
- a second connection with the same new id waits for the first one's build and then takes the
  session over like a second tab: one session per id, never an orphan;
- a second tab (or a reload) with a known id takes the session over; the first tab is cleared
  and told "This session is open in another tab" (reloading it takes the session back);
- a freed session's memory goes back to the system (memory_trim.py).

A session is anything with `close()` (the console's `EpisodeSession`); a front end is anything
with `pause()`, `worker` and `on_activity` (the console's `ConsoleApp`, a study's `StudyPage`).
"""

from __future__ import annotations

import logging
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

import viser

from . import safe_text, viser_internals
from .gui_guard import GuiGuard
from .limits import GuardLimits, UploadLimits
from .memory_trim import release_freed_memory
from .safe_text import add_markdown, markdown
from .server_pieces import install_server_pieces
from .session_cookie import SessionCookie
from .worker import Worker

log = logging.getLogger(__name__)

REMEMBERED_EXPIRED = 1000  # freed session ids remembered, to tell a returning browser why


class FrontEnd(Protocol):
    """What the host asks of a session's drawn front end: stop its UI, and its job worker."""

    @property
    def worker(self) -> Worker: ...

    def pause(self) -> None: ...


@dataclass
class ClientSession:
    """One browser's session: it outlives the connections (reloads) that show it."""

    sid: str
    number: int  # 1, 2, ... in order of arrival
    session: Any  # the front end's session (the console's EpisodeSession)
    last_active: float = field(default_factory=time.monotonic)
    client_id: int | None = None  # the connection showing it now
    app: FrontEnd | None = None  # its front end on that connection (a ConsoleApp, a StudyPage)
    guard: GuiGuard | None = None
    extra: dict = field(default_factory=dict)  # what a study keeps per participant
    issued: bool = True  # found by a server-issued id: it outlives its connection
    used: bool = False  # someone pressed something in it (else it is freed soon after its tab closed)

    def touch(self) -> None:
        self.last_active = time.monotonic()

    def use(self) -> None:
        self.used = True
        self.touch()


class SessionHost:
    """Per-client sessions on `server`. A front end says how a session is built
    (`build_session(number)`), whether its pages draw the 3D view (`draws_3d_view`) and what a
    session is drawn as (`_front_end`); `settings` has `sessions` (the limits:
    serve_settings.py's SessionSettings)."""

    draws_3d_view = True  # the software-WebGL note is about that view (browser_notes.py)

    def __init__(self, settings, server: viser.ViserServer, build_session: Callable[[int], Any]):
        self.settings = settings
        self.limits = settings.sessions
        self.upload_limits = UploadLimits()
        self._build_session = build_session
        self.server = server
        self.cookie = SessionCookie(self.server.get_port())
        # Each session may have a tab open and reload it: the connection limit leaves room.
        connections = max(GuardLimits().max_connections, self.limits.max_sessions + 4)
        install_server_pieces(self.server, settings, self.upload_limits, extra_guards=[self.cookie],
                              max_connections=connections, three_d=self.draws_3d_view)
        self.lock = threading.RLock()
        self.sessions: dict[str, ClientSession] = {}
        # Places reserved for sessions being built, by id; set when the build ends either way.
        self._building: dict[str, threading.Event] = {}
        self._expired: OrderedDict[str, float] = OrderedDict()
        self._arrivals = 0
        self._stop = threading.Event()
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        self._reaper = threading.Thread(target=self._reap_loop, name="console-idle-sessions", daemon=True)
        self._reaper.start()

    # -- what a front end says --------------------------------------------------------------

    def _front_end(self, cs: ClientSession, client: viser.ClientHandle) -> FrontEnd:
        """What session `cs` is drawn as on `client`."""
        raise NotImplementedError

    def _retire(self, cs: ClientSession) -> None:
        """What the front end drops of a freed session, beyond the session itself (nothing here)."""

    # -- sessions ----------------------------------------------------------------------------

    def _connect(self, client: viser.ClientHandle) -> None:
        sid = self._session_id(client.client_id)
        reserved = self._reserve(client, sid)
        if reserved is None:
            return  # shown an existing session, or told the console is full
        key, number, was_freed = reserved
        notice = add_markdown(client.gui, markdown("### Preparing your session...\nThis takes a few seconds."))
        try:
            session = self._build_session(number)
        except Exception as error:  # never a traceback to a browser; the server keeps serving
            log.exception("could not build a session")
            with self.lock:
                self._building.pop(key).set()  # the place is free again
            notice.content = markdown("### This session could not start\n{error}",
                                      error=f"{type(error).__name__}: {error}".splitlines()[0])
            return
        cs = ClientSession(sid=key, number=number, session=session, issued=sid is not None)
        with self.lock:
            self.sessions[key] = cs
            self._expired.pop(key, None)
            self._building.pop(key).set()
        notice.remove()
        self._show(cs, client)
        if was_freed:
            client.add_notification("A new session", self._freed_text() + " This is a new one.",
                                    auto_close_seconds=20.0, color="yellow")
        self._if_gone(client)

    def _reserve(self, client: viser.ClientHandle, sid: str | None) -> tuple[str, int, bool] | None:
        """Under the lock: show the session `sid` names, or reserve a place for a new one
        (returns its key, number and whether `sid` was freed before), or say it is full."""
        while True:
            with self.lock:
                known = self.sessions.get(sid) if sid else None
                building = self._building.get(sid) if sid and known is None else None
                if known is None and building is None:
                    if len(self.sessions) + len(self._building) >= self.limits.max_sessions:
                        self._show_full(client)
                        return None
                    self._arrivals += 1
                    key = sid or f"anonymous-{self._arrivals}"
                    self._building[key] = threading.Event()
                    return key, self._arrivals, sid is not None and sid in self._expired
            if known is not None:
                self._show(known, client)
                self._if_gone(client)
                return None
            # The same browser's other connection is building this session: join it when built
            # (or build it, if that build failed).
            assert building is not None  # neither known nor building returned above
            building.wait(self.limits.build_wait_s)

    def _if_gone(self, client: viser.ClientHandle) -> None:
        """A connection that closed while its session was built or drawn: viser ran our
        disconnect callback before the session knew the connection, so run it now."""
        if client.client_id not in self.server.get_clients():
            self._disconnect(client)

    def _session_id(self, client_id: int) -> str | None:
        """The server-issued session id the connection's handshake carried, if any."""
        connection = viser_internals.live_connection(self.server, client_id)
        request = getattr(connection, "request", None)
        return self.cookie.session_id(request.headers.get_all("Cookie")) if request is not None else None

    def _show(self, cs: ClientSession, client: viser.ClientHandle) -> None:
        """Draw session `cs` on `client` (a new connection; a reload or a second tab)."""
        with self.lock:
            previous = self._detach(cs)
            cs.client_id = client.client_id
            cs.touch()
        old = self.server.get_clients().get(previous) if previous is not None else None
        if old is not None and previous != client.client_id:
            self._tell_taken(old)
        cs.guard = GuiGuard(self.server, self.upload_limits, GuardLimits(), client=client).install()
        # One batch: the browser never shows a page half built.
        with client.atomic():
            front = self._front_end(cs, client)
        with self.lock:
            taken = cs.client_id != client.client_id  # another tab took it meanwhile
            if not taken:
                cs.app = front
        if taken:
            front.pause()
            front.worker.shutdown()
            self._tell_taken(client)

    def _tell_taken(self, client: viser.ClientHandle) -> None:
        client.gui.reset()
        add_markdown(client.gui, markdown("### This session is open in another tab\nReload here to bring it back."))

    def _detach(self, cs: ClientSession) -> int | None:
        """Stop the session's current UI (its job finishes first); the session itself stays."""
        app, previous = cs.app, cs.client_id
        cs.app, cs.client_id, cs.guard = None, None, None
        if app is not None:
            app.pause()
            app.worker.shutdown()
        return previous

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self.lock:
            left = [cs for cs in self.sessions.values() if cs.client_id == client.client_id]
            for cs in left:
                self._detach(cs)
                cs.touch()  # the idle clock starts when the tab went away
            # Nothing can bring back a session without a server-issued id: its place frees now.
            ended = [cs for cs in left if not cs.issued]
            for cs in ended:
                self.sessions.pop(cs.sid, None)
        for cs in ended:
            self._free(cs)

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
            idle = [cs for cs in self.sessions.values() if now - cs.last_active > self._timeout(cs)
                    and not (cs.app is not None and cs.app.worker.busy)]
            for cs in idle:
                self.sessions.pop(cs.sid, None)
                if cs.issued:  # the same browser coming back is told why its session is new
                    self._expired[cs.sid] = now
                while len(self._expired) > REMEMBERED_EXPIRED:
                    self._expired.popitem(last=False)
        for cs in idle:
            self._free(cs)
        return [cs.sid for cs in idle]

    def _timeout(self, cs: ClientSession) -> float:
        """How long `cs` may sit idle: the idle timeout, or the short one for a session nobody
        used whose tab has closed."""
        if cs.used or cs.client_id is not None:
            return self.limits.idle_timeout_s
        return min(self.limits.unused_timeout_s, self.limits.idle_timeout_s)

    def _free(self, cs: ClientSession) -> None:
        client_id = self._detach(cs)
        cs.session.close()
        self._retire(cs)
        client = self.server.get_clients().get(client_id) if client_id is not None else None
        if client is not None:
            client.gui.reset()
            client.scene.reset()
            add_markdown(client.gui, safe_text.join([
                markdown("### Session freed"),
                markdown("{text} Reload this page to start a new one.", text=self._freed_text())]))
        release_freed_memory()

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
