"""What a browser sends is checked against what the server offered, before viser applies it.

viser 1.1.1 trusts its clients: a GUI update message may set any property of any handle
(`update_cb: []` replaced the Step button's callbacks list, so Step was dead for every tab), and
a value is only cast to the handle's type, never checked (a scene the dropdown did not offer, a
rate of NaN or 1e308). A hostile or broken client is one tab among others, so the console takes
over viser's handlers for the messages a client can send about the GUI and passes on only:

- GUI updates that set `value` alone, on a handle that is visible and enabled, to a value the
  handle offers: one of a dropdown's or button group's options, a finite number inside a
  slider's or number box's range, a bool for a checkbox or button, a str of bounded length for a
  text box. Anything else is dropped; the sending tab is told in one line and its widget is put
  back to the server's value.
- uploads to an upload button whose declared size is within the upload limit (refused at the
  start, before any part is kept), at most `max_uploads_in_flight` at a time; the upload
  acknowledgements viser keeps for replay are pruned as the upload proceeds and once it ends
  (viser kept every one forever and replayed them to every new tab). An upload that sent no
  part for `upload_stall_s` is dropped when the next upload starts (its tab is told), so a tab
  that starts uploads and sends nothing cannot hold the cap (issue 25, item 12).

And for the connections themselves: at most `max_connections` at once (each can hold up to
about 50 MB of buffered messages); beyond that the page and the websocket get
`503 too many open tabs` (one line). A connection that sends a frame that is not a viser message
is closed with one log line, not a traceback per frame. docs/RELIABILITY.md says what only viser
itself can fix.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from dataclasses import dataclass, field
from http import HTTPStatus
from typing import Callable

import viser

from . import viser_internals as vi
from .access import Refusal
from .limits import GuardLimits, UploadLimits
from .viser_internals import messages
from .uploads import UploadError, check_declared_size

log = logging.getLogger(__name__)

CLOSE_CODE_TOO_MANY = 1013  # websocket "try again later"
CLOSE_CODE_MALFORMED = 1007  # websocket "invalid frame payload data"


@dataclass
class _Transfer:
    client_id: int
    size: int  # declared
    received: int = 0
    last_ack_key: str | None = None  # the newest acknowledgement still buffered
    last_part_at: float = field(default_factory=time.monotonic)  # start, then each part


class Refused(ValueError):
    """A client's GUI update that the console does not accept; the text goes to that tab."""


def check_update(handle, updates: object, limits: GuardLimits) -> object:
    """The value a client may set on `handle` with GUI update `updates`; Refused otherwise."""
    label = getattr(handle, "label", None) or "this control"
    if not isinstance(updates, dict) or set(updates) != {"value"}:
        raise Refused(f"{label}: only its value can be changed from the page")
    if not handle.visible or handle.disabled:
        raise Refused(f"{label} is not available right now")
    return check_value(handle, updates["value"], limits)


