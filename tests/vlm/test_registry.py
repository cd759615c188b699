import pytest

from vlmnav_app.errors import UserError
from vlmnav_app.vlm import default_backend_name, make_backend
from vlmnav_app.vlm.protocol import VLMBackend


def test_default_is_gemini_only_with_a_key():
    assert default_backend_name({}) == "oracle"
    assert default_backend_name({"GEMINI_API_KEY": "  "}) == "oracle"
    assert default_backend_name({"GOOGLE_API_KEY": "k-123456"}) == "gemini"
    assert default_backend_name({"GEMINI_API_KEY": "k-123456"}) == "gemini"


@pytest.mark.parametrize("name", ["oracle", "random"])
def test_offline_backends_need_nothing(name):
    backend = make_backend(name, env={})
    assert isinstance(backend, VLMBackend) and backend.name == name


def test_gemini_settings_pass_through():
    backend = make_backend("gemini", model="gemini-3.5-flash-lite", base_url="http://127.0.0.1:1", timeout_s=3, env={"GOOGLE_API_KEY": "k-123456"})
    assert backend.name == "gemini" and backend.model == "gemini-3.5-flash-lite"
    assert backend.settings.base_url == "http://127.0.0.1:1" and backend.settings.timeout_s == 3
    assert "k-123456" not in repr(backend)


def test_openai_local_server_needs_no_key():
    backend = make_backend("openai", model="llava", base_url="http://localhost:11434/v1", env={})
    assert backend.name == "openai" and backend.model == "llava"


@pytest.mark.parametrize(
    "args, env, words",
    [
        (("claude",), {}, "unknown VLM backend 'claude'"),
        (("gemini",), {}, "GEMINI_API_KEY"),
        (("openai",), {}, "--model"),
        (("openai", "gpt-4o-mini"), {}, "OPENAI_API_KEY"),
    ],
)
def test_one_line_user_errors(args, env, words):
    with pytest.raises(UserError) as caught:
        make_backend(*args, env=env)
    assert words in str(caught.value) and "\n" not in str(caught.value)


def test_missing_openai_package_is_a_one_line_error(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "openai", None)  # what an install without the extra looks like
    with pytest.raises(UserError, match=r"pip install 'vlmnav-app\[openai\]'"):
        make_backend("openai", model="llava", base_url="http://localhost:11434/v1", env={})


def test_sdks_are_not_imported_until_a_backend_needs_them():
    import subprocess
    import sys

    code = "import sys, vlmnav_app.vlm as v; v.make_backend('oracle'); print('google.genai' in sys.modules, 'openai' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]
