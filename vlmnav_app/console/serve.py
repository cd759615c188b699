"""`vlmnav-app serve`: one console for everyone (`ConsoleApp`), a session per browser
(`ConsoleSessions`, `--sessions per-client`) or a study (`StudyHost`, `--study FILE`). Above all
three, so that none of them imports the one that serves it."""

from __future__ import annotations

from pathlib import Path

from vlmnav_app.errors import UserError
from vlmnav_app.studies.host import StudyHost, start_study
from vlmnav_app.web.access import TOKEN_PARAM, is_loopback
from vlmnav_app.web.quiet import import_pybullet_quietly
from vlmnav_app.web.serve_settings import RECORDINGS_ENV, ConsoleSettings
from vlmnav_app.web.serving import port_is_free, serve_until_interrupted

from .app import ConsoleApp
from .sessions import ConsoleSessions


def serve_forever(settings: ConsoleSettings, port_fallback: bool = False, study: Path | None = None) -> int:
    if settings.port != 0 and not port_fallback and not port_is_free(settings.host, settings.port):
        raise UserError(
            f"port {settings.port} on {settings.host} is already in use (another console?): "
            "pass --port N, --port 0 for any free port, or --port-fallback"
        )
    import_pybullet_quietly()  # its banner is not the console's output
    if settings.sessions.kind == "per-client":
        return serve_sessions(settings, study)
    app = ConsoleApp(settings)
    port = app.server.get_port()
    shown_host = "127.0.0.1" if settings.host in ("0.0.0.0", "") else settings.host
    if settings.port not in (0, port):
        print(f"note: port {settings.port} was taken; using {port}")
    query = f"/?{TOKEN_PARAM}={settings.token}" if settings.token else ""
    print(f"VLMnav console: http://{shown_host}:{port}{query}")
    if not is_loopback(settings.host):
        print(f"  listening on {settings.host}: from another machine use this machine's address "
              "with the same path; the page, the scene and the controls need the token")
    print(f"  scene {app.session.scene_name} · method {app.session.method} · backend {app.session.backend_label}")
    if app.session.recorder is not None:
        print(f"  recording decisions to {app.session.recorder.directory}")
    else:
        print(f"  the Record tab records to {settings.recordings_home} (--record DIR or "
              f"{RECORDINGS_ENV}=DIR for another place)")
    return serve_until_interrupted(app.close)


def serve_sessions(settings: ConsoleSettings, study: Path | None = None) -> int:
    """`serve --sessions per-client` (or `--study FILE`) until Ctrl+C."""
    host: ConsoleSessions | StudyHost
    if study is not None:
        host = start_study(settings, study)
    else:
        host = ConsoleSessions(settings)
    port = host.server.get_port()
    shown_host = "127.0.0.1" if settings.host in ("0.0.0.0", "") else settings.host
    query = f"/?{TOKEN_PARAM}={settings.token}" if settings.token else ""
    print(f"VLMnav console: http://{shown_host}:{port}{query}")
    limits = host.limits
    print(f"  a session per browser: at most {limits.max_sessions}, freed after "
          f"{limits.idle_timeout_s / 60:g} minutes without activity")
    if isinstance(host, StudyHost):  # the one started on `study`
        print(f"  study {host.protocol.title!r}: records in {host.record_root}")
    elif settings.record_dir is not None:
        print(f"  recording each session's decisions to {settings.record_dir}/session-NNN")
    return serve_until_interrupted(host.close)
