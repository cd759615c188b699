import re

import pytest

from vlmnav_app.scenes import catalog
from vlmnav_app.vlm.testing import FakeVLMServer, Reply

# Episodes that the oracle finishes in a handful of steps (seed 0), to keep the suite fast.
QUICK = [("compact_flat", "plant"), ("family_flat", "toilet"), ("loft_office", "chair")]


@pytest.fixture(scope="session")
def envs():
    """One NavEnv per scene for the whole session (building one costs ~1 s)."""
    from vlmnav_app.runner.setup import build_env

    built = {}

    def get(name):
        if name not in built:
            built[name] = build_env(catalog.load_named(name))
        return built[name]

    yield get
    for env in built.values():
        env.close()


def prompt_following(request) -> Reply:
    """A fake VLM that answers each question in the method's format: the first valid action,
    never done, the first k PIVOT labels."""
    text = "\n".join(request.texts())
    if "'done'" in text:
        return Reply(text="I see a room. {'done': 0}")
    labels = re.search(r"exactly (\d+) different labels from: ([\d, ]+)", text)
    if labels:
        k, valid = int(labels.group(1)), labels.group(2).replace(" ", "").split(",")
        return Reply(text="{'points': [%s]}" % ", ".join(valid[:k]))
    valid = re.search(r"Valid actions: ([\d, ]+)", text)
    first = valid.group(1).split(",")[0].strip() if valid else "0"
    return Reply(text="Going on. {'action': %s}" % first)


@pytest.fixture
def fake_vlm():
    with FakeVLMServer(responder=prompt_following) as server:
        yield server
