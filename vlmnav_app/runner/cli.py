"""`vlmnav-app episode`: run one headless episode and write its records."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from ..core.cli_args import add_episode_arguments, add_switch, add_up_argument, scene_with_up
from ..defaults import REPLAY_IMAGES


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "episode",
        help="run one headless episode (scene + goal + method + VLM) and record it",
        description=(
            "Run one episode without the console: the agent sees the simulated camera, asks the "
            "VLM, and moves until it stops or runs out of steps. Writes the run format to --out "
            "(docs/EVALUATION.md): run.json, steps.jsonl (a line a step), episodes.jsonl (the "
            "episode's result) and images/ (what the model saw, the camera image and the map). "
            "Keys come from the environment: GEMINI_API_KEY / GOOGLE_API_KEY, OPENAI_API_KEY."
        ),
        epilog=(
            "examples:\n"
            "  vlmnav-app episode --scene compact_flat --goal sofa --vlm oracle --out runs/sofa\n"
            "  vlmnav-app episode --scene compact_flat --goal 'the red armchair' --vlm gemini --out runs/a\n"
            "  vlmnav-app episode --scene my_flat.json --goal toilet --vlm openai --model llava \\\n"
            "      --base-url http://localhost:11434/v1 --out runs/ollama"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--scene", required=True, help="a bundled scene's name (vlmnav-app scenes list) or a scene file")
    parser.add_argument(
        "--goal",
        required=True,
        help="a category (sofa, tv, 'coffee table') for an object goal, or a free description "
        "('the red armchair next to the sofa') for a description goal",
    )
    add_episode_arguments(parser)
    add_up_argument(parser)
    add_switch(parser, "replay-images", REPLAY_IMAGES, "the replay images (images/: annotated view, camera image and "
               "map a step)", aliases=("--no-images",))
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory (must not hold a previous run)")
    parser.set_defaults(handler=run_command)


def run_command(args: argparse.Namespace) -> int:
    from ..core.build import backend_label, backend_name, build_episode, resolve_scene
    from ..core.cli_args import episode_settings_from_args
    from .episode import run_episode
    from ..scenes.goals import located_goal
    from .records import check_out_dir

    settings = episode_settings_from_args(args)  # checks every value before anything is built
    check_out_dir(args.out)
    scene = resolve_scene(scene_with_up(args.scene, args.up))
    goal = located_goal(scene, args.goal)
    parts = build_episode(settings, scene, seed=args.seed)
    print(
        f"episode: scene {scene.name}, goal {goal.kind} {goal.label()!r}, method {settings.method}, "
        f"VLM {backend_label(parts.backend)}, sliding {'on' if settings.allow_slide else 'off'}",
        file=sys.stderr,
    )
    metadata = {"scene": scene.name, "method": settings.method, "vlm": backend_name(settings),
                "model_setting": parts.backend.model,
                "settings": dataclasses.asdict(settings)}  # what a replay shows as the run's settings
    try:
        result = run_episode(
            parts.env,
            parts.agent,
            parts.backend,
            goal,
            max_steps=settings.max_steps,
            out_dir=args.out,
            seed=args.seed,
            save_images=args.replay_images,
            metadata=metadata,
            on_step=_progress,
        )
    finally:
        parts.close()
    summary = {k: v for k, v in result.to_json().items() if k != "metadata"}
    print(json.dumps(summary, default=str))
    if result.error:
        print(f"error: the episode ended early: {result.error} (records kept in {args.out})", file=sys.stderr)
        return 1
    return 0


def _progress(line: dict) -> None:
    event = line["event"]
    action, outcome = event["executed"], event["outcome"]
    what = "stop" if action["stop"] else f"turn {action['theta']:+.2f} rad, move {action['r']:.2f} m"
    distance = outcome["distance_to_goal_m"]
    print(
        f"step {event['index']:3d}: {what}; "
        f"{'?' if distance is None else f'{distance:.2f}'} m to go"
        f"{' (collided)' if outcome['collided'] else ''}",
        file=sys.stderr,
    )