def check_value(handle, value: object, limits: GuardLimits) -> object:
    label = getattr(handle, "label", None) or "this control"
    if isinstance(handle, (viser.GuiDropdownHandle, viser.GuiButtonGroupHandle)):
        if not isinstance(value, str) or value not in handle.options:
            raise Refused(f"{label}: {_shown(value)} is not one of the choices offered")
        return value
    if isinstance(handle, (viser.GuiSliderHandle, viser.GuiNumberHandle)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise Refused(f"{label}: {_shown(value)} is not a number")
        low, high = handle.min, handle.max
        if (low is not None and value < low) or (high is not None and value > high):
            raise Refused(f"{label}: {_shown(value)} is outside {low}..{high}")
        return value
    if isinstance(handle, viser.GuiButtonHandle):
        if value is not True:
            raise Refused(f"{label}: a button can only be pressed")
        return value
    if isinstance(handle, viser.GuiCheckboxHandle):
        if not isinstance(value, bool):
            raise Refused(f"{label}: {_shown(value)} is not on or off")
        return value
    if isinstance(handle, viser.GuiTextHandle):
        if not isinstance(value, str):
            raise Refused(f"{label}: {_shown(value)} is not text")
        if len(value) > limits.max_text_chars:
            raise Refused(f"{label}: {len(value)} characters; the limit is {limits.max_text_chars}")
        return value
    # Upload buttons get their value from a file transfer, never from an update; any other kind
    # of input is one the console does not offer.
    raise Refused(f"{label} cannot be set from the page")


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


class GuiGuard:
    """Installed once per server (`install`); `tell(client_id, text)` informs one tab.

    With `client` (per-client sessions, sessions.py), it guards that client's own GUI
    (`client.gui`, whose handlers viser registers on the client's connection) instead."""

    def __init__(self, server: viser.ViserServer, upload_limits: UploadLimits = UploadLimits(),
                 limits: GuardLimits = GuardLimits(), tell: Callable[[int, str], None] | None = None,
                 client=None):
        self.server = server
        self.upload_limits = upload_limits
        self.limits = limits
        self._tell = tell or self._notify
        self._client = client
        self._gui = client.gui if client is not None else server.gui
        self._websock = vi.client_connection(client) if client is not None else vi.websock_server(server)
        self._loop_owner = server  # the event loop lives on the server
        self._uploads: dict[str, _Transfer] = {}  # in flight, by transfer uuid
        self.refusals = 0  # how many client messages were dropped (tests read it)

    # -- installation ----------------------------------------------------------------------

    def install(self) -> "GuiGuard":
        gui, websock = self._gui, self._websock
        self._handle_update = _take_handler(websock, messages.GuiUpdateMessage,
                                            vi.viser_gui_handler(gui, messages.GuiUpdateMessage))
        self._handle_start = _take_handler(websock, messages.FileTransferStartUpload,
                                           vi.viser_gui_handler(gui, messages.FileTransferStartUpload))
        self._handle_part = _take_handler(websock, messages.FileTransferPart,
                                          vi.viser_gui_handler(gui, messages.FileTransferPart))
        websock.register_handler(messages.GuiUpdateMessage, self._checked_update)
        websock.register_handler(messages.FileTransferStartUpload, self._checked_upload_start)
        websock.register_handler(messages.FileTransferPart, self._checked_upload_part)
        if self._client is None:  # a client's own guard ends with its connection
            self.server.on_client_disconnect(lambda client: self.forget_client(client.client_id))
        return self

    # -- GUI updates -----------------------------------------------------------------------

    async def _checked_update(self, client_id: int, message) -> None:
        uuid = getattr(message, "uuid", None)
        handle = vi.gui_input_handle(self._gui, uuid) if isinstance(uuid, str) else None
        if handle is None:
            return  # viser ignores updates for unknown handles too
        try:
            value = check_update(handle, getattr(message, "updates", None), self.limits)
        except Refused as refused:
            self._refuse(client_id, str(refused))
            self._restore(client_id, handle)
            return
        message.updates = {"value": value}
        await self._handle_update(client_id, message)

    def _restore(self, client_id: int, handle) -> None:
        """Put the refusing tab's widget back to the server's value (the page had already
        shown the value it sent)."""
        client = self.server.get_clients().get(client_id)
        if client is not None and not isinstance(handle, viser.GuiButtonHandle):
            vi.queue_to_client(client, vi.gui_update_message(handle))

    # -- uploads ---------------------------------------------------------------------------

    def _checked_upload_start(self, client_id: int, message) -> None:
        uuid = getattr(message, "source_component_uuid", None)
        handle = vi.gui_input_handle(self._gui, uuid) if isinstance(uuid, str) else None
        if not isinstance(handle, viser.GuiUploadButtonHandle):
            return
        try:
            parts, size = message.part_count, message.size_bytes
            if not (type(parts) is int and type(size) is int and isinstance(message.transfer_uuid, str)) \
                    or not (0 < parts <= size or parts == size == 0):
                raise UploadError("the upload's size and parts do not add up")
            check_declared_size(message.size_bytes, self.upload_limits)
            if handle.disabled:
                raise UploadError("uploads are not available right now")
            self._drop_stalled()
            if len(self._uploads) >= self.limits.max_uploads_in_flight:
                raise UploadError("another upload is still in progress; try again in a moment")
        except UploadError as error:
            self._refuse(client_id, f"Upload refused: {error}")
            self._end_spinner(client_id, message)
            return
        self._uploads[message.transfer_uuid] = _Transfer(client_id, message.size_bytes)
        self._handle_start(client_id, message)
        self._after_upload_message(message.transfer_uuid)

    def _checked_upload_part(self, client_id: int, message) -> None:
        transfer = getattr(message, "transfer_uuid", None)
        if not isinstance(transfer, str):
            return
        state = self._uploads.get(transfer)
        content = getattr(message, "content", None)
        if state is None or state.client_id != client_id or not isinstance(content, bytes) \
                or type(getattr(message, "part_index", None)) is not int:
            return
        state.received += len(content)
        state.last_part_at = time.monotonic()
        if state.received > state.size:  # more bytes than declared: viser would keep them all
            vi.drop_upload_state(self._gui, transfer)
            self._uploads.pop(transfer, None)
            self._drop_acks(transfer)
            self._refuse(client_id, "Upload refused: it sent more bytes than it declared")
            return
        self._handle_part(client_id, message)
        self._after_upload_message(transfer)

    def _after_upload_message(self, transfer: str) -> None:
        """Keep only the newest acknowledgement of this transfer (found by its redundancy key,
        not by a scan of the buffer); once viser has finished the transfer, drop the last one
        a moment later."""
        state = self._uploads.get(transfer)
        if state is None:
            return
        in_viser = vi.upload_state(self._gui, transfer)
        transferred = in_viser["transferred_bytes"] if in_viser is not None else state.size
        key = messages.FileTransferPartAck(None, transfer, transferred, state.size).redundancy_key()
        if state.last_ack_key is not None and state.last_ack_key != key:
            self._drop_buffered(state.last_ack_key)
        state.last_ack_key = key
        if in_viser is None:  # finished (or dropped by viser)
            self._uploads.pop(transfer, None)
            loop = vi.event_loop(self._loop_owner)
            loop.call_soon_threadsafe(loop.call_later, self.limits.ack_linger_s, self._drop_acks, transfer)

    def _drop_buffered(self, redundancy_key: str) -> None:
        vi.drop_buffered_by_key(self._websock, redundancy_key)

    def _drop_acks(self, transfer: str) -> None:
        vi.drop_buffered_where(
            self._websock, lambda m: isinstance(m, messages.FileTransferPartAck) and m.transfer_uuid == transfer)

    def _drop_stalled(self) -> None:
        """Uploads that sent no part for `upload_stall_s` stop counting; viser's partial
        buffer goes with them and their tab is told (its later parts are ignored)."""
        now = time.monotonic()
        for transfer, state in list(self._uploads.items()):
            if now - state.last_part_at > self.limits.upload_stall_s:
                self._uploads.pop(transfer, None)
                vi.drop_upload_state(self._gui, transfer)
                self._drop_acks(transfer)
                self._refuse(state.client_id, f"Upload stopped: no data arrived for "
                                              f"{self.limits.upload_stall_s:g} s; choose the file again")

    def forget_client(self, client_id: int) -> None:
        """A tab closed: its unfinished uploads no longer count (viser drops their parts)."""
        for transfer in [t for t, state in self._uploads.items() if state.client_id == client_id]:
            self._uploads.pop(transfer, None)
            self._drop_acks(transfer)

    def _end_spinner(self, client_id: int, message) -> None:
        """The refused tab's upload notification waits for its bytes to be acknowledged: tell
        it, and it alone, that the transfer is over."""
        client = self.server.get_clients().get(client_id)
        if client is not None:
            size = message.size_bytes if isinstance(message.size_bytes, int) else 0
            vi.queue_to_client(client, messages.FileTransferPartAck(
                source_component_uuid=message.source_component_uuid, transfer_uuid=str(message.transfer_uuid),
                transferred_bytes=size, total_bytes=size))

    # -- telling ---------------------------------------------------------------------------

    def _refuse(self, client_id: int, text: str) -> None:
        self.refusals += 1
        log.info("refused a message from client %s: %s", client_id, text)
        self._tell(client_id, text)

    def _notify(self, client_id: int, text: str) -> None:
        client = self.server.get_clients().get(client_id)
        if client is not None:
            client.add_notification("Not done", text, auto_close_seconds=6.0, color="yellow")


def _take_handler(websock, message_cls, handler):
    """Remove viser's own handler for `message_cls` and return it (the guard calls it after
    its checks). Refuse to run unguarded when viser's handlers are not where expected."""
    handlers = vi.incoming_handlers(websock, message_cls)
    if handler not in handlers:
        raise RuntimeError(f"cannot guard {message_cls.__name__} with this viser version")
    websock.unregister_handler(message_cls, handler)
    return handler


class ConnectionLimit:
    """A HandshakeGuard (access.install_guards): no more than `limit` connections at once."""

    def __init__(self, server: viser.ViserServer, limit: int):
        self._live = vi.live_connections(server)
        self.limit = limit

    def refusal(self, request) -> Refusal | None:
        upgrade = (request.headers.get("Upgrade") or "").lower() == "websocket"
        page = request.path.split("?", 1)[0] in ("/", "/index.html")
        # Checked at the handshake and again once connected (install_guards): the connection
        # itself is not one of the others.
        others = sum(1 for connection in tuple(self._live.values()) if connection.request is not request)
        if (upgrade or page) and others >= self.limit:
            return Refusal(HTTPStatus.SERVICE_UNAVAILABLE,
                           f"too many open tabs: this console serves at most {self.limit} at once; "
                           "close one and reload\n", CLOSE_CODE_TOO_MANY)
        return None

    def response_headers(self, request) -> dict[str, str]:
        return {}


def quiet_malformed_frames(server: viser.ViserServer) -> None:
    """A connection whose frames are not viser messages is closed with one log line (viser's
    handler raised, and websockets logged a full traceback for each such connection)."""
    ws_server = vi.websockets_server_on_port(server.get_port())
    original = ws_server.handler

    async def handler(connection) -> None:
        try:
            await original(connection)
        except asyncio.CancelledError:
            raise
        except Exception as error:  # the frame could not be decoded or dispatched
            log.warning("closed a connection that sent a malformed message (%s)", type(error).__name__)
            await connection.close(CLOSE_CODE_MALFORMED, "malformed message")

    ws_server.handler = handler
    loop = vi.event_loop(server)
    loop.call_soon_threadsafe(loop.set_exception_handler, _one_line_task_errors)


def _one_line_task_errors(loop, context) -> None:
    """viser dispatches each client message in its own task; one that a malformed message
    made fail is logged in one line (with the traceback at debug level only)."""
    error = context.get("exception")
    log.warning("a client message could not be handled: %s", f"{type(error).__name__}: {error}"[:200]
                if error is not None else context.get("message", "?"))
    log.debug("details", exc_info=error)
