"""The console takes the camera and method settings `episode` and `eval` take, through the same
typed settings (flags -> EpisodeSettings -> the core's composition root). On the old code
`serve` had no --hfov, --width/--height, --navigability, --no-slide, --max-steps or
--success-distance."""

from vlmnav_app.cli import build_parser
from vlmnav_app.testing.console import console_app
from vlmnav_app.core.cli_args import episode_settings_from_args


def test_serve_flags_reach_the_consoles_camera_agent_and_budget():
    args = build_parser().parse_args([
        "serve", "--vlm", "oracle", "--method", "vlmnav", "--hfov", "90", "--width", "320", "--height", "180",
        "--navigability", "ray", "--no-slide", "--max-steps", "7", "--success-distance", "1.2",
    ])
    episode = episode_settings_from_args(args)
    with console_app(episode=episode) as app:
        session = app.session
        camera = session.env.camera
        assert (camera.hfov_deg, camera.width, camera.height) == (90.0, 320, 180)
        assert session.pending.observation.rgb.shape[:2] == (180, 320)
        assert session.agent.settings.navigability.mode == "ray"
        assert session.env.allow_slide is False and session.env.success_distance == 1.2
        assert session.view().max_steps == 7
