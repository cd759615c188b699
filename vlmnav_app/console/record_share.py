"""The Record tab's "Download recording" (the record directory as one zip) and "Open in replay"
(a read-only replay server beside the console, on the recording as it stands).

Only what the recorder writes goes into the zip (its three JSONL files and its JPEGs, no
symbolic links, no half-written `.part` files), so a directory the user pointed the recorder at
cannot leak anything else. The replay server runs in this process on a free loopback port; a
console that listens on another address (with a token) refuses it, since the replay page has no
token: such a user runs `vlmnav-app replay DIR` on the machine instead.
"""

from __future__ import annotations

import io
import threading
import zipfile
from dataclasses import dataclass
from pathlib import Path

from vlmnav_app.errors import UserError
from vlmnav_app.replay.app import ReplayApp
from vlmnav_app.replay.reader import open_run
from vlmnav_app.replay.settings import ReplaySettings
from vlmnav_app.web.access import is_loopback
from vlmnav_app.web.safe_text import markdown

from vlmnav_app.core.run_format import RUN_FILE

from vlmnav_app.core.recorder import DECISIONS_FILE, EPISODES_FILE, IMAGES_DIR, STEPS_FILE


@dataclass(frozen=True)
class ShareLimits:
    max_zip_bytes: int = 512 * 1024**2  # a download is held in memory and sent over the websocket
    replay_host: str = "127.0.0.1"


def recording_files(directory: Path) -> list[Path]:
    """The files the recorder wrote, as regular files inside `directory`."""
    directory = directory.resolve()
    files = [directory / name for name in (RUN_FILE, STEPS_FILE, DECISIONS_FILE, EPISODES_FILE)]
    images = directory / IMAGES_DIR
    if images.is_dir() and not images.is_symlink():
        files += sorted(images.glob("*.jpg"))
    return [f for f in files if f.is_file() and not f.is_symlink() and directory in f.resolve().parents]


def zip_recording(directory: Path, limits: ShareLimits = ShareLimits()) -> bytes:
    """The recording as one zip (JPEGs stored, the JSONL compressed); a one-line UserError when
    there is nothing yet or it is too large to send from the page."""
    files = recording_files(directory)
    if not any(f.name in (STEPS_FILE, DECISIONS_FILE) for f in files):
        raise UserError("nothing recorded yet: tick Record (Record tab) and take a step")
    total = sum(f.stat().st_size for f in files)
    if total > limits.max_zip_bytes:
        raise UserError(f"the recording is {total / 1024**2:.0f} MB, more than a page download may be "
                        f"({limits.max_zip_bytes / 1024**2:.0f} MB): copy {directory} instead")
    buffer = io.BytesIO()
    base = directory.resolve()
    with zipfile.ZipFile(buffer, "w") as archive:
        for file in files:
            method = zipfile.ZIP_STORED if file.suffix == ".jpg" else zipfile.ZIP_DEFLATED
            archive.write(file, f"recording/{file.relative_to(base).as_posix()}", compress_type=method)
    return buffer.getvalue()


class ReplayLauncher:
    """One replay server per console, restarted on each "Open in replay" so that it shows the
    recording as it is now."""

    def __init__(self, console_host: str, limits: ShareLimits = ShareLimits()):
        self.console_host, self.limits = console_host, limits
        self._lock = threading.Lock()
        self.app: ReplayApp | None = None

    def open(self, directory: Path) -> int:
        """Start (or restart) the replay on `directory`; returns its port."""
        if not is_loopback(self.console_host):
            raise UserError("Open in replay serves on this machine only: run `vlmnav-app replay DIR` there "
                            "(or download the recording)")
        run = open_run(directory)
        if not run.episodes:
            raise UserError("nothing to replay yet: record at least one step")
        with self._lock:
            self.close()
            self.app = app = ReplayApp(run, ReplaySettings(host=self.limits.replay_host, port=0))
            return app.server.get_port()

    def close(self) -> None:
        if self.app is not None:
            self.app.close()
            self.app = None


class RecordShare:
    """Wires the Record tab's two buttons of a ConsoleApp (kept here: app.py stays small)."""

    def __init__(self, app):
        self.app = app
        self.launcher = ReplayLauncher(app.settings.host)
        panels = app.panels
        panels.download_recording.on_click(lambda e: app._from_ui(e, lambda: self.download(e.client)))
        panels.open_replay.on_click(lambda e: app._from_ui(e, lambda: self.open_replay(e.client)))

    def _directory(self) -> Path:
        recorder = self.app.session.recorder
        if recorder is None:
            raise UserError("nothing recorded yet: tick Record (Record tab) and take a step")
        return recorder.directory

    def download(self, client) -> None:
        data = zip_recording(self._directory())
        if client is not None:
            client.send_file_download("recording.zip", data, save_immediately=True)

    def open_replay(self, client) -> None:
        port = self.launcher.open(self._directory())
        self.app.panels.replay_link.content = markdown(
            '<a href="http://127.0.0.1:{port}/" target="_blank" rel="noopener">Open the replay '
            '(http://127.0.0.1:{port}, a new tab)</a>: the recording as it was when you pressed the button', port=port)
        self.app.panels.replay_link.visible = True

    def close(self) -> None:
        self.launcher.close()
