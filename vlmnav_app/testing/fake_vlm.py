"""A loopback fake VLM server for tests: Gemini's REST protocol and OpenAI's chat.completions.

Tests run the REAL SDKs against it, so what is checked is what would go over the wire.

    with FakeVLMServer() as server:
        server.script(Reply(status=429, headers={"Retry-After": "0"}), Reply(text="{'action': 2}"))
        backend = GeminiBackend(GeminiSettings(base_url=server.url), api_key="test-key")
        response = backend.generate([image], "Which action?")
        server.requests[0].images()   # the JPEG bytes the SDK sent

Replies are consumed in order, one per request; when the script is empty, `responder(request)`
answers (default: `Reply()`). Both protocols are served on one port:
    POST /{version}/models/{model}:generateContent     (Gemini)
    POST /v1/chat/completions (any prefix)              (OpenAI-compatible)
Every request is recorded (path, headers, JSON body, the client's address) before the reply is sent.

`prompt_following` is a responder that answers the method's questions in its format, for
runs that need a well-behaved VLM (episodes, benchmarks) rather than a scripted fault.
"""

from __future__ import annotations

import base64
import json
import re
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Callable

FAKE_MODEL_VERSION = "fake-vlm-001"


@dataclass(frozen=True)
class Reply:
    """One scripted reply.

    text:          the answer text (ignored when status != 200).
    status:        HTTP status; non-200 sends an error body in the protocol's shape.
    headers:       extra response headers (e.g. {"Retry-After": "1"}).
    delay_s:       sleep this long before replying (longer than the client timeout = a timeout).
    finish_reason: Gemini finishReason ("STOP", "SAFETY", "MAX_TOKENS", ...) or OpenAI
                   finish_reason ("stop", "content_filter", ...); None: the protocol's normal one.
    block_reason:  Gemini promptFeedback.blockReason: no candidates are sent.
    refusal:       OpenAI message.refusal (content is then null).
    no_candidates: send an answer with no candidates / choices at all.
    body:          send this JSON body as it is (overrides everything above but status/headers).
    raw:           send these bytes as the body, unchanged (a truncated or non-JSON body).
    content_length: claim this Content-Length for `raw`; more than its length makes the server
                   close the connection mid-body, as a dropped connection does.
    """

    text: str = "{'action': 1}"
    status: int = 200
    headers: dict[str, str] = field(default_factory=dict)
    delay_s: float = 0.0
    finish_reason: str | None = None
    block_reason: str | None = None
    refusal: str | None = None
    no_candidates: bool = False
    input_tokens: int = 1200
    output_tokens: int = 80
    model_version: str = FAKE_MODEL_VERSION
    body: dict | None = None
    raw: bytes | None = None
    content_length: int | None = None


@dataclass(frozen=True)
class RecordedRequest:
    method: str
    path: str
    headers: dict[str, str]
    body: dict
    peer: tuple[str, int] = ("", 0)  # the client's (host, port): one per TCP connection
    raw: bytes = b""  # the body's bytes as they arrived

    @property
    def protocol(self) -> str:
        return "gemini" if ":generateContent" in self.path else "openai"

    @property
    def model(self) -> str:
        if self.protocol == "gemini":
            return self.path.split("/models/", 1)[1].split(":", 1)[0]
        return str(self.body.get("model", ""))

    def texts(self) -> list[str]:
        """Every text part of the user turn, in order."""
        if self.protocol == "gemini":
            return [p["text"] for c in self.body.get("contents", []) for p in c.get("parts", []) if "text" in p]
        return [
            item["text"]
            for message in self.body.get("messages", [])
            if message.get("role") == "user"
            for item in _content_items(message)
            if item.get("type") == "text"
        ]

    def system(self) -> str:
        if self.protocol == "gemini":
            parts = (self.body.get("systemInstruction") or {}).get("parts", [])
            return "".join(p.get("text", "") for p in parts)
        return "".join(
            m["content"] if isinstance(m["content"], str) else "".join(i.get("text", "") for i in m["content"])
            for m in self.body.get("messages", [])
            if m.get("role") == "system"
        )

    def images(self) -> list[tuple[str, bytes]]:
        """(mime type, decoded bytes) of every image sent."""
        found = []
        if self.protocol == "gemini":
            for content in self.body.get("contents", []):
                for part in content.get("parts", []):
                    blob = part.get("inlineData") or part.get("inline_data")
                    if blob:
                        mime = blob.get("mimeType") or blob.get("mime_type", "")
                        found.append((mime, _b64decode(blob["data"])))
            return found
        for message in self.body.get("messages", []):
            for item in _content_items(message):
                if item.get("type") == "image_url":
                    url = item["image_url"]["url"]
                    header, _, payload = url.partition(",")
                    found.append((header.removeprefix("data:").split(";")[0], _b64decode(payload)))
        return found


