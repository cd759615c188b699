"""The teaching lab in the console: four tabs of the left panel (Compare, What if, Explain, Be the VLM)
over the lab's logic (vlmnav_app/lab). This file owns what they share: the snapshot of the
session they read (`context`), the steps executed so far (for What if's history K), and running
their jobs on the console's worker under the session's lock, without republishing the console.

Wiring (console/app.py): `LabTabs(app)` after the panels are built, `after_publish()` at the end
of `ConsoleApp.publish`."""

from __future__ import annotations

import logging
import threading
import traceback
from typing import Callable

from vlmnav_app.errors import UserError
from vlmnav_app.lab.context import LabContext
from vlmnav_app.lab.history import HistoryBuffer
from vlmnav_app.types import Observation
from vlmnav_app.web.ui_calls import BUSY

from .compare import CompareTab
from .explain import ExplainTab
from .quiz import QuizTab
from .whatif import WhatIfTab

log = logging.getLogger(__name__)
# After a step, a move or a new episode, the lab's views follow this long after the last change
# (a burst of steps makes one refresh; four methods' proposals cost a few hundred ms).
LAB_REFRESH_QUIET_S = 1.0


class LabTabs:
    def __init__(self, app) -> None:
        self.app = app
        self.history = HistoryBuffer()
        self._seen_pending = None
        self._seen_episode = None
        self.refresh_quiet_s = LAB_REFRESH_QUIET_S
        self._timer: threading.Timer | None = None
        self._timer_lock = threading.Lock()
        self._refreshed_on: Observation | None = None  # the observation the views were last proposed on by the timer
        self._closed = False
        panel = app.panels.view_panel
        gui = app.server.gui
        width = app.settings.sidebar_image_width
        with panel.add_tab("Compare"):
            self.compare = CompareTab(gui, self, width, app.settings.jpeg_quality)
        with panel.add_tab("What if"):
            self.whatif = WhatIfTab(gui, self, width, app.settings.jpeg_quality)
        with panel.add_tab("Explain"):
            self.explain = ExplainTab(gui, self, width, app.settings.jpeg_quality)
        with panel.add_tab("Be the VLM"):
            self.quiz = QuizTab(gui, self, width, app.settings.jpeg_quality, getattr(app, "quiz_seat", None))
        self.after_publish()
        self.refresh_all()

    # -- what the tabs read -----------------------------------------------------------------

    def context(self) -> LabContext:
        """The episode's current view; after the end, its last view (the lab's views are dry
        runs of the method on an observation: nothing is stepped, so an ended episode's last
        view is as good a lesson as any)."""
        session = self.app.session
        if session.stepper is None or session.stepper.observation is None:
            raise UserError("no episode is loaded yet")
        return LabContext.of(session.stepper, session.episode_settings, session.settings.seed, session.goal)

    def after_publish(self) -> None:
        """Called after every console update: note the step just executed (history for What
        if) and tell each tab which step the episode is at."""
        session = self.app.session
        if session.episode_number != self._seen_episode:
            self.history.clear()
            self._seen_episode = session.episode_number
        previous, agent = self._seen_pending, session.agent
        if previous is not None and previous is not session.pending and agent is not None \
                and agent.step_index > previous.proposal.step and agent.last_record is not None \
                and agent.last_record.executed:
            self.history.add(previous.proposal, agent.last_record.executed)
        self._seen_pending = session.pending
        for name in ("compare", "whatif", "explain", "quiz"):
            tab = getattr(self, name, None)
            if tab is not None:
                tab.episode_moved(session.stepper.steps, session.stepper.observation)
        self._refresh_when_quiet(session.stepper.observation)

    # -- following the episode -------------------------------------------------------------

    def _refresh_when_quiet(self, observation) -> None:
        """Compare, What if and Explain follow the episode: `refresh_quiet_s` after the last
        change, when Run is off and nothing else is running, they propose on the new view. A tab
        opened later then shows the current view, not step 0 of an earlier episode. Not on the
        worker (a click then would be refused as busy): on a timer thread under the session's
        lock, so a click only waits for it."""
        if observation is None or observation is self._refreshed_on:
            return
        with self._timer_lock:
            if self._timer is not None:
                self._timer.cancel()
            self._timer = threading.Timer(self.refresh_quiet_s, self._refresh_if_still, args=(observation,))
            self._timer.daemon = True
            self._timer.start()

    def _refresh_if_still(self, observation) -> None:
        app = self.app
        if app.running or app.worker.busy or self._closed:
            if not self._closed:
                self._refresh_when_quiet(observation)  # try again after the run or the job
            return
        try:
            with app.session.lock:
                if app.session.stepper is None or app.session.stepper.observation is not observation:
                    return  # moved again: that change has its own timer
                context = self.context()
                self.compare.show(context)
                self.whatif.show(context)
                self.explain.show(context)
                self._refreshed_on = observation
        except Exception:  # the console closing under it, say; the next change tries again
            log.debug("lab refresh skipped:\n%s", traceback.format_exc())

    def close(self) -> None:
        self._closed = True
        with self._timer_lock:
            if self._timer is not None:
                self._timer.cancel()

    # -- running ---------------------------------------------------------------------------

    def run(self, job: Callable[[], None], client=None, queue: bool = True):
        """`job` on the console's worker, under the session's lock; errors go to `client`
        (the console's UiCalls, web/ui_calls.py)."""
        calls = self.app.calls

        def locked() -> None:
            with self.app.session.lock:
                job()

        future = calls.submit(lambda: calls.attempt(locked, client=client, what="lab"), announce=False, queue=queue)
        if future is None:
            calls.tell(client, "Busy", BUSY, color="gray")
        return future

    def refresh_all(self, client=None):
        def job() -> None:
            try:
                context = self.context()
            except UserError:
                return
            self.compare.show(context)
            self.whatif.show(context)
            self.explain.show(context)
            self._refreshed_on = context.observation

        return self.run(job, client)
