"""Hostile goal-image uploads and record directories, through the real browser upload path
(input[type=file]) and at the controller level: each is refused with a clear notification and
nothing else changes (same goal, same episode, nothing written anywhere)."""

from __future__ import annotations

import io
import os
import secrets
import struct
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from vlmnav_app.testing.browser import (chromium_path, headless_browser, new_page, notifications,
                                        wait_connected, watch_notifications)
from vlmnav_app.web.limits import UploadLimits
from vlmnav_app.testing.console import console_app
from vlmnav_app.web.uploads import UploadError, decode_goal_image
from vlmnav_app.errors import UserError

browser_only = pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed")
FIFTY_MB = 50 * 1024 * 1024
# Through the browser the size case sends 11 MB (just over the 10 MB limit, same refusal): 50 MB
# takes about 30 s to upload on the loaded 2-core CI machine; 50 MB is tried at the controller.
BROWSER_OVERSIZE = 11 * 1024 * 1024


def encoded(fmt: str, size=(160, 120)) -> bytes:
    image = np.zeros((size[1], size[0], 3), np.uint8)
    image[:, :, 0] = np.arange(size[0], dtype=np.uint8)[None, :]
    image[20:80, 30:100] = (240, 240, 240)
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format=fmt)
    return buffer.getvalue()


def png_claiming(width: int, height: int) -> bytes:
    """A 60-byte PNG whose header claims width x height (a decompression bomb's header)."""

    def chunk(kind: bytes, payload: bytes) -> bytes:
        return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", zlib.crc32(kind + payload))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


def padded_png(size: int = FIFTY_MB) -> bytes:
    """A real PNG padded to `size` bytes: refused on its size before any decoding."""
    return encoded("PNG") + os.urandom(size - len(encoded("PNG")))


# name of the uploaded file, its bytes, a phrase the notification must hold
BAD_UPLOADS = {
    "not_an_image": ("notes.png", lambda: b"#!/bin/sh\necho this is not an image\n" * 20, "not a readable PNG or JPEG"),
    "truncated_png": ("cut.png", lambda: encoded("PNG", (400, 300))[:900], "not a readable PNG or JPEG"),
    "bomb_30000x30000": ("bomb.png", lambda: png_claiming(30_000, 30_000), "too many pixels"),
    "fifty_mb": ("big.png", padded_png, "the limit is 10 MB"),
    "gif": ("anim.gif", lambda: encoded("GIF"), "this is GIF"),
    "webp": ("photo.webp", lambda: encoded("WEBP"), "this is WEBP"),
    "bmp": ("old.bmp", lambda: encoded("BMP"), "this is BMP"),
}


def episode_state(app):
    session = app.session
    return (session.goal, session.counters.episode, session.counters.steps, session.pending.observation.pose)


# -- controller level ---------------------------------------------------------------------------


@pytest.mark.parametrize("case", sorted(BAD_UPLOADS))
def test_decoding_refuses_each_bad_upload_with_one_line(case):
    _name, content, phrase = BAD_UPLOADS[case]
    with pytest.raises(UploadError, match=phrase) as refused:
        decode_goal_image(content())
    assert "\n" not in str(refused.value)


def test_the_pixel_limit_holds_below_the_side_limit():
    """6000 x 6000 passes the 8192 px side limit but not 25 megapixels."""
    with pytest.raises(UploadError, match="25 megapixels"):
        decode_goal_image(png_claiming(6000, 6000), UploadLimits())


def test_the_controller_changes_nothing_on_a_bad_upload():
    with console_app() as app:
        before = episode_state(app)
        for case, (_name, content, phrase) in BAD_UPLOADS.items():
            try:  # the size is checked at once, the rest by the decoding job
                future = app.upload_goal(content())
            except UploadError as error:
                assert phrase in str(error), case
            else:
                assert future is not None and future.result(timeout=60) is False, case
            assert not app.worker.busy and episode_state(app) == before, case


# -- the browser's upload button ----------------------------------------------------------------


def wait_for_notification(page, count_before: int, phrase: str, timeout_s: float = 60) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        new = notifications(page)[count_before:]
        for text in new:
            if phrase in text:
                return text
        time.sleep(0.05)
    raise AssertionError(f"no notification with {phrase!r}; shown: {notifications(page)}")


def files_named(root: Path, name: str) -> list[Path]:
    return [p for p in root.rglob(name)] if root.exists() else []


