"""viser's private internals are reached from one module only: vlmnav_app/web/viser_internals.py
(issue 26). A viser upgrade that moves one of them then breaks one named function here, not a
handful of modules one by one.

Part one reads the code (ast): no module of the package but viser_internals.py may

- import a private module of viser: `import viser._x`, `import viser.infra`, `from viser._x
  import ...`, `from viser.infra import ...`, `from viser import _x` or `from viser import infra`;
- read or write an attribute `expr._name` (not a dunder) where `_name` is one of viser's private
  names: those in VISER_PRIVATE (always), and every other `_name` that viser's own source gives an
  attribute or method (`self._name = ...`, `def _name` in a class), unless the package itself
  defines an attribute or method by that name (`_port`, `_show`: the package's own helpers).
  `expr` being `self`, `cls` or a class or function of the module itself is not flagged;
- read any `_name` attribute of a name bound to viser (`import viser` then `viser._x`);
- pass one of those names as a literal to getattr / setattr / hasattr / delattr.

Part two calls every function of viser_internals.py against a real viser server (port 0,
started and stopped here), so an upgrade that breaks one fails the test of that function.
"""

from __future__ import annotations

import ast
import asyncio
import threading
import time
from functools import lru_cache
from pathlib import Path
from types import SimpleNamespace

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "vlmnav_app"
INTERNALS = PACKAGE / "web" / "viser_internals.py"

# The names the console has reached into (viser 1.1.1), flagged whatever viser's source says.
VISER_PRIVATE = frozenset({
    "_websock_server", "_websock_connection", "_websock_interface", "_incoming_handlers",
    "_live_connections", "_background_event_loop", "_impl", "_format", "_data", "_messages",
    "_queue_update", "_handle_gui_updates", "_handle_file_transfer_start", "_handle_file_transfer_part",
    "_gui_input_handle_from_uuid", "_current_file_upload_states",
})
ACCESSORS = ("getattr", "setattr", "hasattr", "delattr")


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _defined_private_names(root: Path) -> set[str]:
    """`_name`s a source tree gives its objects: `self._name = ...`, and methods and class
    attributes called `_name`."""
    names: set[str] = set()
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store) \
                    and isinstance(node.value, ast.Name) and node.value.id in ("self", "cls") and _private(node.attr):
                names.add(node.attr)
            elif isinstance(node, ast.ClassDef):
                for item in node.body:
                    if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)) and _private(item.name):
                        names.add(item.name)
                    targets = item.targets if isinstance(item, ast.Assign) else \
                        [item.target] if isinstance(item, ast.AnnAssign) else []
                    names.update(t.id for t in targets if isinstance(t, ast.Name) and _private(t.id))
    return names


@lru_cache(maxsize=1)
def flagged_names() -> frozenset[str]:
    import viser

    from_viser = _defined_private_names(Path(viser.__file__).parent)
    return VISER_PRIVATE | (from_viser - _defined_private_names(PACKAGE))


def _private_viser_module(module: str) -> bool:
    parts = module.split(".")
    return parts[0] == "viser" and len(parts) > 1 and (_private(parts[1]) or parts[1] == "infra")


def violations(path: Path, flagged: frozenset[str], source: str | None = None) -> list[str]:
    tree = ast.parse(path.read_text() if source is None else source, str(path))
    local = {node.name for node in tree.body if isinstance(node, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))}
    viser_names: set[str] = set()  # names bound to viser or one of its modules
    found = []

    def add(node: ast.AST, what: str) -> None:
        found.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno}: {what}")

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if _private_viser_module(alias.name):
                    add(node, f"import {alias.name}")
                if alias.name.split(".")[0] == "viser":
                    viser_names.add(alias.asname or "viser")
        elif isinstance(node, ast.ImportFrom) and not node.level and (node.module or "").split(".")[0] == "viser":
            for alias in node.names:
                if _private_viser_module(node.module) or _private_viser_module(f"{node.module}.{alias.name}"):
                    add(node, f"from {node.module} import {alias.name}")
                viser_names.add(alias.asname or alias.name)
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr):
            base = node.value
            if isinstance(base, ast.Name) and (base.id in ("self", "cls") or base.id in local):
                continue
            if node.attr in flagged or (isinstance(base, ast.Name) and base.id in viser_names):
                add(node, ast.unparse(node))
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ACCESSORS \
                and len(node.args) >= 2 and isinstance(node.args[1], ast.Constant) and node.args[1].value in flagged:
            add(node, ast.unparse(node))
    return found