def is_stop_question(request: "RecordedRequest") -> bool:
    """Whether the request is the method's stop question (it asks for {'done': ...})."""
    return "'done'" in "\n".join(request.texts())


def valid_actions(request: "RecordedRequest") -> list[str]:
    """The action numbers the method's action prompt offers ("Valid actions: 0, 1, 2"); [] when
    the request has no such line."""
    found = re.search(r"Valid actions: ([\d, ]+)", "\n".join(request.texts()))
    return [n.strip() for n in found.group(1).split(",") if n.strip()] if found else []


def prompt_following(request: "RecordedRequest", chatter: bool = False) -> Reply:
    """A VLM that follows the method's prompts: never done, the first valid action, the first k
    PIVOT labels. `chatter` puts a sentence before each answer, as real models do."""
    if is_stop_question(request):
        answer = "{'done': 0}"
        return Reply(text=f"I see a room. {answer}" if chatter else answer)
    labels = re.search(r"exactly (\d+) different labels from: ([\d, ]+)", "\n".join(request.texts()))
    if labels:
        k, offered = int(labels.group(1)), labels.group(2).replace(" ", "").split(",")
        return Reply(text="{'points': [%s]}" % ", ".join(offered[:k]))
    answer = "{'action': %s}" % ((valid_actions(request) or ["0"])[0])
    return Reply(text=f"Going on. {answer}" if chatter else answer)


def _content_items(message: dict) -> list[dict]:
    content = message.get("content")
    return content if isinstance(content, list) else [{"type": "text", "text": content or ""}]


def _b64decode(data: str) -> bytes:
    """Gemini's SDK sends URL-safe base64; data URIs use the standard alphabet."""
    data = data + "=" * (-len(data) % 4)
    return base64.urlsafe_b64decode(data.replace("+", "-").replace("/", "_"))


class _Listener(ThreadingHTTPServer):
    # socketserver's default backlog is 5: a burst of new connections (the 128 calls of 64
    # episodes in flight) overflowed it and the kernel reset them. Real servers queue hundreds.
    request_queue_size = 1024


class FakeVLMServer:
    """A threading HTTP server on 127.0.0.1 (port chosen by the OS). Use as a context manager."""

    def __init__(self, responder: Callable[[RecordedRequest], Reply] | None = None):
        self.responder = responder or (lambda request: Reply())
        self.requests: list[RecordedRequest] = []
        self._script: deque[Reply] = deque()
        self._lock = threading.Lock()
        self._httpd = _Listener(("127.0.0.1", 0), _make_handler(self))
        self._httpd.daemon_threads = True
        # A short poll interval keeps close() fast (shutdown waits for the next poll).
        self._thread = threading.Thread(target=self._httpd.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True)

    @property
    def port(self) -> int:
        return self._httpd.server_address[1]

    @property
    def url(self) -> str:
        """Base URL for google-genai's http_options.base_url."""
        return f"http://127.0.0.1:{self.port}"

    @property
    def openai_url(self) -> str:
        """Base URL for the openai SDK (it appends /chat/completions)."""
        return f"{self.url}/v1"

    def script(self, *replies: Reply) -> None:
        with self._lock:
            self._script.extend(replies)

    def start(self) -> "FakeVLMServer":
        self._thread.start()
        return self

    def close(self) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()

    def __enter__(self) -> "FakeVLMServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def _next_reply(self, request: RecordedRequest) -> Reply:
        with self._lock:
            self.requests.append(request)
            if self._script:
                return self._script.popleft()
        return self.responder(request)


