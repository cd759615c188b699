"""`vlmnav-app sessions-perf`: how many per-client participants one console serves.

Starts `vlmnav-app serve --sessions per-client` with the oracle in a subprocess, then connects
N participants as websocket clients speaking viser's protocol (not browsers: N headless
Chromiums drawing WebGL in software would measure Chromium, not the console). Each participant
presses its own Step every `period_s` (staggered); the time from sending the click until its
own annotated image arrives is click-to-image. Reported per N: p50/p90 click-to-image, steps
done, the server's resident memory before any session and with N, so memory per session.
The largest N whose p90 stays under the target is the capacity (docs/BENCHMARKS.md).
"""

from __future__ import annotations

import asyncio
import json
import random
import statistics
import string
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

STEP_LABEL = "Step"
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


def decode(payload: bytes) -> list[dict]:
    """The messages in one binary frame the console sent (viser's wire format)."""
    from .viser_internals import decode_frame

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
        if kind == "GuiUpdateMessage" and message.get("uuid") == self.image_uuid and self.clicked_at is not None:
            self.latencies_ms.append(1000 * (time.monotonic() - self.clicked_at))
            self.clicked_at = None
        if self.step_uuid and self.image_uuid:
            self.ready.set()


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


async def _measure(url, pid, n, period_s, duration_s, rss_idle) -> Round:
    participants = [Participant(url, i) for i in range(n)]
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
                 per_session_mb=(rss - rss_first) / (n - 1) if n > 1 else None, missed=sum(p.missed for p in participants))


async def _connect_and_wait(p: Participant):
    import websockets

    from .viser_internals import client_subprotocol

    socket = await websockets.connect(p.url, subprotocols=[client_subprotocol()],
                                      additional_headers={"Cookie": f"vlmnav_session_{p._port()}={p.cookie}"},
                                      max_size=None, open_timeout=120)
    reader = asyncio.create_task(p._read(socket))
    await socket.send(CAMERA_MESSAGE)  # viser counts a client as connected from its first camera
    await asyncio.wait_for(p.ready.wait(), timeout=600)
    await asyncio.sleep(0.5)  # the first publish
    return socket, reader


async def _click_loop(p: Participant, connection, period_s: float, until: float, offset_s: float) -> None:
    import msgspec

    socket, _ = connection
    await asyncio.sleep(offset_s)
    while time.monotonic() < until:
        if p.clicked_at is not None:
            p.missed += 1
        p.clicked_at = time.monotonic()
        button = p.new_episode_uuid if p.stopped and p.new_episode_uuid else p.step_uuid
        await socket.send(msgspec.msgpack.encode(
            {"type": "GuiUpdateMessage", "uuid": button, "updates": {"value": True}}))
        await asyncio.sleep(period_s)


def main(counts: list[int], period_s: float = 3.0, duration_s: float = 30.0, target_ms: float = 1000.0,
         json_path: Path | None = None, max_steps: int = 500) -> int:
    from .testing import ConsoleProcess

    global CAMERA_MESSAGE
    CAMERA_MESSAGE = _camera_message()

    results: list[Round] = []
    for n in counts:
        args = ["--port", "0", "--sessions", "per-client", "--max-sessions", str(n + 2), "--vlm", "oracle",
                "--mode", "auto", "--max-steps", str(max_steps)]
        with tempfile.TemporaryDirectory() as logs, ConsoleProcess(args, Path(logs)) as console:
            time.sleep(1.0)
            idle = rss_mb(console.process.pid)
            url = console.url.replace("http://", "ws://")
            result = asyncio.run(_measure(url, console.process.pid, n, period_s, duration_s, idle))
        results.append(result)
        print(_line(result), flush=True)
    # The capacity: the largest count for which it and every smaller count measured kept the target
    # (on a loaded machine one count can pass while a smaller one failed: that is noise, not capacity).
    capacity = None
    for r in sorted(results, key=lambda r: r.participants):
        if r.p90_ms is None or r.p90_ms >= target_ms or r.missed:
            break
        capacity = r.participants
    print(f"capacity (p90 click-to-image under {target_ms:.0f} ms, stepping every {period_s:g} s): "
          f"{capacity if capacity else 'below ' + str(min(counts))} participants")
    if json_path is not None:
        json_path.write_text(json.dumps([asdict(r) for r in results], indent=2))
    return 0


def _line(r: Round) -> str:
    fmt = lambda v: "n/a" if v is None else f"{v:.0f}"  # noqa: E731
    return (f"{r.participants:>3} participants: {r.steps} steps, click-to-image p50 {fmt(r.p50_ms)} ms, "
            f"p90 {fmt(r.p90_ms)} ms, max {fmt(r.max_ms)} ms, missed {r.missed}; server {r.rss_mb:.0f} MB "
            f"({r.rss_idle_mb:.0f} MB idle, first session {r.first_session_mb:.0f} MB, "
            f"each further {fmt(r.per_session_mb)} MB)")