def test_only_viser_internals_reaches_into_viser():
    flagged = flagged_names()
    found = [line for path in sorted(PACKAGE.rglob("*.py")) if path != INTERNALS for line in violations(path, flagged)]
    assert not found, "viser's internals outside web/viser_internals.py:\n" + "\n".join(found)


def test_the_check_sees_what_it_should():
    """The scan flags each kind of reach into viser, and not the package's own helpers."""
    source = '''
import viser
from viser import _messages
from viser.infra import WebsockServer
import viser._gui_api
from viser import infra as infra_module


class Own:
    def __init__(self):
        self._port = 1

    def port(self, other):
        return other._port + Own._lock + self._data


def reach(server, handle, client):
    server._websock_server._live_connections
    handle._impl.uuid
    handle._format = "jpeg"
    getattr(client, "_websock_connection")
    viser._anything
'''
    text = "\n".join(violations(PACKAGE / "console" / "probe.py", flagged_names(), source))
    for expected in ("from viser import _messages", "from viser.infra import WebsockServer", "import viser._gui_api",
                     "from viser import infra", "server._websock_server._live_connections", "server._websock_server",
                     "handle._impl", "handle._format", "getattr(client, '_websock_connection')", "viser._anything"):
        assert expected in text, expected
    assert "_port" not in text and "_lock" not in text and "self._data" not in text


# -- part two: each function against a real viser server ----------------------------------

WAIT_S = 20.0


def wait_until(predicate, what: str, timeout_s: float = WAIT_S):
    until = time.monotonic() + timeout_s
    while time.monotonic() < until:
        value = predicate()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


class Tab:
    """A websocket client speaking viser's protocol (the sync websockets client, read on a
    thread): every message the server sends it, decoded with `decode_frame`."""

    HEADER = ("X-Vlmnav-Test", "viser-internals")

    def __init__(self, port: int):
        from websockets.sync.client import connect

        from vlmnav_app.web import viser_internals as vi
        from vlmnav_app.bench.sessions_perf import _camera_message

        self.frames: list[bytes] = []
        self.messages: list[dict] = []
        self.socket = connect(f"ws://127.0.0.1:{port}", subprotocols=[vi.client_subprotocol()],
                              additional_headers=[self.HEADER], max_size=None, open_timeout=WAIT_S)
        self._reader = threading.Thread(target=self._read, name="viser-internals-tab", daemon=True)
        self._reader.start()
        self.socket.send(_camera_message())  # viser counts a client as connected from it

    def _read(self) -> None:
        from websockets.exceptions import ConnectionClosed

        from vlmnav_app.web import viser_internals as vi

        try:
            for payload in self.socket:
                if isinstance(payload, bytes):
                    self.frames.append(payload)
                    self.messages.extend(vi.decode_frame(payload))
        except ConnectionClosed:
            pass

    def received(self, kind: str, **fields) -> dict | None:
        return next((m for m in list(self.messages) if m.get("type") == kind
                     and all(m.get(key) == value for key, value in fields.items())), None)

    def close(self) -> None:
        self.socket.close()
        self._reader.join(timeout=WAIT_S)


@pytest.fixture(scope="module")
def served():
    """A real viser server on a free port, one connected websocket client, its ClientHandle."""
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    tab = None
    try:
        tab = Tab(server.get_port())
        client = wait_until(lambda: next(iter(server.get_clients().values()), None), "the client to connect")
        yield server, tab, client
    finally:
        if tab is not None:
            tab.close()
        server.stop()