def _make_handler(server: FakeVLMServer) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"
        # The headers and the body go out in two writes; with Nagle's algorithm on, the body
        # waited for the client's delayed ACK (40 ms a call on Linux). Real servers set NODELAY.
        disable_nagle_algorithm = True

        def log_message(self, *args) -> None:  # keep test output clean
            pass

        def do_POST(self) -> None:
            length = int(self.headers.get("Content-Length", 0))
            raw = self.rfile.read(length) if length else b"{}"
            try:
                body = json.loads(raw or b"{}")
            except json.JSONDecodeError:
                body = {"_unparsed": raw.decode("utf-8", "replace")}
            peer = (str(self.client_address[0]), int(self.client_address[1]))  # IPv6 adds two more
            request = RecordedRequest("POST", self.path, {k.lower(): v for k, v in self.headers.items()}, body,
                                      peer, raw)
            reply = server._next_reply(request)
            if reply.delay_s:
                time.sleep(reply.delay_s)
            if reply.raw is not None:
                self._send_bytes(reply, reply.raw)
                return
            if reply.body is not None:
                payload = reply.body
            elif request.protocol == "gemini":
                payload = _gemini_body(reply)
            elif self.path.rstrip("/").endswith("/chat/completions"):
                payload = _openai_body(reply, request.model)
            else:
                reply, payload = Reply(status=404), {"error": {"message": f"no route {self.path}"}}
            self._send(reply, payload)

        def _send(self, reply: Reply, payload: dict) -> None:
            self._send_bytes(reply, json.dumps(payload).encode())

        def _send_bytes(self, reply: Reply, data: bytes) -> None:
            length = len(data) if reply.content_length is None else reply.content_length
            if length != len(data):
                self.close_connection = True  # the client then sees the body end early
            try:
                self.send_response(reply.status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(length))
                for name, value in reply.headers.items():
                    self.send_header(name, value)
                self.end_headers()
                self.wfile.write(data)
            except (BrokenPipeError, ConnectionResetError):  # the client timed out and left
                pass

    return Handler


def _error_body(reply: Reply) -> dict:
    return {"error": {"code": reply.status, "message": f"scripted status {reply.status}", "status": "FAKE_ERROR"}}


def _gemini_body(reply: Reply) -> dict:
    if reply.status != 200:
        return _error_body(reply)
    usage = {
        "promptTokenCount": reply.input_tokens,
        "candidatesTokenCount": reply.output_tokens,
        "totalTokenCount": reply.input_tokens + reply.output_tokens,
    }
    body: dict = {"usageMetadata": usage, "modelVersion": reply.model_version, "responseId": "fake"}
    if reply.block_reason:
        body["promptFeedback"] = {"blockReason": reply.block_reason}
        return body
    if reply.no_candidates:
        return body
    parts = [{"text": reply.text}] if reply.text else []
    body["candidates"] = [
        {"content": {"role": "model", "parts": parts}, "finishReason": reply.finish_reason or "STOP", "index": 0}
    ]
    return body


def _openai_body(reply: Reply, model: str) -> dict:
    if reply.status != 200:
        return _error_body(reply)
    body: dict = {
        "id": "chatcmpl-fake",
        "object": "chat.completion",
        "created": int(time.time()),
        "model": reply.model_version or model,
        "usage": {
            "prompt_tokens": reply.input_tokens,
            "completion_tokens": reply.output_tokens,
            "total_tokens": reply.input_tokens + reply.output_tokens,
        },
        "choices": [],
    }
    if reply.no_candidates:
        return body
    message = {"role": "assistant", "content": None if reply.refusal else reply.text, "refusal": reply.refusal}
    body["choices"] = [{"index": 0, "message": message, "finish_reason": reply.finish_reason or "stop"}]
    return body
