"""`vlmnav-app sessions-perf`: how many per-client participants one console serves.

Starts `vlmnav-app serve --sessions per-client` with the oracle in a subprocess, then connects
N participants as websocket clients speaking viser's protocol (not browsers: N headless
Chromiums drawing WebGL in software would measure Chromium, not the console). Each participant
presses its own Step every `period_s` (staggered); the time from sending the click until its
own annotated image arrives is click-to-image. Reported per N: p50/p90 click-to-image, steps
done, the server's resident memory before any session and with N, so memory per session.
The largest N whose p90 stays under the target is the capacity (docs/BENCHMARKS.md).

With `--study FILE.toml` the server is `serve --study FILE` (a StudyHost, a temporary record
directory) and each participant is a study page's client (issue 27): it gets its own cookie from
a page request, types a distinct participant code, presses Start, then every `period_s` presses
one of the offered choice buttons (Next episode when that is offered); click-to-image is from the
press to the study page's image widget's new content (the next decision's image).
"""

from __future__ import annotations

import asyncio
import http.client
import json
import random
import statistics
import string
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from vlmnav_app.testing.console import ConsoleProcess
from vlmnav_app.web.viser_internals import client_subprotocol
from vlmnav_app.web.viser_internals import decode_frame

STEP_LABEL = "Step"
# The study page's widgets (studies/page.py; the labels are not imported: that would load the
# studies package in the measuring process).
STUDY_IMAGE_LABEL = "What the model is shown (choose on this image)"
STUDY_CODE_LABEL = "Participant code"
STUDY_START_LABEL = "Start the study"
STUDY_CHOICES_LABEL = "Your choice (or keys 0-9)"
STUDY_NEXT_LABEL = "Next episode"
NEW_EPISODE_LABEL = "New episode"
IMAGE_LABEL = "What the VLM sees (annotated)"


@dataclass
class Round:
    participants: int
    steps: int
    p50_ms: float | None
    p90_ms: float | None
    max_ms: float | None
    rss_idle_mb: float
    rss_mb: float
    first_session_mb: float
    per_session_mb: float | None  # each session after the first
    missed: int  # clicks whose image never came (or came after the next click)
    mode: str = "console"  # or "study": study pages (--study FILE)
    idle: int = 0  # study: click times at which nothing was offered (no choice, no Next)
    next_presses: int = 0  # study: Next episode presses among the timed clicks
    steps_per_participant: list[int] | None = None  # study: each participant's timed clicks
    errors: list[str] | None = None  # study: error/refusal notifications a page got, server tracebacks


def decode(payload: bytes) -> list[dict]:
    """The messages in one binary frame the console sent (viser's wire format)."""
    return decode_frame(payload)


class Participant:
    def __init__(self, url: str, index: int):
        self.url, self.index = url, index
        self.cookie = "".join(random.choices(string.ascii_letters + string.digits, k=24))
        self.step_uuid: str | None = None
        self.new_episode_uuid: str | None = None
        self.stopped = False  # its episode ended: the next click is New episode
        self.image_uuid: str | None = None
        self.clicked_at: float | None = None
        self.latencies_ms: list[float] = []
        self.missed = 0
        self.ready = asyncio.Event()  # its Step button and annotated image are known

    def _port(self) -> int:
        return int(self.url.rsplit(":", 1)[1].split("/")[0])

    async def cookie_header(self) -> str:
        return f"vlmnav_session_{self._port()}={self.cookie}"

    async def begin(self, socket) -> None:
        """After its page is drawn: the console's participant steps at once."""

    def press(self) -> dict | None:
        """The next click's GuiUpdateMessage (None: nothing to press now)."""
        button = self.new_episode_uuid if self.stopped and self.new_episode_uuid else self.step_uuid
        return {"type": "GuiUpdateMessage", "uuid": button, "updates": {"value": True}}

    def _timed(self, message: dict) -> None:
        if message.get("type") == "GuiUpdateMessage" and message.get("uuid") == self.image_uuid \
                and self.clicked_at is not None:
            self.latencies_ms.append(1000 * (time.monotonic() - self.clicked_at))
            self.clicked_at = None

    async def _read(self, socket) -> None:
        async for payload in socket:
            if not isinstance(payload, bytes):
                continue
            for message in decode(payload):
                self._see(message)

    def _see(self, message: dict) -> None:
        kind, props = message.get("type", ""), message.get("props") or {}
        if kind == "GuiButtonMessage" and props.get("label") == STEP_LABEL:
            self.step_uuid = message["uuid"]
        elif kind == "GuiButtonMessage" and props.get("label") == NEW_EPISODE_LABEL:
            self.new_episode_uuid = message["uuid"]
        elif kind == "GuiImageMessage" and props.get("label") == IMAGE_LABEL:
            self.image_uuid = message["uuid"]
        elif kind == "GuiUpdateMessage" and "### " in str((message.get("updates") or {}).get("_markdown", "")):
            # The status headline: an ended episode is followed by New episode, not Step.
            self.stopped = "### Stopped" in message["updates"]["_markdown"]
        self._timed(message)
        if self.step_uuid and self.image_uuid:
            self.ready.set()


