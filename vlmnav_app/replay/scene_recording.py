"""The 3D view of an episode as a self-contained page: viser 1.1.1's scene recording
(`get_scene_serializer()`) played by its single-file static viewer (`StateSerializer.as_html()`,
the client build with the recording inlined as `window.__VISER_EMBED_DATA__`): no server and no
network, it opens from file://. The same SceneView as the console and the replay draws the
stored scene, then per step the stored pose, the path so far and the candidates, one second of
the recording's own timeline per step, with a "step N" label on the agent.

Building it starts a viser server on a free loopback port for the moment of recording (viser
records what a server sends) and stops it again.
"""

from __future__ import annotations

import contextlib
import io

from .reader import ReplayEpisode, ReplayRun
from .scene_check import check_scene, seen_pose

SECONDS_PER_STEP = 1.0


def scene_recording_html(run: ReplayRun, episode: ReplayEpisode) -> tuple[str | None, str]:
    """(the viewer page, a note); the page is None when the scene cannot be loaded."""
    import viser

    from vlmnav_app.web.scene_view import SceneView
    from vlmnav_app.web.view_state import CandidateView

    check = check_scene(episode, run)
    if check.scene is None:
        return None, check.note
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        recording = server.get_scene_serializer()
        view = SceneView(server)
        view.show_scene(check.scene)
        label = server.scene.add_label("/agent/step_label", "", anchor="bottom-center")
        path = []
        for position, step in enumerate(episode.steps):
            pose = seen_pose(step)
            path.append(pose[:2])
            view.show_body(pose)
            view.show_trajectory(path)
            candidates = [CandidateView(int(c["number"]), float(c["theta"]), float(c["r"]), str(c.get("label", "")))
                          for c in (step.event.get("proposal") or {}).get("candidates", []) if isinstance(c, dict)]
            executed = (step.event.get("executed") or {}).get("number")
            view.show_candidates(pose, candidates, next((c for c in candidates if c.number == executed), None))
            label.text = f"step {position + 1}"
            label.position = (pose[0], pose[1], 1.9)
            recording.insert_sleep(SECONDS_PER_STEP)
        return recording.as_html(), check.note
    finally:
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints "Server stopped"
            server.stop()
