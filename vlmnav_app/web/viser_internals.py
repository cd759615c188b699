"""Every use of viser's private internals, in one module (issue 26).

Written against viser 1.1.1 (websockets 16). viser offers no public API for what the console's
guards need (the HTTP handshake, the connections and their requests, the handlers of incoming
GUI messages, the message buffer replayed to new tabs) nor for sending bytes an image handle
should show as they are; so the console reaches into viser's private attributes and modules, and
only here. Every other module calls the functions below (tests/test_viser_internals.py fails on
any other reach into viser: a private import, or an attribute viser keeps private).

On a viser upgrade, check each function against the new viser (tests/test_viser_internals.py
calls each one against a real server, so a broken one fails by name):

- `viser/_viser.py`: `ViserServer._websock_server`, `ClientHandle._websock_connection`;
- `viser/_gui_api.py`: `GuiApi._websock_interface`, `_gui_input_handle_from_uuid`,
  `_current_file_upload_states` (a dict by transfer uuid with "transferred_bytes"), and its
  handlers `_handle_gui_updates`, `_handle_file_transfer_start`, `_handle_file_transfer_part`;
- `viser/_gui_handles.py`: a handle's `_impl.uuid`; an image handle's `_format` / `_data` props;
- `viser/_messages.py`: the message classes used here (GuiUpdateMessage, FileTransferStartUpload,
  FileTransferPart, FileTransferPartAck with its redundancy_key(), RunJavascriptMessage);
- `viser/infra/_infra.py`: `WebsockServer._live_connections` (client id -> websockets
  ServerConnection, with `.request`), `_background_event_loop`, `_incoming_handlers`,
  `register_handler` / `unregister_handler` / `on_client_connect`, the websockets server viser
  keeps in a local variable of its background worker (found by its port), the wire format of an
  outgoing frame (`_message_producer`) and the client subprotocol `viser-v{version}`;
- `viser/infra/_async_message_buffer.py`: `AsyncMessageBuffer.buffer_lock`,
  `id_from_redundancy_key`, `pop_message_locked`, `remove_from_buffer`, `push`, `message_event`
  and `event_loop` (`make_message_events_thread_safe`);
- `viser/infra/_messages.py`: `Message.as_serializable_dict`, the dict the sender encodes
  (`make_message_text_utf8_safe`).
"""

from __future__ import annotations

import asyncio
import gc
from typing import Any, Callable

from viser import _messages as messages  # noqa: F401 - re-exported: the message classes

from vlmnav_app.utf8_text import utf8_safe

WRITTEN_FOR = "viser 1.1.1"

__all__ = [
    "WRITTEN_FOR", "messages", "websock_server", "client_connection", "live_connections", "live_connection",
    "event_loop", "websockets_server_on_port", "incoming_handlers", "viser_gui_handler", "gui_input_handle",
    "upload_state", "drop_upload_state", "gui_uuid", "gui_update_message", "queue_to_client",
    "drop_buffered_by_key", "drop_buffered_where", "run_javascript", "set_image_bytes", "client_subprotocol",
    "decode_frame", "make_message_events_thread_safe", "make_message_text_utf8_safe", "message_event",
]

_MISSING: Any = object()


# -- the websocket layer --------------------------------------------------------------------

def websock_server(server) -> Any:
    """viser's own websocket layer of `server` (`viser.infra.WebsockServer`, kept in the private
    `ViserServer._websock_server`): its handlers, connections, event loop and message buffer are
    what the guards work on, and viser exposes none of them."""
    return server._websock_server


def client_connection(client) -> Any:
    """The websocket connection of one client (`viser.infra.WebsockClientConnection`, the
    private `ClientHandle._websock_connection`): to register handlers on a client's own GUI and
    to send a message to that client alone (viser's public API sends to all, or via handles)."""
    return client._websock_connection


def live_connections(server, default: Any = _MISSING) -> Any:
    """The open websockets connections of `server` by client id (the private
    `WebsockServer._live_connections`; each has the handshake's `.request`, its cookies and
    headers, which viser does not hand out). With `default`, that is returned where viser has no
    such attribute (another viser version) instead of raising AttributeError."""
    websock = websock_server(server)
    if default is _MISSING:
        return websock._live_connections
    return getattr(websock, "_live_connections", default)


def live_connection(server, client_id: int) -> Any:
    """The websockets connection of client `client_id` (None when it is not open): see
    `live_connections`."""
    return websock_server(server)._live_connections.get(client_id)