def issued_cookie(port: int) -> str:
    """GET / as a browser does first: the session cookie the server sets (name=value)."""
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=120)
    try:
        connection.request("GET", "/")
        response = connection.getresponse()
        response.read()
        cookie = response.getheader("Set-Cookie")
    finally:
        connection.close()
    if response.status != 200 or not cookie:
        raise RuntimeError(f"the study page gave no session cookie (HTTP {response.status})")
    return cookie.split(";", 1)[0]


class StudyParticipant(Participant):
    """A study page's client (studies/page.py): a server-issued cookie, a participant code,
    Start, then one of the offered choice buttons per click (Next episode when offered)."""

    def __init__(self, url: str, index: int):
        super().__init__(url, index)
        self.code = f"perf-{index + 1:03d}"
        self.uuids: dict[str, str] = {}
        self.visible: dict[str, bool] = {}
        self.options: tuple[str, ...] = ()
        self.idle = 0
        self.next_presses = 0
        self.next_label = STUDY_NEXT_LABEL  # "Finish" on the last item: no next image, so never pressed
        self.deciding = asyncio.Event()  # the first decision's buttons are offered
        self.errors: list[str] = []  # notifications other than information: "Busy", "Not done", ...

    async def cookie_header(self) -> str:
        return await asyncio.to_thread(issued_cookie, self._port())

    def _see(self, message: dict) -> None:
        kind, props, uuid = message.get("type", ""), message.get("props") or {}, message.get("uuid")
        label = props.get("label")
        if kind == "NotificationShowMessage":
            self.errors.append(f"{self.code}: {props.get('title')}: {props.get('body')}")
        if kind.startswith("Gui") and kind.endswith("Message") and isinstance(uuid, str) and label in (
                STUDY_IMAGE_LABEL, STUDY_CODE_LABEL, STUDY_START_LABEL, STUDY_CHOICES_LABEL, STUDY_NEXT_LABEL):
            self.uuids[label] = uuid
            self.visible[uuid] = props.get("visible", True) is not False
            if label == STUDY_CHOICES_LABEL:
                self.options = tuple(props.get("options") or ())
            if label == STUDY_IMAGE_LABEL:
                self.image_uuid = uuid
        elif kind == "GuiUpdateMessage" and uuid in self.visible:
            updates = message.get("updates") or {}
            if "visible" in updates:
                self.visible[uuid] = bool(updates["visible"])
            if uuid == self.uuids.get(STUDY_CHOICES_LABEL) and "options" in updates:
                self.options = tuple(updates["options"] or ())
            if uuid == self.uuids.get(STUDY_NEXT_LABEL) and "label" in updates:
                self.next_label = str(updates["label"])
        self._timed(message)
        if all(name in self.uuids for name in (STUDY_IMAGE_LABEL, STUDY_CODE_LABEL, STUDY_START_LABEL)):
            self.ready.set()
        if self._choices():
            self.deciding.set()

    def _choices(self) -> list[str]:
        uuid = self.uuids.get(STUDY_CHOICES_LABEL)
        if uuid is None or not self.visible.get(uuid):
            return []
        return [o for o in self.options if o.split(" ", 1)[0].isdigit()]

    async def begin(self, socket) -> None:
        import msgspec

        send = lambda uuid, value: socket.send(msgspec.msgpack.encode(  # noqa: E731
            {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}}))
        await send(self.uuids[STUDY_CODE_LABEL], self.code)
        await asyncio.sleep(0.3)  # the code reaches the server before Start
        await send(self.uuids[STUDY_START_LABEL], True)
        await asyncio.wait_for(self.deciding.wait(), timeout=600)

    def press(self) -> dict | None:
        choices = self._choices()
        if choices:
            return {"type": "GuiUpdateMessage", "uuid": self.uuids[STUDY_CHOICES_LABEL],
                    "updates": {"value": random.choice(choices)}}
        next_uuid = self.uuids.get(STUDY_NEXT_LABEL)
        if next_uuid is not None and self.visible.get(next_uuid) and self.next_label == STUDY_NEXT_LABEL:
            self.next_presses += 1
            return {"type": "GuiUpdateMessage", "uuid": next_uuid, "updates": {"value": True}}
        self.idle += 1
        return None


