"""Keep API keys out of anything a person or a file will see: errors, reprs, logs, records."""

from __future__ import annotations

import re
from typing import Iterable

MASK = "***"

# Shapes of common keys, for text that may carry a key we were not told about (a proxy that
# echoes its request, an SDK message quoting a URL with ?key=...).
_KEY_PATTERNS = (
    re.compile(r"AIza[0-9A-Za-z_\-]{20,}"),  # Google API keys
    re.compile(r"\bsk-[0-9A-Za-z_\-]{16,}"),  # OpenAI-style secret keys
    re.compile(r"(?i)([?&](?:key|api_key|apikey)=)[^&\s'\"]+"),
    re.compile(r"(?i)((?:x-goog-api-key|authorization|api[-_]key)['\"]?\s*[:=]\s*['\"]?(?:bearer\s+)?)[^\s'\",}]+"),
)


def redact(text: str, secrets: Iterable[str | None] = ()) -> str:
    """`text` with every given secret and every key-shaped token replaced by ***."""
    for secret in secrets:
        if secret and len(secret) >= 4:
            # The secret as it is, and as reprs and byte strings quote it (b'ab\\ncd').
            for form in {secret, secret.encode("unicode_escape").decode("ascii"), repr(secret)[1:-1]}:
                text = text.replace(form, MASK)
    for pattern in _KEY_PATTERNS:
        text = pattern.sub(lambda m: (m.group(1) if m.groups() else "") + MASK, text)
    return text
