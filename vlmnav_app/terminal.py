"""Outside text printed to a terminal, with its control characters escaped.

A recorded session id, an episode id, a scene or participant name, a study title: anything
read from a file someone else wrote can hold terminal escapes. Printed raw, ``ESC ] 0;TITLE
BEL`` retitles the window, ``ESC [2J`` clears the screen, ``CR`` or a cursor move overwrites
a line that said something else, and some terminals answer certain sequences by typing into
the shell. So every control character of outside text is shown as a visible escape instead:

- `for_terminal(value)`: one piece of outside text, for a line of output. Every C0 control
  (newline and tab included: one value stays on its line and in its column), DEL, every C1
  control and the Unicode bidi overrides (which reorder what a line appears to say) become
  ``\\x1b``, ``\\n``, ``\\u202e`` ...; so does a lone surrogate (``\\udcff``: a file name that
  is not UTF-8 has them, and printing one raised UnicodeEncodeError); everything else,
  non-ASCII letters included, is kept.
- `TerminalStream` / `guarded_streams()`: the CLI (cli.main) writes all of its output through
  this, so a print that forgot `for_terminal` still cannot send an escape: there every control
  character but newline and tab (the line structure) is escaped, and a carriage return too
  unless it opens the write (tqdm redraws its bar with one write of "\r" + the bar; a print
  writes its whole line at once, so a CR inside it is outside text). The product itself never
  writes terminal escapes.
"""

from __future__ import annotations

import contextlib
import re
import sys
from typing import Iterator, TextIO

_BIDI = "\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069"
_SURROGATES = "\ud800-\udfff"  # lone ones: a terminal's UTF-8 stream cannot carry them (utf8_text.py)
_ALL_CONTROLS = re.compile(f"[\x00-\x1f\x7f-\x9f{_BIDI}{_SURROGATES}]")
_STREAM_CONTROLS = re.compile(f"[\x00-\x08\x0b-\x1f\x7f-\x9f{_BIDI}{_SURROGATES}]")
_NAMED = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}


def _escape(match: re.Match) -> str:
    char = match.group()
    if char in _NAMED:
        return _NAMED[char]
    code = ord(char)
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"


def for_terminal(value: object) -> str:
    """`str(value)` with every control character shown as an escape (one line, as it reads)."""
    return _ALL_CONTROLS.sub(_escape, str(value))


def stream_safe(text: str) -> str:
    """Text for a stream: controls escaped except newline, tab and a carriage return that
    opens the text (a progress bar's redraw)."""
    head = "\r" if text.startswith("\r") else ""
    return head + _STREAM_CONTROLS.sub(_escape, text[len(head):])


class TerminalStream:
    """A text stream that escapes control characters (`stream_safe`) in what is written to it;
    everything else (flush, fileno, isatty, encoding, ...) is the wrapped stream's."""

    def __init__(self, stream: TextIO):
        self._stream = stream

    def write(self, text: str) -> int:
        self._stream.write(stream_safe(text))
        return len(text)

    def writelines(self, lines) -> None:
        for line in lines:
            self.write(line)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


@contextlib.contextmanager
def guarded_streams() -> Iterator[None]:
    """sys.stdout and sys.stderr as `TerminalStream`s for the duration (restored after)."""
    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = TerminalStream(saved[0]), TerminalStream(saved[1])
    try:
        yield
    finally:
        sys.stdout, sys.stderr = saved