def _camera_message() -> bytes:
    import msgspec

    return msgspec.msgpack.encode({
        "type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [3.0, 3.0, 3.0], "fov": 1.0,
        "near": 0.01, "far": 1000.0, "image_height": 900, "image_width": 1200, "look_at": [0.0, 0.0, 0.0],
        "up_direction": [0.0, 0.0, 1.0]})


CAMERA_MESSAGE = b""


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


async def _measure(url, pid, n, period_s, duration_s, rss_idle, study: bool = False) -> Round:
    participants = [(StudyParticipant if study else Participant)(url, i) for i in range(n)]
    await asyncio.sleep(0)
    sockets = [await _connect_and_wait(participants[0])]
    rss_first = rss_mb(pid)  # the first session also pays for imports and the scene's shared caches
    connect = [asyncio.create_task(_connect_and_wait(p)) for p in participants[1:]]
    await asyncio.gather(*connect)
    sockets += [task.result() for task in connect]
    rss = rss_mb(pid)
    until = time.monotonic() + duration_s
    clicks = [asyncio.create_task(_click_loop(p, s, period_s, until, period_s * p.index / max(1, n)))
              for p, s in zip(participants, sockets)]
    await asyncio.gather(*clicks)
    await asyncio.sleep(min(period_s, 2.0))  # the last images
    for p, (socket, reader) in zip(participants, sockets):
        if p.clicked_at is not None:
            p.missed += 1
        reader.cancel()
        await socket.close()
    latencies = sorted(x for p in participants for x in p.latencies_ms)
    quantile = lambda q: latencies[min(len(latencies) - 1, int(q * len(latencies)))] if latencies else None  # noqa: E731
    return Round(participants=n, steps=len(latencies), p50_ms=statistics.median(latencies) if latencies else None,
                 p90_ms=quantile(0.9), max_ms=latencies[-1] if latencies else None, rss_idle_mb=rss_idle, rss_mb=rss,
                 first_session_mb=rss_first - rss_idle,
                 per_session_mb=(rss - rss_first) / (n - 1) if n > 1 else None, missed=sum(p.missed for p in participants),
                 mode="study" if study else "console", idle=sum(getattr(p, "idle", 0) for p in participants),
                 next_presses=sum(getattr(p, "next_presses", 0) for p in participants),
                 steps_per_participant=[len(p.latencies_ms) for p in participants] if study else None,
                 errors=[e for p in participants for e in getattr(p, "errors", ())] if study else None)


