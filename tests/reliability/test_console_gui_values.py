"""A client may send any GUI message: the console checks each against what it offered.

A hostile client here is a real websocket speaking viser's wire format (hostile.py) to a real
console. It sends values no page would: an option the dropdown did not offer (a scene path),
NaN, inf, negative and huge numbers, a property other than the value (the callbacks list),
frames that are not viser messages, more connections than the console serves, and uploads
whose acknowledgements viser would keep forever."""

from __future__ import annotations

import http.client
import json
import logging
import time

import pytest

from vlmnav_app.web.limits import GuardLimits
from vlmnav_app.testing.console import console_app

from tests.conftest import wait_until

from .hostile import HostileClient

WAIT_S = 20


def settled(app) -> None:
    """No job running or queued (the worker has caught up)."""
    wait_until(lambda: not app.worker.busy, "the worker to finish", timeout_s=WAIT_S)


def uuid(handle) -> str:
    return handle._impl.uuid


@pytest.fixture(scope="module")
def app():
    with console_app(mode="auto") as app:
        yield app


@pytest.fixture
def hostile(app):
    with HostileClient(app.server.get_port()) as client:
        client.connect_camera()
        wait_until(lambda: len(app.server.get_clients()) >= 1, "the client to count as connected", timeout_s=WAIT_S)
        yield client


def click(client, handle) -> None:
    client.send("GuiUpdateMessage", uuid=uuid(handle), updates={"value": True})


def test_a_client_cannot_replace_a_buttons_callbacks(app, hostile):
    settled(app)
    hostile.send("GuiUpdateMessage", uuid=uuid(app.panels.step), updates={"update_cb": []})
    hostile.send("GuiUpdateMessage", uuid=uuid(app.panels.step), updates={"value": True, "update_cb": []})
    hostile.send("GuiUpdateMessage", uuid=uuid(app.panels.step), updates={"disabled": True})
    wait_until(lambda: hostile.saw("only its value can be changed"), "the refusal of a prop other than value", timeout_s=WAIT_S)
    assert app.panels.step._impl.update_cb and not app.panels.step.disabled
    before = app.session.counters.steps
    click(hostile, app.panels.step)  # Step still steps
    wait_until(lambda: app.session.counters.steps == before + 1, "Step to step", timeout_s=WAIT_S)
    settled(app)


def scene_file(tmp_path) -> str:
    path = tmp_path / "probe.json"
    path.write_text(json.dumps({"rooms": []}))
    return str(path)


# handle attribute, a value the page never offers, what the refusal says
NOT_OFFERED = {
    "scene_path": ("scene", scene_file, "not one of the choices"),
    "scene_missing": ("scene", lambda tmp: "/nonexistent/secret.json", "not one of the choices"),
    "method": ("method", lambda tmp: "rm -rf", "not one of the choices"),
    "mode": ("mode", lambda tmp: "God mode", "not one of the choices"),
    "mode_not_text": ("mode", lambda tmp: 3, "not one of the choices"),
    "rate_nan": ("rate", lambda tmp: float("nan"), "not a number"),
    "rate_inf": ("rate", lambda tmp: float("inf"), "not a number"),
    "rate_negative": ("rate", lambda tmp: -1.0, "outside"),
    "rate_huge": ("rate", lambda tmp: 1e308, "outside"),
    "rate_text": ("rate", lambda tmp: "fast", "not a number"),
    "rate_bool": ("rate", lambda tmp: True, "not a number"),
    "checkbox_text": ("follow", lambda tmp: "yes", "not on or off"),
    "model_huge": ("model", lambda tmp: "m" * 1_000_000, "the limit is"),
    "model_not_text": ("model", lambda tmp: {"a": 1}, "not text"),
    "choice": ("choices", lambda tmp: "99", "not one of the choices"),
    "example": ("example_goal", lambda tmp: "../../etc/passwd", "not one of the choices"),
    "button_false": ("step", lambda tmp: "later", "can only be pressed"),
}


