"""`serve --sessions per-client` in real headless Chromium: each browser context is a person with
its own episode; a reload returns to it (cookie); beyond --max-sessions the next visitor is told
the console is full; an idle session is freed and says so."""

from __future__ import annotations

from dataclasses import replace

import pytest

from vlmnav_app.testing.browser import chromium_path, headless_browser, new_page, wait_connected
from vlmnav_app.web.serve_settings import SessionSettings

from tests.conftest import wait_until
from tests.console.conftest import console_settings

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]


@pytest.fixture
def make_host():
    from vlmnav_app.console.sessions import ConsoleSessions

    hosts = []

    def build(**limits):
        settings = console_settings(max_steps=10)
        settings = replace(settings, sessions=SessionSettings(kind="per-client", **limits))
        host = ConsoleSessions(settings)
        hosts.append(host)
        return host

    yield build
    for host in hosts:
        host.close()


def url(host) -> str:
    return f"http://127.0.0.1:{host.server.get_port()}"


def open_session(page, host):
    page.goto(url(host))
    wait_connected(page)
    page.get_by_role("button", name="Step", exact=True).wait_for(timeout=60_000)


def session_of(page, host):
    """The host's session for this page's cookie."""
    cookies = {c["name"]: c["value"] for c in page.context.cookies()}
    return host.sessions[cookies[host.cookie.name]]


def wait_text(page, text: str, timeout_ms: float = 30_000) -> None:
    page.get_by_text(text).first.wait_for(timeout=timeout_ms)


def test_two_browsers_get_independent_episodes_and_a_reload_returns(make_host):
    host = make_host()
    with headless_browser() as browser:
        alice, bob = new_page(browser), new_page(browser)
        open_session(alice, host)
        open_session(bob, host)
        a, b = session_of(alice, host), session_of(bob, host)
        assert a is not b and a.session.stepper is not b.session.stepper
        bob_pose = b.session.view().pose

        alice.get_by_role("button", name="Step", exact=True).click()
        wait_until(lambda: a.session.counters.steps == 1, "Alice's step")
        wait_text(alice, "Step 1/10")
        bob.wait_for_timeout(500)
        assert "Step 0/10" in bob.inner_text("body")
        assert b.session.counters.steps == 0 and b.session.view().pose == bob_pose

        alice.reload()
        wait_connected(alice)
        wait_text(alice, "Step 1/10")
        assert session_of(alice, host) is a and len(host.sessions) == 2
        # The reloaded page drives the same session.
        alice.get_by_role("button", name="Step", exact=True).click()
        wait_until(lambda: a.session.counters.steps == 2, "Alice's second step")
        wait_text(alice, "Step 2/10")
        assert b.session.counters.steps == 0


def test_the_next_visitor_beyond_max_sessions_is_told_the_console_is_full(make_host):
    host = make_host(max_sessions=1)
    with headless_browser() as browser:
        first, second = new_page(browser), new_page(browser)
        open_session(first, host)
        second.goto(url(host))
        wait_text(second, "This console is full")
        assert "The one place is in use" in second.inner_text("body")
        assert len(host.sessions) == 1


def test_an_idle_session_is_freed_and_says_so(make_host):
    host = make_host(idle_timeout_s=600)
    with headless_browser() as browser:
        page = new_page(browser)
        open_session(page, host)
        cs = session_of(page, host)
        page.get_by_role("button", name="Step", exact=True).click()
        wait_until(lambda: cs.session.counters.steps == 1 and not cs.app.worker.busy, "a step")
        freed = host.free_idle(now=cs.last_active + 601)
        assert freed == [cs.sid] and not host.sessions
        wait_text(page, "Session freed")
        assert "freed after 10 minutes without activity" in page.inner_text("body")

        page.reload()
        wait_connected(page)
        wait_text(page, "This is a new one")
        wait_text(page, "Step 0/10")
        assert session_of(page, host) is not cs


def test_with_an_access_token_both_cookies_are_set_and_a_reload_returns(make_host):
    """The token's cookie and the session's come in one response; a reload of the bare address
    (no ?token=) gets in with the first and finds its session with the second."""
    from vlmnav_app.console.sessions import ConsoleSessions

    settings = replace(console_settings(max_steps=10), token="study-token-123",
                       sessions=SessionSettings(kind="per-client"))
    host = ConsoleSessions(settings)
    try:
        with headless_browser() as browser:
            page = new_page(browser)
            page.goto(url(host) + "/?token=study-token-123")
            wait_connected(page)
            page.get_by_role("button", name="Step", exact=True).wait_for(timeout=60_000)
            cs = session_of(page, host)
            page.get_by_role("button", name="Step", exact=True).click()
            wait_until(lambda: cs.session.counters.steps == 1, "a step")
            page.goto(url(host))
            wait_connected(page)
            wait_text(page, "Step 1/10")
            assert session_of(page, host) is cs and len(host.sessions) == 1
    finally:
        host.close()


def test_each_browser_has_its_own_quiz_score_and_the_class_summary_lists_both(make_host):
    """Be the VLM with per-client sessions: each person's answers are their own (a reload keeps
    them) and every person's class summary lists everyone on the server."""
    from tests.console.test_browser import open_tab
    from tests.console.test_lab_browser import left_panel_button

    host = make_host()
    with headless_browser() as browser:
        pages = [new_page(browser, viewport=(1600, 2000)), new_page(browser, viewport=(1600, 2000))]
        for page in pages:
            open_session(page, host)
        sessions = [session_of(page, host) for page in pages]
        for page, cs in zip(pages, sessions):
            open_tab(page, "Be the VLM")
            page.get_by_role("button", name="New round (the current view)").click()
            page.get_by_text("Round 1").first.wait_for(timeout=60_000)
            wait_until(lambda: cs.app.lab.quiz.book.current is not None and not cs.app.worker.busy, "the round")
        first, second = (cs.app.lab.quiz.book for cs in sessions)
        assert first is not second  # a book per person
        left_panel_button(pages[0], str(min(first.current.best))).click()
        wait_text(pages[0], "You chose")
        assert "Your score (session 1): 1/1 rounds picked a best move" in pages[0].inner_text("body")
        worst = min(second.current.outcomes, key=lambda o: o.gained_m).number
        left_panel_button(pages[1], str(worst)).click()
        wait_text(pages[1], "You chose")
        body = pages[1].inner_text("body")
        assert "Your score (session 2): 0/1 rounds picked a best move" in body
        assert "session 1" in body and "session 2" in body and "the model" in body  # the class summary

        pages[0].reload()  # the same person, the same book
        wait_connected(pages[0])
        wait_until(lambda: sessions[0].app is not None and sessions[0].app.lab.quiz.book is first, "the reloaded quiz")