def event_loop(server) -> Any:
    """The asyncio loop viser's websocket server runs on (the private
    `WebsockServer._background_event_loop`): the guards schedule work on it (closing a
    connection, dropping an acknowledgement later, its exception handler)."""
    return websock_server(server)._background_event_loop


def websockets_server_on_port(port: int) -> Any:
    """The websockets Server listening on `port` (viser keeps it in a local variable of its
    background worker, so it is found among all objects by its listening socket): the access
    guards wrap its `process_request` (viser has no hook for the HTTP handshake) and its
    `handler`."""
    from websockets.asyncio.server import Server

    for candidate in gc.get_objects():
        # type() rather than isinstance(): no object's __class__ hook runs during the scan.
        if issubclass(type(candidate), Server) and getattr(candidate, "server", None) is not None:
            if any(sock.getsockname()[1] == port for sock in candidate.server.sockets or ()):
                return candidate
    raise RuntimeError("cannot enforce the access token: viser's websocket server was not found")


def incoming_handlers(websock, message_cls) -> list:
    """The handlers registered for `message_cls` on `websock` (a server's or a client's websocket
    layer; the private `WebsockMessageHandler._incoming_handlers`): the GUI guard checks viser's
    own handler is there before it takes its place. viser has register/unregister, no lookup."""
    return websock._incoming_handlers.get(message_cls, [])


# -- the GUI ------------------------------------------------------------------------------

_GUI_HANDLERS = {
    messages.GuiUpdateMessage: "_handle_gui_updates",
    messages.FileTransferStartUpload: "_handle_file_transfer_start",
    messages.FileTransferPart: "_handle_file_transfer_part",
}


def viser_gui_handler(gui, message_cls) -> Callable:
    """viser's own handler on `gui` (a `GuiApi`) for what a client sends about the GUI:
    GuiUpdateMessage, FileTransferStartUpload or FileTransferPart (the private
    `GuiApi._handle_gui_updates`, `_handle_file_transfer_start`, `_handle_file_transfer_part`).
    The GUI guard unregisters it and calls it after its own checks: viser has no hook to check
    a client's message before it is applied."""
    return getattr(gui, _GUI_HANDLERS[message_cls])


def gui_input_handle(gui, uuid: str) -> Any:
    """The input handle with `uuid` on `gui` (None if there is none; the private
    `GuiApi._gui_input_handle_from_uuid`): the guard checks a client's update against it."""
    return gui._gui_input_handle_from_uuid.get(uuid)


def upload_state(gui, transfer: str) -> dict | None:
    """viser's state of an upload in progress (a dict with "transferred_bytes"; None once viser
    has finished or dropped it; the private `GuiApi._current_file_upload_states`)."""
    return gui._current_file_upload_states.get(transfer)


def drop_upload_state(gui, transfer: str) -> None:
    """Make viser forget an upload in progress and the parts it kept (the private
    `GuiApi._current_file_upload_states`): viser has no way to cancel an upload."""
    gui._current_file_upload_states.pop(transfer, None)


def gui_uuid(handle) -> str:
    """The uuid of a GUI handle (the private `handle._impl.uuid`): the id GUI messages name it by."""
    return handle._impl.uuid


def gui_update_message(handle) -> Any:
    """A GuiUpdateMessage that sets `handle`'s widget back to the server's value (viser only
    sends one when the value changes; the guard puts back a widget the page changed itself)."""
    return messages.GuiUpdateMessage(gui_uuid(handle), {"value": handle.value})


def set_image_bytes(handle, fmt: str, data: bytes) -> None:
    """Make image handle `handle` show encoded image bytes as they are: its private `_format`
    and `_data` props (viser's public `image` setter takes an array and would decode and
    re-encode a stored JPEG)."""
    handle._format = fmt
    handle._data = data


# -- sending ------------------------------------------------------------------------------

def queue_to_client(client, message) -> None:
    """Send a viser message to one client alone, through its connection (see
    `client_connection`)."""
    client_connection(client).queue_message(message)


def run_javascript(gui, source: str) -> None:
    """Queue a RunJavascriptMessage on `gui`'s websocket interface (the private
    `GuiApi._websock_interface`; the way viser itself ships plotly.js). Through a server's GUI it
    is kept in viser's message buffer, so every tab that connects, now or later, runs it."""
    gui._websock_interface.queue_message(messages.RunJavascriptMessage(source=source))


