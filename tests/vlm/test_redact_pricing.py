import pytest

from vlmnav_app.vlm.pricing import DEFAULT_PRICES, Price, estimate_cost, price_for
from vlmnav_app.vlm.redact import redact


def test_known_secret_and_key_shapes_are_masked():
    text = (
        "401 for https://x/v1/models/m:generateContent?key=abc123def&alt=json "
        "header x-goog-api-key: AIzaSyA1234567890abcdefghijklmnopqrstu "
        "Authorization: Bearer sk-proj-abcdefghijklmnop1234 and my-secret-value"
    )
    out = redact(text, ["my-secret-value"])
    for leaked in ("abc123def", "AIzaSyA1234567890", "sk-proj-abcdefghijklmnop1234", "my-secret-value"):
        assert leaked not in out
    assert "?key=***" in out and "alt=json" in out


def test_plain_text_is_untouched():
    assert redact("HTTP 500 INTERNAL: try again", ["k3y-value"]) == "HTTP 500 INTERNAL: try again"


def test_price_families_first_match_wins():
    assert price_for("gemini-3.5-flash-lite") == Price(0.10, 0.40)
    assert price_for("models/gemini-flash-latest") == Price(0.50, 3.00)
    assert price_for("llava:13b") is None
    assert estimate_cost("gemini-3.8-flash", 1_000_000, 0) == pytest.approx(0.50)
    assert estimate_cost("llava", 10_000, 500) == 0.0
    custom = (("my-*", Price(1.0, 2.0)),) + DEFAULT_PRICES
    assert estimate_cost("my-model", 500_000, 500_000, custom) == pytest.approx(1.5)
