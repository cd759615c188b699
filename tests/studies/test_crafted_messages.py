"""A participant who sends crafted websocket messages (not the page's) cannot leave the protocol:
the console's Mode dropdown and New episode button are never sent to a study page (page.py), so
there is nothing to switch to Suggest; pressing the hidden "Accept the VLM's choice" button of a
blind block (which would execute the VLM's answer) is refused and the session stays blind."""

from __future__ import annotations

import asyncio

import msgspec
import viser
import websockets

from vlmnav_app.bench.sessions_perf import _camera_message, decode


PROTOCOL = {
    "title": "Crafted", "decisions_per_episode": 2,
    "blocks": [{"name": "B", "condition": "blind", "reveal": False,
                "episodes": [{"scene": "family_flat", "goal": "sofa", "seed": 3}]}],
}


def update(uuid: str, value) -> bytes:
    return msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}})


async def participant(port: int, host) -> list[str]:
    uuids, notices = {}, []
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"],
                                  additional_headers={"Cookie": f"vlmnav_session_{port}=crafted-session-0123456789"},
                                  max_size=None) as socket:
        async def read():
            async for payload in socket:
                for m in decode(payload) if isinstance(payload, bytes) else ():
                    label = (m.get("props") or {}).get("label")
                    if label:
                        uuids[label] = m["uuid"]
                    if m.get("type") == "NotificationShowMessage":
                        notices.append(m["props"]["body"])

        reader = asyncio.create_task(read())
        await socket.send(_camera_message())
        while "Start the study" not in uuids:
            await asyncio.sleep(0.1)
        await socket.send(update(uuids["Participant code"], "P-crafted"))
        await asyncio.sleep(0.5)
        await socket.send(update(uuids["Start the study"], True))
        p = host.participants()[0]
        while p.item is None or p.app.worker.busy or p.app.session.pending is None:
            await asyncio.sleep(0.1)
        await socket.send(update(uuids["Accept the VLM's choice (Enter / Y)"], True))
        await asyncio.sleep(1.5)
        while p.app.worker.busy:
            await asyncio.sleep(0.1)
        # Read while connected: a session without a server-issued cookie ends with its connection.
        state = {"mode": p.app.session.mode, "reveal": p.app.session.reveal_vlm,
                 "steps": p.app.session.counters.steps, "episode": p.app.session.episode_number}
        reader.cancel()
    return notices, uuids, state


def test_a_crafted_mode_switch_in_a_blind_block_is_refused(make_study):
    host = make_study(PROTOCOL)
    notices, uuids, state = asyncio.run(asyncio.wait_for(participant(host.server.get_port(), host), 300))
    assert "Mode" not in uuids and "New episode" not in uuids and "Scene" not in uuids
    assert state["mode"] == "manual" and state["reveal"] is False
    assert state["steps"] == 0  # the VLM's answer was not executed
    assert state["episode"] == 2  # the study's episode, not a New episode
    assert any("not available right now" in n for n in notices), notices
