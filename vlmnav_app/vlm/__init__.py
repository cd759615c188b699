"""VLM backends and offline policies behind one protocol (`protocol.VLMBackend`).

    from vlmnav_app.vlm import make_backend, default_backend_name
    backend = make_backend(default_backend_name())       # gemini with a key, else the oracle

Backends: gemini (google-genai), openai (any OpenAI-compatible server), oracle (privileged,
offline, not a VLM), random (offline). See docs/BACKENDS.md.
"""

from .protocol import CallContext, SentImage, Usage, VLMBackend, VLMResponse
from .registry import BACKEND_NAMES, default_backend_name, make_backend

__all__ = [
    "BACKEND_NAMES",
    "CallContext",
    "SentImage",
    "Usage",
    "VLMBackend",
    "VLMResponse",
    "default_backend_name",
    "make_backend",
]
