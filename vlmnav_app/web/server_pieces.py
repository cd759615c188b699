"""What a server of `vlmnav-app serve` gets once, whatever its front end draws on it (the shared
console, per-client consoles, a study): the server itself without viser's banner
(`quiet_server`), the handshake guards, the quiet handling of malformed frames, the GUI guard
on the server's own widgets and the product's theme (`install_server_pieces`)."""

from __future__ import annotations

import base64
import contextlib
import io

import viser
from viser.theme import TitlebarImage

from .access import HandshakeGuard, TokenGuard, install_guards
from .browser_notes import reword_software_webgl_toast
from .gui_guard import ConnectionLimit, GuiGuard, quiet_malformed_frames
from .limits import GuardLimits, UploadLimits
from .origin import SameOriginGuard
from .serve_settings import ConsoleSettings
from .static_files import static_dir

TITLE = "VLMnav Console"
BRAND_COLOR = (38, 99, 168)


def install_server_pieces(server: viser.ViserServer, settings: ConsoleSettings, upload_limits: UploadLimits,
                          extra_guards=(), max_connections: int | None = None, three_d: bool = True) -> GuiGuard:
    """What a server gets once, whatever its sessions: the handshake guards, the quiet
    handling of malformed frames, the GUI guard on the server's own widgets, the theme.
    `three_d`: whether its pages draw the 3D view (the software-WebGL note is about it)."""
    # Before any state exists to be sent to a client: other sites' pages never get in, and
    # with a token nobody without it does.
    guards: list[HandshakeGuard] = [SameOriginGuard(settings.host, settings.allowed_hosts)]
    if settings.token:
        guards.append(TokenGuard(settings.token, server.get_port()))
    guard_limits = GuardLimits()
    guards.append(ConnectionLimit(server, max_connections or guard_limits.max_connections))
    guards.extend(extra_guards)
    install_guards(server, guards)
    quiet_malformed_frames(server)
    # Every value a browser sends is checked against what the panels offer (gui_guard.py).
    gui_guard = GuiGuard(server, upload_limits, guard_limits).install()
    configure_theme(server)
    reword_software_webgl_toast(server, three_d)  # viser's toast sat over the 3D view on every load
    return gui_guard


def configure_theme(server: viser.ViserServer) -> None:
    logo = static_dir() / "logo.svg"
    image: TitlebarImage | None = None
    if logo.exists():
        data = base64.b64encode(logo.read_bytes()).decode("ascii")
        url = f"data:image/svg+xml;base64,{data}"
        image = {"image_url_light": url, "image_url_dark": url, "image_alt": TITLE, "href": None}
    server.gui.configure_theme(
        titlebar_content={"buttons": None, "image": image} if image else None,
        control_width="large", show_share_button=False, brand_color=BRAND_COLOR, show_logo=False,
    )


def quiet_server(host: str, port: int) -> viser.ViserServer:
    """A viser server without viser's own start-up banner (the console prints one URL)."""
    with contextlib.redirect_stdout(io.StringIO()):
        return viser.ViserServer(host=host, port=port, label=TITLE, verbose=False)
