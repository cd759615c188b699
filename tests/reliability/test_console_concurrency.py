"""Five browser tabs on one console pressing Step, Run/Pause, Reset and action numbers at
random, first in auto mode, then in suggest mode (Step, Accept, numbers, Reset). Afterwards the
episode is coherent (step counter, trajectory, what every tab shows), the server logged no
error, and the recording has no duplicated or lost step: in suggest mode every executed step is
a decision, so each episode's step indices are exactly 0..n-1 and chain pose to pose."""

from __future__ import annotations

import logging
import random
import re
import time
from collections import defaultdict

import pytest
from playwright.sync_api import TimeoutError as PlaywrightTimeout

from vlmnav_app.testing.browser import chromium_path, headless_browser, new_page, wait_connected
from vlmnav_app.core.recorder import DECISIONS_FILE, EPISODES_FILE, read_jsonl
from vlmnav_app.testing.console import console_app

pytestmark = pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed")

TABS = 5
AUTO_PHASE_S = 40.0  # 60 s of random clicking in all
SUGGEST_PHASE_S = 20.0
NUMBER = r"^\d+( \(VLM\))?$"  # the action buttons


# A press: find the button by its text and click it in the page, one round trip (a disabled,
# i.e. busy, button ignores the click as it does for a user).
PRESS_JS = """
async (pattern) => {
  const wanted = new RegExp(pattern);
  for (let tries = 0; tries < 20; tries++) {  // buttons are rebuilt now and then: look again
    const buttons = [...document.querySelectorAll('button')]
        .filter((b) => wanted.test((b.textContent || '').trim()));
    if (buttons.length) {
      const button = buttons[Math.floor(Math.random() * buttons.length)];
      if (button.disabled) return 'disabled';
      button.click();
      return 'clicked';
    }
    await new Promise((resolve) => setTimeout(resolve, 25));
  }
  return 'absent';
}
"""


def press(pattern: str):
    def action(page) -> str:
        return page.evaluate(PRESS_JS, pattern)

    return action


def press_at_random(pages, actions, duration_s: float, rng: random.Random) -> dict[str, int]:
    """`actions`: (name, action, tab). Each tab stays on one panel tab (switching tabs in five
    software-rendered pages is slow): a press goes to a random page showing its tab."""
    counts: dict[str, int] = defaultdict(int)
    deadline = time.monotonic() + duration_s
    while time.monotonic() < deadline:
        name, action, tab = rng.choice(actions)
        page = rng.choice([page for page, shown in pages if shown == tab])
        counts[f"{name} {action(page)}"] += 1
        time.sleep(rng.uniform(0.0, 0.15))
    return dict(sorted(counts.items()))


def settle(app, quiet_s: float = 1.0) -> None:
    """Pause, then wait until the worker has been idle for `quiet_s`: the last clicks may still
    be on their way from a loaded browser, and one that lands after a single idle check would
    start a job (and get the next submit refused as busy, as a user's would)."""
    deadline = time.monotonic() + 60
    idle_since = None
    while time.monotonic() < deadline:
        app.pause()
        if app.worker.busy or app.running:
            idle_since = None
        elif idle_since is None:
            idle_since = time.monotonic()
        elif time.monotonic() - idle_since >= quiet_s:
            return
        time.sleep(0.05)
    raise AssertionError("the console did not become idle within 60 s")


def every_tab_shows_the_episode(app, pages, wait_ms: int = 30_000) -> None:
    """Once the console is idle, every tab shows its step counter. A click from a loaded browser
    may still land after `settle` and take one more step, which the tabs then show: the wait
    starts again from the new step. A tab still behind while the console has not moved is what
    this test is for, and fails."""
    for _attempt in range(5):
        settle(app)
        session = app.session
        wanted = (session.counters.episode, session.counters.steps)
        shown = f"Step {wanted[1]}/{session.stepper.max_steps}"
        try:
            for page in pages:
                page.wait_for_function(f"() => document.body.innerText.includes({shown!r})", timeout=wait_ms)
            return
        except PlaywrightTimeout:
            if (app.session.counters.episode, app.session.counters.steps) == wanted:
                texts = [re.findall(r"Step \d+/\d+", page.inner_text("body")) for page in pages]
                raise AssertionError(f"the console stayed at {shown!r}; the tabs show {texts}") from None
    raise AssertionError("late clicks kept stepping the console: five waits for the tabs began again")