async def _connect_and_wait(p: Participant):
    import websockets
    from websockets.typing import Subprotocol

    socket = await websockets.connect(p.url, subprotocols=[Subprotocol(client_subprotocol())],
                                      additional_headers={"Cookie": await p.cookie_header()},
                                      max_size=None, open_timeout=120)
    reader = asyncio.create_task(p._read(socket))
    await socket.send(CAMERA_MESSAGE)  # viser counts a client as connected from its first camera
    await asyncio.wait_for(p.ready.wait(), timeout=600)
    await p.begin(socket)
    await asyncio.sleep(0.5)  # the first publish
    return socket, reader


async def _click_loop(p: Participant, connection, period_s: float, until: float, offset_s: float) -> None:
    import msgspec

    socket, _ = connection
    await asyncio.sleep(offset_s)
    while time.monotonic() < until:
        message = p.press()
        if message is not None:
            if p.clicked_at is not None:
                p.missed += 1
            p.clicked_at = time.monotonic()
            await socket.send(msgspec.msgpack.encode(message))
        await asyncio.sleep(period_s)


def main(counts: list[int], period_s: float = 3.0, duration_s: float = 30.0, target_ms: float | None = None,
         json_path: Path | None = None, max_steps: int = 500, study: Path | None = None) -> int:
    """`target_ms` defaults to the console's 1 s, and to issue 27's 400 ms for study pages."""
    if target_ms is None:
        target_ms = 1000.0 if study is None else 400.0

    global CAMERA_MESSAGE
    CAMERA_MESSAGE = _camera_message()

    results: list[Round] = []
    for n in counts:
        with tempfile.TemporaryDirectory() as logs:
            if study is None:
                args = ["--port", "0", "--sessions", "per-client", "--max-sessions", str(n + 2), "--vlm", "oracle",
                        "--mode", "auto", "--max-steps", str(max_steps)]
            else:  # the protocol's own method and backend (the oracle for the shipped studies/capacity.toml)
                args = ["--port", "0", "--study", str(study), "--record", str(Path(logs) / "records"),
                        "--max-sessions", str(n + 2)]
            with ConsoleProcess(args, Path(logs) / "server") as console:
                process = console.process
                assert process is not None  # started on entering
                time.sleep(1.0)
                idle = rss_mb(process.pid)
                url = console.url.replace("http://", "ws://")
                result = asyncio.run(_measure(url, process.pid, n, period_s, duration_s, idle,
                                              study=study is not None))
                if study is not None:
                    assert result.errors is not None  # a study round lists its errors
                    result.errors += [f"server: {line}" for line in console.output()[1].splitlines()
                                      if "Traceback" in line or "ERROR" in line]
        results.append(result)
        print(_line(result), flush=True)
        for error in (result.errors or [])[:5]:
            print(f"      {error}", flush=True)
    # The capacity: the largest count for which it and every smaller count measured kept the target
    # (on a loaded machine one count can pass while a smaller one failed: that is noise, not capacity).
    capacity = None
    for r in sorted(results, key=lambda r: r.participants):
        if r.p90_ms is None or r.p90_ms >= target_ms or r.missed or r.errors:
            break
        capacity = r.participants
    what = "choosing" if study is not None else "stepping"
    print(f"capacity (p90 click-to-image under {target_ms:.0f} ms, {what} every {period_s:g} s): "
          f"{capacity if capacity else 'below ' + str(min(counts))} participants")
    if json_path is not None:
        json_path.write_text(json.dumps([asdict(r) for r in results], indent=2))
    return 0


def _line(r: Round) -> str:
    fmt = lambda v: "n/a" if v is None else f"{v:.0f}"  # noqa: E731
    study = f" ({r.next_presses} of them Next episode, {r.idle} with nothing offered, {len(r.errors or ())} errors)" \
        if r.mode == "study" else ""
    return (f"{r.participants:>3} participants: {r.steps} steps{study}, click-to-image p50 {fmt(r.p50_ms)} ms, "
            f"p90 {fmt(r.p90_ms)} ms, max {fmt(r.max_ms)} ms, missed {r.missed}; server {r.rss_mb:.0f} MB "
            f"({r.rss_idle_mb:.0f} MB idle, first session {r.first_session_mb:.0f} MB, "
            f"each further {fmt(r.per_session_mb)} MB)")
