import pytest

from vlmnav_app.scenes import catalog
from vlmnav_app.testing.fake_vlm import FakeVLMServer, Reply
from vlmnav_app.testing.fake_vlm import prompt_following as shared_prompt_following

# Episodes that the oracle finishes in a handful of steps (seed 0), to keep the suite fast.
QUICK = [("compact_flat", "plant"), ("family_flat", "toilet"), ("loft_office", "chair")]


@pytest.fixture(scope="session")
def envs():
    """One NavEnv per scene for the whole session (building one costs ~1 s)."""
    from vlmnav_app.core.build import build_env
    from vlmnav_app.core.settings import EpisodeSettings

    built = {}

    def get(name):
        if name not in built:
            built[name] = build_env(catalog.load_named(name), EpisodeSettings())
        return built[name]

    yield get
    for env in built.values():
        env.close()


def prompt_following(request) -> Reply:
    """The shared well-behaved fake VLM, chatting around its answers as real models do."""
    return shared_prompt_following(request, chatter=True)


@pytest.fixture
def fake_vlm():
    with FakeVLMServer(responder=prompt_following) as server:
        yield server