@browser_only
def test_bad_uploads_through_the_browser_change_nothing(tmp_path):
    record = tmp_path / "rec"
    with console_app(record_dir=record) as app, headless_browser() as browser:
        page = new_page(browser)
        watch_notifications(page)
        page.goto(f"http://127.0.0.1:{app.server.get_port()}")
        wait_connected(page)
        page.get_by_role("tab", name="Goal").click()
        page.locator("input[type=file]").wait_for(state="attached", timeout=60_000)
        before = episode_state(app)
        for case, (name, content, phrase) in BAD_UPLOADS.items():
            path = tmp_path / "uploads" / case / name
            path.parent.mkdir(parents=True)
            path.write_bytes(padded_png(BROWSER_OVERSIZE) if case == "fifty_mb" else content())
            shown = len(notifications(page))
            page.set_input_files("input[type=file]", str(path))
            text = wait_for_notification(page, shown, phrase)
            assert "Not done" in text and "Traceback" not in text, text
            assert episode_state(app) == before, case

        # A good image under a hostile name: it becomes the goal; the name is never a path.
        hostile = "..%2F..%2Fevil_" + secrets.token_hex(3) + ".png"
        path = tmp_path / "uploads" / "good" / hostile
        path.parent.mkdir(parents=True)
        path.write_bytes(encoded("PNG"))
        page.set_input_files("input[type=file]", str(path))
        deadline = time.monotonic() + 60
        while app.session.goal.kind != "image" and time.monotonic() < deadline:
            time.sleep(0.05)
        assert app.session.goal.kind == "image"
        stem = hostile.rsplit("evil_", 1)[1]
        # Where a name used as a path would land: the record dir, the working dir and its parents.
        written = [p for p in record.rglob(f"*{stem}*")]
        for folder in (Path.cwd(), *Path.cwd().parents):
            written += list(folder.glob(f"*{stem}*"))
        assert written == []


# -- record directories chosen in the page ----------------------------------------------------


def escape_targets() -> list[str]:
    """Record directories outside the server's working directory, each unique to this run."""
    tag = secrets.token_hex(4)
    parent_hops = "../" * len(Path.cwd().resolve().parts)
    return [f"../../vlmnav-escape-{tag}", f"{parent_hops}tmp/vlmnav-escape-{tag}-b", f"/tmp/vlmnav-escape-{tag}-c",
            f"~/vlmnav-escape-{tag}-d"]


def test_record_directories_outside_the_working_directory_are_refused():
    with console_app() as app:
        for text in escape_targets():
            app.panels.record_dir.value = text
            with pytest.raises(UserError, match="must be inside"):
                app.set_recording(True)
            target = Path(text).expanduser()
            target = target if target.is_absolute() else Path.cwd() / target
            assert not target.resolve().exists(), text
            assert app.session.recorder is None and not app.session.recording


def test_a_symlink_inside_the_working_directory_does_not_lead_out(tmp_path, monkeypatch):
    outside = tmp_path / "outside"
    outside.mkdir()
    work = tmp_path / "work"
    work.mkdir()
    (work / "link").symlink_to(outside)
    monkeypatch.chdir(work)
    with console_app() as app:
        app.panels.record_dir.value = "link/rec"
        with pytest.raises(UserError, match="must be inside"):
            app.set_recording(True)
        assert list(outside.iterdir()) == []


@browser_only
def test_a_record_directory_typed_in_the_page_cannot_leave_the_working_directory():
    target = escape_targets()[0]
    with console_app() as app, headless_browser() as browser:
        page = new_page(browser)
        watch_notifications(page)
        page.goto(f"http://127.0.0.1:{app.server.get_port()}")
        wait_connected(page)
        page.get_by_role("tab", name="Record").click()
        box = page.locator("xpath=//label[normalize-space(text())='Record directory']"
                           "/ancestor::div[contains(@class, 'mantine-Flex-root')][1]//input")
        box.fill(target)
        deadline = time.monotonic() + 30
        while app.panels.record_dir.value != target and time.monotonic() < deadline:
            time.sleep(0.05)
        shown = len(notifications(page))
        page.get_by_text("Record (every step and decision)").click()
        assert "must be inside" in wait_for_notification(page, shown, "must be inside")
        assert not (Path.cwd() / target).resolve().exists()
        assert app.session.recorder is None and not app.session.recording
        checkbox = page.get_by_role("checkbox", name="Record (every step and decision)")
        deadline = time.monotonic() + 30
        while checkbox.is_checked() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not checkbox.is_checked()  # the box shows that nothing is recorded
