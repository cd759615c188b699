"""The session cookie is found among other apps' malformed cookies, and only a value this server
issued counts (no path, script, over-long text, self-chosen or other-server value becomes a
session id: issue 25, item 5)."""

from __future__ import annotations

from types import SimpleNamespace

from vlmnav_app.web.session_cookie import SessionCookie


class Headers:
    def __init__(self, *cookies):
        self.cookies = list(cookies)

    def get_all(self, name):
        return self.cookies if name == "Cookie" else []


def test_found_among_malformed_cookies():
    cookie = SessionCookie(8080)
    value = cookie.issue()
    header = f'prefs={{"a": 1, "b": [2]}}; bad cookie with spaces; vlmnav_session_8080={value}; é=ü'
    assert cookie.session_id([header]) == value


def test_other_ports_and_odd_values_do_not_count():
    cookie = SessionCookie(8080)
    value = cookie.issue()
    assert cookie.session_id([f"vlmnav_session_9090={value}"]) is None
    assert cookie.session_id(["vlmnav_session_8080=../../etc/passwd0000"]) is None
    assert cookie.session_id(["vlmnav_session_8080=short"]) is None
    assert cookie.session_id(["vlmnav_session_8080=" + "a" * 65]) is None


def test_a_self_chosen_or_altered_id_is_not_a_session_id():
    cookie = SessionCookie(8080)
    value = cookie.issue()
    random_part, signature = value.split(".")
    assert cookie.session_id(["vlmnav_session_8080=AbCdEfGhIjKlMnOpQrSt"]) is None  # the old format
    assert cookie.session_id([f"vlmnav_session_8080={random_part}.{'A' * 22}"]) is None
    changed = ("B" if random_part[0] != "B" else "C") + random_part[1:]
    assert cookie.session_id([f"vlmnav_session_8080={changed}.{signature}"]) is None
    # Another process (or this console before a restart) signed with another secret.
    assert cookie.session_id([f"vlmnav_session_8080={SessionCookie(8080).issue()}"]) is None
    # A planted value first does not hide the real one after it.
    assert cookie.session_id([f"vlmnav_session_8080=planted-by-another-app-0001; vlmnav_session_8080={value}"]) == value


def test_the_page_sets_it_once_and_the_websocket_never():
    cookie = SessionCookie(8080)
    page = SimpleNamespace(path="/", headers=Headers())
    set_cookie = cookie.response_headers(page)["Set-Cookie"]
    assert set_cookie.startswith("vlmnav_session_8080=") and "HttpOnly" in set_cookie and "SameSite=Strict" in set_cookie
    value = set_cookie.split(";", 1)[0].split("=", 1)[1]
    assert cookie.session_id([f"vlmnav_session_8080={value}"]) == value
    again = SimpleNamespace(path="/?x=1", headers=Headers(f"vlmnav_session_8080={value}"))
    assert cookie.response_headers(again) == {}
    assert cookie.response_headers(SimpleNamespace(path="/static/app.js", headers=Headers())) == {}
    # A page request with a planted value gets a fresh, issued one in its place.
    planted = SimpleNamespace(path="/", headers=Headers("vlmnav_session_8080=planted-by-another-app-0001"))
    fresh = cookie.response_headers(planted)["Set-Cookie"].split(";", 1)[0].split("=", 1)[1]
    assert fresh != "planted-by-another-app-0001" and cookie.session_id([f"vlmnav_session_8080={fresh}"]) == fresh