def test_messages_is_vipers_message_module():
    from vlmnav_app.web import viser_internals as vi

    for name in ("GuiUpdateMessage", "FileTransferStartUpload", "FileTransferPart", "FileTransferPartAck",
                 "RunJavascriptMessage"):
        assert isinstance(getattr(vi.messages, name), type), name


def test_viser_internals_names_its_viser_version():
    import viser

    from vlmnav_app.web import viser_internals as vi

    assert vi.WRITTEN_FOR in (vi.__doc__ or "")
    assert vi.WRITTEN_FOR.split()[-1].count(".") == 2 and viser.__version__  # "viser X.Y.Z"


def test_websock_server(served):
    from viser.infra import WebsockServer

    from vlmnav_app.web import viser_internals as vi

    server, _, _ = served
    websock = vi.websock_server(server)
    assert isinstance(websock, WebsockServer)
    for method in ("register_handler", "unregister_handler", "on_client_connect", "get_message_buffer", "queue_message"):
        assert callable(getattr(websock, method)), method


def test_client_connection(served):
    from viser.infra import WebsockClientConnection

    from vlmnav_app.web import viser_internals as vi

    _, _, client = served
    connection = vi.client_connection(client)
    assert isinstance(connection, WebsockClientConnection)
    assert callable(connection.queue_message) and callable(connection.register_handler)


def test_live_connections_and_live_connection(served):
    from vlmnav_app.web import viser_internals as vi

    server, _, client = served
    live = vi.live_connections(server)
    assert client.client_id in live
    assert vi.live_connections(server, default=None) is live
    connection = vi.live_connection(server, client.client_id)
    assert connection is live[client.client_id]
    assert connection.request.headers.get(Tab.HEADER[0]) == Tab.HEADER[1]  # the handshake's request
    assert vi.live_connection(server, -1) is None
    # Another viser version, without the attribute: None where asked for, else AttributeError.
    other = SimpleNamespace(_websock_server=SimpleNamespace())
    assert vi.live_connections(other, default=None) is None
    with pytest.raises(AttributeError):
        vi.live_connections(other)


def test_event_loop(served):
    from vlmnav_app.web import viser_internals as vi

    server, _, _ = served
    loop = vi.event_loop(server)
    assert isinstance(loop, asyncio.AbstractEventLoop) and loop.is_running()

    async def where() -> asyncio.AbstractEventLoop:
        return asyncio.get_running_loop()

    assert asyncio.run_coroutine_threadsafe(where(), loop).result(timeout=WAIT_S) is loop


def test_websockets_server_on_port(served):
    from websockets.asyncio.server import Server

    from vlmnav_app.web import viser_internals as vi

    server, _, _ = served
    ws_server = vi.websockets_server_on_port(server.get_port())
    assert isinstance(ws_server, Server)
    assert hasattr(ws_server, "process_request") and callable(ws_server.handler)
    with pytest.raises(RuntimeError, match="websocket server was not found"):
        vi.websockets_server_on_port(1)


def test_incoming_handlers_and_viser_gui_handler(served):
    from vlmnav_app.web import viser_internals as vi

    server, _, client = served
    for message_cls in (vi.messages.GuiUpdateMessage, vi.messages.FileTransferStartUpload, vi.messages.FileTransferPart):
        assert vi.viser_gui_handler(server.gui, message_cls) in vi.incoming_handlers(vi.websock_server(server), message_cls)
        # A client's own GUI registers its handlers on the client's connection.
        assert vi.viser_gui_handler(client.gui, message_cls) in vi.incoming_handlers(vi.client_connection(client),
                                                                                     message_cls)
    assert vi.incoming_handlers(vi.websock_server(server), type("NotAMessage", (), {})) == []


def test_gui_uuid_and_gui_input_handle(served):
    from vlmnav_app.web import viser_internals as vi

    server, tab, _ = served
    button = server.gui.add_button("Internals probe")
    uuid = vi.gui_uuid(button)
    assert isinstance(uuid, str) and vi.gui_input_handle(server.gui, uuid) is button
    assert vi.gui_input_handle(server.gui, "no such uuid") is None
    wait_until(lambda: tab.received("GuiButtonMessage", uuid=uuid), "the button's message, by its uuid")