@pytest.mark.parametrize("case", sorted(NOT_OFFERED))
def test_a_value_not_offered_is_refused_and_the_sender_told(app, hostile, case, tmp_path):
    name, make_value, phrase = NOT_OFFERED[case]
    handle = getattr(app.panels, name)
    settled(app)
    before, scene = handle.value, app.session.scene_name
    hostile.send("GuiUpdateMessage", uuid=uuid(handle), updates={"value": make_value(tmp_path)})
    wait_until(lambda: hostile.saw(phrase), f"the sending tab was not told ({phrase!r})", timeout_s=WAIT_S)
    assert handle.value == before
    click(hostile, app.panels.new_episode)  # what would load the refused scene or method
    time.sleep(0.2)
    settled(app)
    assert app.session.scene_name == scene and handle.value == before
    assert not hostile.saw("not valid JSON") and not hostile.saw("not found")  # no probing of paths


def test_a_disabled_or_hidden_control_cannot_be_used(app, hostile):
    settled(app)
    app.panels.accept.disabled = True
    hostile.send("GuiUpdateMessage", uuid=uuid(app.panels.accept), updates={"value": True})
    wait_until(lambda: hostile.saw("not available right now"), "the refusal of a disabled button", timeout_s=WAIT_S)


def test_the_controller_refuses_a_scene_the_page_did_not_offer(app, tmp_path):
    from vlmnav_app.errors import UserError

    with pytest.raises(UserError, match="is offered"):
        app.new_episode(scene=scene_file(tmp_path))


# -- frames, connections, uploads ---------------------------------------------------------------

