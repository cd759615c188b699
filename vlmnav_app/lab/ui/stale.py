"""The lab tabs' one line when the episode has moved on since a view was computed."""

from __future__ import annotations

from vlmnav_app.web.safe_text import EMPTY, Markdown, markdown


def stale_note(shown, current, step: int | None) -> Markdown:
    """`shown`/`current`: the observations the view was made on and the episode's now (a step,
    a teleop move or a new episode each make a new one)."""
    if shown is None or current is None or current is shown:
        return EMPTY
    return markdown(" · **the episode has moved on (now step {now}): press Update**", now="?" if step is None else step)