def test_gui_update_message_and_queue_to_client(served):
    from vlmnav_app.web import viser_internals as vi

    server, tab, client = served
    slider = server.gui.add_slider("Internals slider", min=0.0, max=10.0, step=0.5, initial_value=2.5)
    message = vi.gui_update_message(slider)
    assert isinstance(message, vi.messages.GuiUpdateMessage)
    assert (message.uuid, message.updates) == (vi.gui_uuid(slider), {"value": 2.5})
    vi.queue_to_client(client, message)
    wait_until(lambda: tab.received("GuiUpdateMessage", uuid=vi.gui_uuid(slider), updates={"value": 2.5}),
               "the update sent to the client")


def test_upload_state_and_drop_upload_state(served):
    from vlmnav_app.web import viser_internals as vi

    server, _, client = served
    upload = server.gui.add_upload_button("Internals upload")
    start = vi.messages.FileTransferStartUpload(
        source_component_uuid=vi.gui_uuid(upload), transfer_uuid="internals-transfer", filename="a.txt",
        mime_type="text/plain", part_count=1, size_bytes=3)
    assert vi.upload_state(server.gui, "internals-transfer") is None
    vi.viser_gui_handler(server.gui, vi.messages.FileTransferStartUpload)(client.client_id, start)
    state = vi.upload_state(server.gui, "internals-transfer")
    assert state is not None and state["transferred_bytes"] == 0
    vi.drop_upload_state(server.gui, "internals-transfer")
    assert vi.upload_state(server.gui, "internals-transfer") is None
    vi.drop_upload_state(server.gui, "internals-transfer")  # twice: no error


def _buffered(websock) -> list:
    buffer = websock.get_message_buffer()
    with buffer.buffer_lock:
        return list(buffer.message_from_id.values())


def test_drop_buffered_by_key_and_drop_buffered_where(served):
    from vlmnav_app.web import viser_internals as vi

    server, _, _ = served
    websock = vi.websock_server(server)
    acks = [vi.messages.FileTransferPartAck(None, f"internals-ack-{n}", 1, 2) for n in range(2)]
    for ack in acks:
        websock.queue_message(ack)
    assert all(any(m is ack for m in _buffered(websock)) for ack in acks)
    vi.drop_buffered_by_key(websock, acks[0].redundancy_key())
    assert not any(m is acks[0] for m in _buffered(websock)) and any(m is acks[1] for m in _buffered(websock))
    vi.drop_buffered_by_key(websock, "no such key")  # nothing to drop: no error
    vi.drop_buffered_where(websock, lambda m: isinstance(m, vi.messages.FileTransferPartAck)
                           and m.transfer_uuid.startswith("internals-ack-"))
    assert not any(m is acks[1] for m in _buffered(websock))


def test_run_javascript(served):
    from vlmnav_app.web import viser_internals as vi

    server, tab, _ = served
    source = "window.__vlmnavInternalsProbe = 1;"
    vi.run_javascript(server.gui, source)
    wait_until(lambda: tab.received("RunJavascriptMessage", source=source), "the script on the client")
    # Kept for tabs that connect later.
    assert any(isinstance(m, vi.messages.RunJavascriptMessage) and m.source == source
               for m in _buffered(vi.websock_server(server)))


def test_set_image_bytes(served):
    import numpy as np

    from vlmnav_app.web import viser_internals as vi

    server, tab, _ = served
    image = server.gui.add_image(np.zeros((4, 4, 3), dtype=np.uint8), label="Internals image", format="png")
    data = b"\xff\xd8 stored jpeg bytes \xff\xd9"
    vi.set_image_bytes(image, "jpeg", data)
    uuid = vi.gui_uuid(image)

    def sent(prop: str):
        return [m["updates"][prop] for m in list(tab.messages) if m.get("type") == "GuiUpdateMessage"
                and m.get("uuid") == uuid and prop in (m.get("updates") or {})]

    wait_until(lambda: data in sent("_data") and "jpeg" in sent("_format"), "the image's bytes and format on the client")