MALFORMED = {
    "not_msgpack": b"\xc1\xff garbage",
    "a_list": b"\x93\x01\x02\x03",
    "unknown_type": b"\x81\xa4type\xa7NoSuchM",
    "missing_fields": b"\x81\xa4type\xb0GuiUpdateMessage",
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_a_malformed_frame_closes_that_connection_quietly(app, case, caplog, capfd):
    with caplog.at_level(logging.INFO):
        with HostileClient(app.server.get_port()) as client:
            client.send_raw(MALFORMED[case])
            wait_until(lambda: client.closed is not None, "the malformed connection to close", timeout_s=WAIT_S)
        with HostileClient(app.server.get_port()) as other:  # the server serves on
            wait_until(lambda: other.received > 0, "a new client to be served", timeout_s=WAIT_S)
    assert not [r for r in caplog.records if r.exc_info], [r.getMessage() for r in caplog.records if r.exc_info]
    assert "Traceback" not in capfd.readouterr().err
    assert any("malformed message" in r.getMessage() for r in caplog.records)


def test_a_bad_message_of_a_known_type_is_one_line(app, caplog, capfd):
    with caplog.at_level(logging.INFO):
        with HostileClient(app.server.get_port()) as client:
            client.connect_camera()
            client.send("CommandTriggerMessage", uuid=["not", "hashable"])
            client.send("GuiUpdateMessage", uuid=uuid(app.panels.rate), updates=5)
            wait_until(lambda: client.saw("only its value can be changed"), "the refusal of updates that are not a dict", timeout_s=WAIT_S)
            time.sleep(0.5)
        import gc

        gc.collect()  # a failed task's "exception was never retrieved" is reported when it is freed
    assert "Traceback" not in capfd.readouterr().err
    assert not [r for r in caplog.records if r.exc_info]


def page_status(port: int) -> tuple[int, str]:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        connection.request("GET", "/")
        response = connection.getresponse()
        return response.status, response.read().decode("utf-8", "replace")
    finally:
        connection.close()


def test_connections_beyond_the_limit_get_a_clear_refusal(app):
    from websockets.exceptions import InvalidStatus

    limit = GuardLimits().max_connections
    port = app.server.get_port()
    live = app.server._websock_server._live_connections
    wait_until(lambda: not live, "the other tests' clients to go", timeout_s=WAIT_S)  # the other tests' clients have gone
    opened = []
    try:
        for count in range(1, limit + 1):
            opened.append(HostileClient(port).__enter__())
            wait_until(lambda: len(live) == count, "the connection to register", timeout_s=WAIT_S)  # registered once its handler runs
        with pytest.raises(InvalidStatus) as refused:
            HostileClient(port).__enter__()
        assert refused.value.response.status_code == 503
        status, text = page_status(port)
        assert status == 503 and "too many open tabs" in text and "\n" not in text.strip()
        opened.pop().__exit__(None, None, None)
        wait_until(lambda: len(app.server._websock_server._live_connections) < limit, "the closed connection to go", timeout_s=WAIT_S)
        assert page_status(port)[0] == 200
    finally:
        for client in opened:
            client.__exit__(None, None, None)


def acks_kept(app) -> int:
    from viser import _messages

    buffer = app.server._websock_server.get_message_buffer()
    return sum(isinstance(m, _messages.FileTransferPartAck) for m in list(buffer.message_from_id.values()))


def test_upload_acknowledgements_are_not_kept_forever(app, hostile):
    settled(app)
    from .test_console_uploads import encoded

    content = encoded("PNG", (160, 120))
    part = 2  # many small parts, as a hostile client may send them
    chunks = [content[i:i + part] for i in range(0, len(content), part)]
    hostile.send("FileTransferStartUpload", source_component_uuid=uuid(app.panels.upload), transfer_uuid="t-1",
                 filename="goal.png", mime_type="image/png", part_count=len(chunks), size_bytes=len(content))
    for index, chunk in enumerate(chunks):
        hostile.send("FileTransferPart", source_component_uuid=uuid(app.panels.upload), transfer_uuid="t-1",
                     part_index=index, content=chunk)
    assert len(chunks) > 100
    wait_until(lambda: app.session.goal is not None and app.session.goal.kind == "image", "the uploaded image to become the goal", timeout_s=WAIT_S)
    assert acks_kept(app) <= 1
    wait_until(lambda: acks_kept(app) == 0, "the last acknowledgement to be dropped", timeout_s=GuardLimits().ack_linger_s + WAIT_S)
    settled(app)


def test_an_upload_declared_too_large_or_overflowing_is_dropped(app, hostile):
    gui = app.server.gui
    upload = uuid(app.panels.upload)
    hostile.send("FileTransferStartUpload", source_component_uuid=upload, transfer_uuid="big", filename="x.png",
                 mime_type="image/png", part_count=40, size_bytes=20 * 1024 * 1024)
    wait_until(lambda: hostile.saw("the limit is 10 MB"), "the refusal of a 20 MB upload", timeout_s=WAIT_S)
    assert "big" not in gui._current_file_upload_states
    hostile.send("FileTransferStartUpload", source_component_uuid=upload, transfer_uuid="liar", filename="x.png",
                 mime_type="image/png", part_count=2, size_bytes=10)
    hostile.send("FileTransferPart", source_component_uuid=upload, transfer_uuid="liar", part_index=0,
                 content=b"\0" * 4 * 1024 * 1024)
    wait_until(lambda: hostile.saw("more bytes than it declared"), "the refusal of an overflowing upload", timeout_s=WAIT_S)
    assert "liar" not in gui._current_file_upload_states


def test_uploads_in_flight_are_capped_and_freed_when_their_tab_goes(app):
    cap = GuardLimits().max_uploads_in_flight
    upload = uuid(app.panels.upload)
    with HostileClient(app.server.get_port()) as first:
        first.connect_camera()
        wait_until(lambda: len(app.server.get_clients()) >= 1, "the client to count as connected", timeout_s=WAIT_S)
        for n in range(cap + 1):  # announced, never finished
            first.send("FileTransferStartUpload", source_component_uuid=upload, transfer_uuid=f"slow-{n}",
                       filename="x.png", mime_type="image/png", part_count=2, size_bytes=1000)
        wait_until(lambda: first.saw("another upload is still in progress"), "the refusal of an upload over the cap", timeout_s=WAIT_S)
        assert f"slow-{cap}" not in app.server.gui._current_file_upload_states
    with HostileClient(app.server.get_port()) as second:  # the first tab's uploads no longer count
        second.connect_camera()
        wait_until(lambda: not app.gui_guard._uploads, "the closed tab's uploads to be forgotten", timeout_s=WAIT_S)
        second.send("FileTransferStartUpload", source_component_uuid=upload, transfer_uuid="next",
                    filename="x.png", mime_type="image/png", part_count=2, size_bytes=1000)
        wait_until(lambda: "next" in app.server.gui._current_file_upload_states, "the next upload to be accepted", timeout_s=WAIT_S)