def drop_buffered_by_key(websock, redundancy_key: str) -> None:
    """Remove the message with `redundancy_key` from the buffer `websock` replays to new tabs
    (viser's `AsyncMessageBuffer`, under its lock; it has no public removal by key)."""
    buffer = websock.get_message_buffer()
    with buffer.buffer_lock:
        message_id = buffer.id_from_redundancy_key.get(redundancy_key)
        if message_id is not None:
            buffer.pop_message_locked(message_id)


def drop_buffered_where(websock, match: Callable[[Any], bool]) -> None:
    """Remove every message `match` accepts from the buffer `websock` replays to new tabs."""
    websock.get_message_buffer().remove_from_buffer(match)


# -- the wire -----------------------------------------------------------------------------

def client_subprotocol() -> str:
    """The websocket subprotocol a client offers to this viser (viser reads the client's
    version from it): for clients that are not viser's page (sessions-perf, tests)."""
    import viser

    return f"viser-v{viser.__version__}"


def decode_frame(payload: bytes) -> list[dict]:
    """The messages in one binary frame viser sent (viser.infra's `_message_producer`: 8 bytes
    of msgpack size, 8 of compressed size, the zstd-compressed msgpack {"messages": [...]}; any
    raw buffers after it are not read)."""
    import msgspec
    import zstandard

    size = int.from_bytes(payload[:8], "little")
    compressed = int.from_bytes(payload[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(payload[16:16 + compressed], max_output_size=size)
    return msgspec.msgpack.decode(inner)["messages"]


class _LoopEvent:
    """An asyncio.Event whose `set()` from another thread is handed to its own loop.

    viser 1.1.1's `AsyncMessageBuffer.push` calls `message_event.set()` on the caller's thread
    (and again through `call_soon_threadsafe`). asyncio.Event is not thread-safe: `set()` walks
    the event's waiters while the loop thread adds or removes one, and with several tabs open a
    step's status update raised "RuntimeError: deque mutated during iteration" in the console's
    worker (the step was lost, the tabs saw "Internal error"). Only the loop awaits the event,
    so setting it on the loop loses nothing."""

    def __init__(self, event: asyncio.Event, loop: asyncio.AbstractEventLoop):
        self._event, self._loop = event, loop

    def set(self) -> None:
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is self._loop:
            self._event.set()
            return
        try:
            self._loop.call_soon_threadsafe(self._event.set)
        except RuntimeError:
            pass  # the loop is closed: no consumer is left to wake (viser tolerates this too)

    def __getattr__(self, name: str) -> Any:  # wait, clear, is_set: the loop's own calls
        return getattr(self._event, name)


def make_message_events_thread_safe() -> None:
    """Once per process: every message buffer's `message_event` becomes a `_LoopEvent` on the
    first push (see its docstring; docs/upstream/viser-1.1.1-message-event.md)."""
    from viser.infra._async_message_buffer import AsyncMessageBuffer

    if getattr(AsyncMessageBuffer, "_vlmnav_thread_safe", False):
        return
    original = AsyncMessageBuffer.push

    def push(self, message) -> None:
        if not isinstance(self.message_event, _LoopEvent):
            self.message_event = _LoopEvent(self.message_event, self.event_loop)
        original(self, message)

    AsyncMessageBuffer.push = push  # type: ignore[method-assign]  # the patch itself, on purpose
    setattr(AsyncMessageBuffer, "_vlmnav_thread_safe", True)  # our marker (read by getattr above)


def make_message_text_utf8_safe() -> None:
    """Once per process: every message goes out with its lone surrogates replaced
    (`utf8_text.utf8_safe` on `Message.as_serializable_dict`, what viser's sender msgpack-encodes).
    One string that UTF-8 cannot carry (a model's answer `"\\ud800"`, a name from a file) raised
    in the sender, closed every tab, and stayed in the buffer for every tab that connected
    later. Cleaned on the way out, not on push: viser keeps the handle's props object inside the
    buffered message and updates it in place, so a copy made on push would go stale."""
    from viser.infra._messages import Message

    if getattr(Message, "_vlmnav_utf8_safe", False):
        return
    original = Message.as_serializable_dict

    def as_serializable_dict(self, binary_buffers=None):
        return utf8_safe(original(self, binary_buffers))

    Message.as_serializable_dict = as_serializable_dict  # type: ignore[method-assign]  # the patch itself, on purpose
    setattr(Message, "_vlmnav_utf8_safe", True)  # our marker (read by getattr above)


def message_event(websock) -> Any:
    """The server-wide message buffer's event (what `make_message_events_thread_safe` wraps)."""
    return websock.get_message_buffer().message_event