def test_client_subprotocol_and_decode_frame(served):
    import viser

    from vlmnav_app.web import viser_internals as vi

    server, tab, client = served
    assert vi.client_subprotocol() == f"viser-v{viser.__version__}"
    assert vi.live_connection(server, client.client_id).subprotocol == vi.client_subprotocol()  # viser accepted it
    frame = tab.frames[0]
    decoded = vi.decode_frame(frame)
    assert decoded and all(isinstance(m, dict) and isinstance(m.get("type"), str) for m in decoded)


def test_every_function_has_a_test_and_a_docstring():
    from vlmnav_app.web import viser_internals as vi

    source = Path(__file__).read_text()
    functions = [name for name in vi.__all__ if callable(getattr(vi, name)) and not isinstance(getattr(vi, name), type)
                 and name != "messages"]
    assert functions
    for name in functions:
        assert getattr(vi, name).__doc__, f"{name} has no docstring"
        assert f"vi.{name}(" in source, f"{name} is not exercised here"


def test_a_push_from_another_thread_sets_the_message_event_on_its_loop(served):
    """viser's push set its asyncio.Event on the pushing thread while the loop added or removed a
    waiter ("deque mutated during iteration": a console step lost with five tabs open). After
    make_message_events_thread_safe a push from the worker's thread leaves the event alone until
    the loop itself sets it: held here by keeping the loop busy."""
    import asyncio
    import threading

    from vlmnav_app.web import viser_internals as vi

    server, _, _ = served
    vi.make_message_events_thread_safe()
    loop, websock = vi.event_loop(server), vi.websock_server(server)
    release, busy = threading.Event(), threading.Event()

    def hold_the_loop() -> None:
        busy.set()
        release.wait(WAIT_S)

    async def woken_by_the_event() -> bool:
        return await vi.message_event(websock).wait()

    # The waiter is queued before the hold, so it starts waiting before the push's set runs: the
    # client's sender clears the event as soon as it wakes, so polling is_set() could miss it.
    woken = asyncio.run_coroutine_threadsafe(woken_by_the_event(), loop)
    loop.call_soon_threadsafe(hold_the_loop)
    assert busy.wait(WAIT_S)
    try:
        vi.message_event(websock).clear()
        server.gui.add_markdown("pushed from the test's thread")  # a push, on this thread
        assert not vi.message_event(websock).is_set()  # not set here, off the loop
    finally:
        release.set()
    assert woken.result(WAIT_S) is True  # the loop set it


def test_a_lone_surrogate_in_a_message_leaves_every_tab_served():
    """viser's sender encodes the buffer with msgpack: one string UTF-8 cannot carry raised there,
    closed the tab and stayed buffered for each tab that connected later. After
    make_message_text_utf8_safe it goes out with U+FFFD instead."""
    import viser

    from vlmnav_app.web import viser_internals as vi

    vi.make_message_text_utf8_safe()
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    tabs = []
    try:
        tabs.append(Tab(server.get_port()))
        wait_until(lambda: server.get_clients(), "the first tab to connect")
        shown = server.gui.add_markdown("answer \ud800 from a model")
        server.gui.add_markdown("the next message")
        wait_until(lambda: any("the next message" in str(m) for m in tabs[0].messages), "the first tab to go on")
        assert any("answer \ufffd from a model" in str(m) for m in tabs[0].messages)
        shown.content = "a later answer"  # viser updates the buffered message in place: kept so
        tabs.append(Tab(server.get_port()))  # the buffer is sent to a tab that connects later
        wait_until(lambda: any("the next message" in str(m) for m in tabs[1].messages), "a later tab to be served")
        assert any("a later answer" in str(m) for m in tabs[1].messages)
    finally:
        for tab in tabs:
            tab.close()
        server.stop()