def test_five_tabs_clicking_at_random_leave_one_coherent_episode(tmp_path, caplog, capfd):
    caplog.set_level(logging.WARNING)
    rng = random.Random(7)
    record = tmp_path / "rec"
    with console_app(record_dir=record, mode="auto", seed=3) as app, headless_browser() as browser:
        pages = [new_page(browser) for _ in range(TABS)]
        for page in pages:
            page.goto(f"http://127.0.0.1:{app.server.get_port()}")
        for page in pages:
            wait_connected(page)
            page.get_by_role("button", name="Step", exact=True).wait_for(timeout=60_000)
        # Four tabs show the Control tab, one the Episode tab (where Reset is).
        pages[-1].get_by_role("tab", name="Episode", exact=True).click()
        pages = [(page, "Control") for page in pages[:-1]] + [(pages[-1], "Episode")]

        auto_actions = [("step", press("^Step$"), "Control"), ("run/pause", press("^(Run|Pause)$"), "Control"),
                        ("reset", press("^Reset$"), "Episode"), ("number", press(NUMBER), "Control")]
        auto_counts = press_at_random(pages, auto_actions, AUTO_PHASE_S, rng)
        settle(app)

        app.set_mode("suggest").result(timeout=60)
        app.reset().result(timeout=60)
        first_suggest_episode = app.session.counters.episode
        suggest_actions = [("step", press("^Step$"), "Control"), ("accept", press("^Accept"), "Control"),
                           ("reset", press("^Reset$"), "Episode"), ("number", press(NUMBER), "Control"),
                           ("number", press(NUMBER), "Control")]
        suggest_counts = press_at_random(pages, suggest_actions, SUGGEST_PHASE_S, rng)
        every_tab_shows_the_episode(app, [page for page, _tab in pages])

        session = app.session
        counters = session.counters
        # One coherent episode: counter, trajectory and pose agree (and every tab shows it, above).
        assert counters.steps == len(counters.trajectory) - 1
        pose = session.pending.observation.pose
        assert (pose.x, pose.y) == pytest.approx(counters.trajectory[-1])
        current = (session.recorder.session_id, counters.episode)
        trajectory = list(counters.trajectory)

    decisions, bad_lines = read_jsonl(record / DECISIONS_FILE)
    episodes, _ = read_jsonl(record / EPISODES_FILE)
    assert bad_lines == 0
    assert auto_counts.get("number clicked") and suggest_counts.get("accept clicked"), (auto_counts, suggest_counts)
    suggest_rows = [d for d in decisions if d["episode"] >= first_suggest_episode]
    assert suggest_rows, "no step was taken in suggest mode: the test proves nothing"

    by_episode = defaultdict(list)
    for row in decisions:
        by_episode[(row["session"], row["episode"])].append(row)
    for key, rows in by_episode.items():
        steps = [row["step"] for row in rows]
        assert len(steps) == len(set(steps)) and steps == sorted(steps), (key, steps)  # unique, in order
        if key[1] >= first_suggest_episode:  # every executed step was a decision
            assert steps == list(range(len(steps))), (key, steps)
            for before, after in zip(rows, rows[1:]):  # each step starts where the last one ended
                assert after["pose"] == pytest.approx(before["outcome"]["pose"]), key
    for summary in episodes:
        if summary["episode"] >= first_suggest_episode:
            assert summary["steps"] == len(by_episode[(summary["session"], summary["episode"])]), summary

    # The recording of the episode still open agrees with its trajectory.
    for row in by_episode.get(current, []):
        assert row["pose"][:2] == pytest.approx(trajectory[row["step"]], abs=1e-6)
        assert row["outcome"]["pose"][:2] == pytest.approx(trajectory[row["step"] + 1], abs=1e-6)
    if current[1] >= first_suggest_episode:
        assert len(by_episode.get(current, [])) == len(trajectory) - 1

    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert not errors, [r.getMessage()[:500] for r in errors]
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err and "Exception" not in out + err, (out + err)[-3000:]
    with capfd.disabled():
        print(f"\nclicks: auto {auto_counts}, suggest {suggest_counts}; {len(decisions)} decisions, "
              f"{len(episodes)} episodes, final episode at step {len(trajectory) - 1}")
