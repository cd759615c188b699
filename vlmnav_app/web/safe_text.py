"""Text from outside -> markdown that shows it as text. The one way the console writes markdown.

viser's markdown renders raw HTML without sanitising it (its client parses the whole tree
with the browser's own HTML parser, script-carrying attributes included), so anything from
outside that reaches a markdown element (a model's answer, a prompt, a typed goal or model id,
scene and object names, file names, error messages) could run script in every tab and send
the access token elsewhere. Three rules, enforced here so that no call site can forget:

- `text(value)`: outside text for inline use. HTML's special characters become entities and
  markdown's punctuation is backslash-escaped, so it can neither open a tag nor make a link,
  an image, a heading or emphasis; line breaks become spaces (inline text stays on its line).
- `code_block(value)`: multi-line outside text (prompts, answers) verbatim in a fenced block
  whose fence is longer than any run of backticks inside, so the text cannot close it.
- `markdown(template, **values)`: the console's own markdown with outside values put in
  through `text()` (numbers are left as they are; `Markdown` values are already safe).

viser's markdown handle also rewrites every `![alt](path)` in an element's content, code blocks
included, by reading `path` from the server's disk (relative paths under viser's package folder,
so `../` walks out) and inlining it as a PNG data URL sent to every tab. The console never shows
a markdown image, so no content handed to viser holds "!" and "[" side by side: inline text
cannot (both are escaped), and everywhere else, code blocks included, an invisible word joiner
(U+2060) goes between them as the content is handed over (`_require`). The text reads the same;
no outside text is ever read as a path.

Every markdown element is made with `add_markdown` and its `content` only takes a `Markdown`
(a str made by this module): assigning a plain str raises TypeError, so outside text cannot
slip through unescaped. tests/reliability/test_console_markup.py checks that no other file
calls viser's `add_markdown`.
"""

from __future__ import annotations

import html
import re

# Markdown punctuation that makes markup anywhere in a line (emphasis, code, links, images,
# tables, strikethrough, headings); '&', '<', '>', '"' and "'" become entities (html.escape).
_MARKDOWN_PUNCTUATION = re.compile(r"([\\`*_{}\[\]()#!|~])")
# ... and what makes a block only at the start of a line: a list item ("- ", "+ ", "1. "), a
# thematic break or setext heading ("---", "==="), a quote (">" is an entity already).
_LINE_START = re.compile(r"^(\s*)([-+=]|\d+[.)])")
_LINE_BREAKS = re.compile(r"[\r\n\u2028\u2029\x0b\x0c\x85]+")
_BACKTICK_RUN = re.compile(r"`+")
# viser reads a file for each `![alt](path)`: "![" never reaches it whole.
_IMAGE_OPENER = "!["
_IMAGE_OPENER_BROKEN = "!\u2060["  # a word joiner: zero width, no break, shown as nothing


class Markdown(str):
    """Markdown in which every piece of outside text has been escaped. Only this module's
    functions make one: wrapping a str in Markdown(...) elsewhere defeats the check."""


EMPTY = Markdown("")


def text(value: object) -> Markdown:
    """Outside text (anything, str() of it) as inline markdown that renders as that text."""
    if isinstance(value, Markdown):
        return value
    flat = _LINE_BREAKS.sub(" ", str(value))
    escaped = _LINE_START.sub(_escape_line_start, _MARKDOWN_PUNCTUATION.sub(r"\\\1", flat))
    return Markdown(html.escape(escaped, quote=False))  # quotes mean nothing once "<" cannot open a tag


def _escape_line_start(match: re.Match) -> str:
    indent, mark = match.groups()
    return f"{indent}{mark[:-1]}\\{mark[-1]}"  # \-  \=  12\.


def code_block(value: object) -> Markdown:
    """Outside text shown verbatim in a fenced code block it cannot close."""
    body = str(value)
    longest = max((len(run) for run in _BACKTICK_RUN.findall(body)), default=0)
    fence = "`" * max(3, longest + 1)
    return _without_image_syntax(f"{fence}\n{body}\n{fence}")


def markdown(template: str, **values: object) -> Markdown:
    """`template` is the console's own markdown (a literal in the source, never outside text);
    each `{name}` in it is filled with `values[name]` escaped by `text()`. Numbers go in as
    they are; format them before (f"{x:.2f}" is a str, and escaping a number changes nothing
    a reader sees)."""
    return Markdown(template.format(**{name: _safe(value) for name, value in values.items()}))


def join(pieces, separator: str = "\n") -> Markdown:
    """Markdown pieces joined by the console's own `separator`."""
    return Markdown(separator.join(_require(piece) for piece in pieces))


def _safe(value: object) -> str:
    if isinstance(value, Markdown):
        return value
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return str(value)
    return text(value)


def _without_image_syntax(content: str) -> Markdown:
    return Markdown(content.replace(_IMAGE_OPENER, _IMAGE_OPENER_BROKEN))


def _require(content: object) -> Markdown:
    """The content as viser may get it: only `Markdown`, and never with image syntax (checked
    here too, the one way to viser, so that a `Markdown(...)` made by hand cannot read a file)."""
    if not isinstance(content, Markdown):
        raise TypeError(f"markdown content must come from web.safe_text (text, markdown, code_block), "
                        f"not a plain {type(content).__name__}: outside text would render as HTML")
    return _without_image_syntax(content)


class SafeMarkdown:
    """A viser markdown element whose content only accepts `Markdown`."""

    def __init__(self, handle):
        self._handle = handle

    @property
    def content(self) -> Markdown:
        return Markdown(self._handle.content)

    @content.setter
    def content(self, value: Markdown) -> None:
        self._handle.content = _require(value)

    @property
    def visible(self) -> bool:
        return self._handle.visible

    @visible.setter
    def visible(self, value: bool) -> None:
        self._handle.visible = value

    def remove(self) -> None:
        self._handle.remove()


def add_markdown(gui, content: Markdown = EMPTY, **kwargs) -> SafeMarkdown:
    """`gui.add_markdown` (server.gui or a client's gui) for safe content only."""
    return SafeMarkdown(gui.add_markdown(_require(content), **kwargs))
