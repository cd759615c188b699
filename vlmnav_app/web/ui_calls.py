"""What a click or hotkey runs on a browser front end, the same on the console (console/app.py)
a study's page (studies/page.py) and the console's lab tabs (lab/ui/tabs.py):

- `from_ui(event, call, on_activity)`: the idle clock is touched, `call` runs on the callback's
  thread; a `UserError` it raises, or a job it submits being refused because another one runs,
  is told to the clicking tab (`event.client`; every tab when the event names none);
- `attempt(action, client=None)`: inside a job, on the worker: `action` runs; a `UserError` or a
  crash is told to `client` or every tab ("Not done", or "Internal error" in one line: never a
  traceback to a browser, the full one goes to the front end's log) and the job's result is False;
- `submit(job)`: `job` goes to the front end's worker, or is refused (None) while another runs;
  the refusal is remembered per callback thread, for `from_ui` to say "Busy".

What a job does around `attempt` (the console's timings, the redraw, the lab's session lock) is
the front end's.
"""

from __future__ import annotations

import logging
import threading
import traceback
from concurrent.futures import Future
from typing import Any, Callable, Literal

from vlmnav_app.errors import UserError

from .worker import Worker

NoteColor = Literal["yellow", "red", "gray"]  # the notifications' colours (viser's names)
BUSY = "Another action is still running; try again in a moment."


class UiCalls:
    """One front end's calls from the UI and jobs on its `worker`. `notify_all(title, body,
    color)` tells every tab the front end draws; a failed job is logged to `log` as
    "<what> job failed"."""

    def __init__(self, worker: Worker, notify_all: Callable[..., None], log: logging.Logger, what: str):
        self.worker = worker
        self.notify_all = notify_all
        self.log = log
        self.what = what
        self._refusals = threading.local()  # per callback thread: did its last submit get refused

    def attempt(self, action: Callable[[], object], *, client=None, what: str | None = None) -> bool:
        """Run `action`; False when it raised, with why told to `client` (every tab when None);
        `what` names the job in the log (default: the front end's)."""
        try:
            action()
        except UserError as error:
            self.tell(client, "Not done", str(error), color="yellow")
            return False
        except Exception as error:  # never a traceback to a browser; the full one in the log
            self.log.error("%s job failed:\n%s", what or self.what, traceback.format_exc())
            self.tell(client, "Internal error", f"{type(error).__name__}: {error}".splitlines()[0], color="red")
            return False
        return True

    def submit(self, job: Callable[[], Any], *, announce: bool = True, queue: bool = False) -> Future | None:
        """`job` on the worker; None when another job runs (the caller's from_ui says Busy)."""
        future = self.worker.try_submit(job, announce=announce, queue=queue)
        self._refusals.refused = future is None
        return future

    def mark_refused(self) -> None:
        """A call refused without reaching the worker (a full teleop queue): from_ui says Busy."""
        self._refusals.refused = True

    def from_ui(self, event, call: Callable[[], object], on_activity: Callable[[], None] | None = None) -> None:
        """Run a call from a widget or hotkey; UserErrors and "busy" go to the clicking tab."""
        client = getattr(event, "client", None)
        if on_activity is not None:
            on_activity()
        self._refusals.refused = False
        try:
            call()
        except UserError as error:
            self.tell(client, "Not done", str(error), color="yellow")
            return
        if self._refusals.refused:
            self.tell(client, "Busy", BUSY, color="gray")

    def tell(self, client, title: str, body: str, color: NoteColor) -> None:
        """`client` alone, or every tab when there is none."""
        if client is not None:
            client.add_notification(title, body, auto_close_seconds=6.0, color=color)
        else:
            self.notify_all(title, body, color=color)
