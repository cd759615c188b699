"""The console's Record tab: "Download recording" gives one zip of what was recorded, "Open in
replay" starts the read-only replay on it; both driven in real headless Chromium."""

from __future__ import annotations

import io
import zipfile

import pytest

from vlmnav_app.testing.browser import chromium_path, headless_browser, new_page, wait_connected
from vlmnav_app.console.record_share import zip_recording
from vlmnav_app.core.recorder import STEPS_FILE
from vlmnav_app.errors import UserError
from vlmnav_app.jsonl import read_jsonl_objects


from tests.console.test_browser import idle, open_tab

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]


def test_download_and_open_in_replay(make_app, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    app = make_app(record_dir=tmp_path / "rec")
    for _ in range(3):
        app.step()
        idle(app)
    steps = read_jsonl_objects(tmp_path / "rec" / STEPS_FILE).rows
    assert len(steps) == 3
    with headless_browser() as browser:
        page = new_page(browser)
        page.goto(f"http://127.0.0.1:{app.server.get_port()}")
        wait_connected(page)
        open_tab(page, "Record")
        with page.expect_download(timeout=30_000) as download:
            page.get_by_role("button", name="Download recording").click()
        data = (tmp_path / "got.zip")
        download.value.save_as(data)
        names = set(zipfile.ZipFile(data).namelist())
        expected = {f"recording/{name}" for line in steps for name in line["images"].values()}
        assert f"recording/{STEPS_FILE}" in names and expected <= names
        page.get_by_role("button", name="Open in replay").click()
        link = page.get_by_role("link", name="Open the replay")
        link.wait_for(timeout=30_000)
        with page.context.expect_page() as opened:
            link.click()
        replay = opened.value
        wait_connected(replay)
        replay.get_by_text("Replay · Step 1/3").first.wait_for(timeout=30_000)
        assert "console run" in replay.inner_text("body")
    assert app.record_share.launcher.app is not None


def test_nothing_recorded_is_one_line(tmp_path):
    (tmp_path / "images").mkdir()
    with pytest.raises(UserError, match="nothing recorded yet"):
        zip_recording(tmp_path)


def test_the_zip_holds_only_what_the_recorder_writes(console_run, tmp_path):
    import shutil

    copy = tmp_path / "rec"
    shutil.copytree(console_run, copy)
    (copy / "notes.txt").write_text("private")
    (copy / "images" / "x.jpg.part").write_bytes(b"half")
    (copy / "images" / "link.jpg").symlink_to("/etc/hostname")
    names = zipfile.ZipFile(io.BytesIO(zip_recording(copy))).namelist()
    assert not any(n.endswith(("notes.txt", ".part", "link.jpg")) for n in names)
    assert len([n for n in names if n.endswith(".jpg")]) == len(list((console_run / "images").glob("*.jpg")))
