"""One client's handles shaped like the parts of a viser server that the console's panels, 3D
view and controller use (`gui`, `scene`, `atomic`, `flush`, `get_clients`, `initial_camera`),
so that `ConsoleApp(scope=ClientScope(...))` draws for that client only (per-client sessions).

viser's `ClientHandle` already has `gui`, `scene`, `atomic` and `flush` with the server's API;
what it lacks is the server's client list (here: the one client, while it is connected) and the
initial camera (a client's camera is set directly, which SceneView does for every client)."""

from __future__ import annotations

from types import SimpleNamespace


class ClientScope:
    def __init__(self, client, server):
        self.client = client
        self.gui = client.gui
        self.scene = client.scene
        self._server = server
        # Written by SceneView.show_scene; a client's own camera is moved directly there.
        self.initial_camera = SimpleNamespace()

    @property
    def client_id(self) -> int:
        return self.client.client_id

    def atomic(self):
        return self.client.atomic()

    def flush(self) -> None:
        self.client.flush()

    def get_clients(self) -> dict:
        """This client alone, while connected (notifications and cameras go to it only)."""
        connected = self._server.get_clients()
        return {self.client_id: self.client} if self.client_id in connected else {}

    def get_port(self) -> int:
        return self._server.get_port()
