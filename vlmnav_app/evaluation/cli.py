"""`vlmnav-app eval`, `vlmnav-app episodes generate|validate`, `vlmnav-app sweep`."""

from __future__ import annotations

import argparse

from ..defaults import MAX_STEPS
from ..errors import UserError
from .settings import EVAL_EPISODE_DEFAULTS, EXECUTORS, EvalSettings

EVAL_EPILOG = """\
examples:
  vlmnav-app eval --task objectnav --method vlmnav --vlm oracle --workers 2 --out runs/on-vlmnav
  vlmnav-app eval --task objectnav --method vlmnav --vlm oracle --no-slide --navigability footprint --out runs/x
  vlmnav-app eval --task goat --method pivot --vlm random --episodes 2 --out runs/goat-random
  vlmnav-app eval --episode-file objectnav_hm3d_v2/val/val.json.gz --scene-dir data/scene_datasets \
      --method vlmnav --vlm oracle --out runs/hm3d   (habitat's ObjectNav or GOAT-Bench files)

The run directory is resumable: after Ctrl-C, a kill or a crash, run the same command again and
it continues where it stopped (episodes.jsonl is the source of truth). Different settings in the
same --out are refused. See docs/EVALUATION.md.
"""


def _add_eval_arguments(parser: argparse.ArgumentParser) -> None:
    from ..core.cli_args import add_episode_arguments, add_switch

    parser.add_argument("--task", choices=tuple(MAX_STEPS), default="objectnav")
    add_episode_arguments(
        parser, required=("method", "vlm"), text_default="",
        max_steps_help=f"steps per subtask (default {MAX_STEPS['objectnav']} ObjectNav, {MAX_STEPS['goat']} GOAT)",
    )
    parser.add_argument("--episodes", type=int, default=None, metavar="N", help="run the first N episodes of the set")
    parser.add_argument("--scenes", nargs="+", default=(), metavar="NAME_OR_PATH", help="only these scenes' episodes")
    parser.add_argument("--episode-file", default="", metavar="FILE", help="an episode set (default: the bundled one)")
    parser.add_argument("--scene-dir", default="", metavar="DIR",
                        help="read --episode-file as habitat's ObjectNav v1/v2 or GOAT-Bench (.json or .json.gz) "
                        "and find its scene_ids under DIR; converted into DIR_OUT/habitat_episodes.json")
    add_switch(parser, "replay-images", EvalSettings.replay_images,
               "the replay images (DIR/images/, ~60 KB a step; off for large sweeps)")
    parser.add_argument("--random-stop-probability", type=float, default=EVAL_EPISODE_DEFAULTS.random_stop_probability,
                        help="--vlm random only: chance of a 'stop' answer (default %(default)s)")


def _settings_from_args(args: argparse.Namespace):
    from ..core.cli_args import episode_fields_from_args

    fields = episode_fields_from_args(args)
    fields.update(model=args.model, base_url=args.base_url, max_steps=args.max_steps)
    return EvalSettings.of(
        task=args.task,
        episode_file=args.episode_file,
        seed=args.seed,
        random_stop_probability=args.random_stop_probability,
        episodes=args.episodes,
        scenes=tuple(args.scenes),
        replay_images=args.replay_images,
        **fields,
    )


def _eval(args: argparse.Namespace) -> int:
    from .malloc_arenas import limit_malloc_arenas
    from .runner import evaluate

    if args.concurrency > 1:
        limit_malloc_arenas()  # before any episode thread allocates (malloc_arenas.py)
    if args.scene_dir or args.episode_file.endswith(".gz"):
        args.episode_file = _converted_habitat_file(args)

    try:
        result = evaluate(
            _settings_from_args(args), args.out, workers=args.workers, concurrency=args.concurrency,
            progress=not args.quiet, executor=args.executor, address=args.address,
            retry_failed=args.retry_failed,
        )
    except KeyboardInterrupt:
        return 130  # evaluate already said how far it got and how to resume
    print(f"\nsummary: {result.run_dir / 'summary.json'}")
    return 0


def _converted_habitat_file(args: argparse.Namespace) -> str:
    """A habitat episode file becomes the product's own in the run directory (the same file
    for the same input, so the run resumes); eval then reads that like any episode set."""
    import sys

    from .habitat_episodes import convert_for_run

    if not args.episode_file:
        raise UserError("--scene-dir: only with --episode-file (a habitat ObjectNav or GOAT-Bench file)")
    if not args.scene_dir:
        raise UserError(f"--episode-file {args.episode_file}: a habitat episode file needs --scene-dir DIR "
                        "(where its scene_ids are)")
    path, conversion = convert_for_run(args.episode_file, args.scene_dir, args.out)
    count = len(conversion.episode_set.episodes)
    print(f"read {count} {conversion.task} episodes from {args.episode_file} into {path}", file=sys.stderr)
    for note in conversion.notes:
        print(f"note: {note}", file=sys.stderr)
    return str(path)


def _generate(args: argparse.Namespace) -> int:
    from .generate import GenerateSettings, generate_to_file

    settings = GenerateSettings(
        task=args.task,
        per_scene=args.per_scene,
        seed=args.seed,
        min_geodesic_m=args.min_geodesic,
        scenes=tuple(args.scenes),
        name=args.name or "",
    )
    episode_set = generate_to_file(settings, args.out)
    scenes = sorted({e.scene for e in episode_set.episodes})
    print(f"wrote {len(episode_set.episodes)} {settings.task} episodes over {len(scenes)} scenes to {args.out}")
    return 0


def _validate(args: argparse.Namespace) -> int:
    """Every path given is looked at. With several (`episodes validate episodes/*` meets a README
    and an image folder) what is not a .json file is skipped with a note, a bad episode file is
    said on one line and the rest still checked; exit 2 if any failed or none was an episode set.
    One path is that file, whatever its name: its problem is the one-line error."""
    import sys
    from pathlib import Path

    from .episode_io import load_episode_set
    from .generate import check_against_scenes

    if args.scene_dir:
        return _validate_habitat(args)
    checked = failed = 0
    several = len(args.files) > 1
    for path in args.files:
        if several and (Path(path).is_dir() or Path(path).suffix.lower() != ".json"):
            kind = "a directory" if Path(path).is_dir() else "not a .json file"
            print(f"{path}: skipped ({kind}, so not an episode set)")
            continue
        checked += 1
        try:
            episode_set = load_episode_set(path)
            notes = check_against_scenes(episode_set, deep=args.deep)
        except UserError as error:
            if not several:
                raise
            failed += 1
            print(f"error: {error}", file=sys.stderr)
            continue
        count = len(episode_set.episodes)
        print(f"{path}: ok ({count} {episode_set.task} episode{'' if count == 1 else 's'})")
        for note in notes:
            print(f"  note: {note}")
    if not checked:
        raise UserError("none of the given paths is an episode set (.json)")
    if failed:
        print(f"{failed} of {checked} episode files failed", file=sys.stderr)
    return 2 if failed else 0


def _validate_habitat(args: argparse.Namespace) -> int:
    """`episodes validate FILE... --scene-dir DIR [--deep]`: habitat files as eval would read them."""
    import sys

    from .habitat_episodes import read_habitat_episodes
    from .habitat_goals import start_notes

    failed = 0
    for path in args.files:
        try:
            conversion = read_habitat_episodes(path, args.scene_dir)
            deep = start_notes(conversion.episode_set.episodes, conversion.scenes) if args.deep else []
            notes = conversion.notes + deep
        except UserError as error:
            if len(args.files) == 1:
                raise
            failed += 1
            print(f"error: {error}", file=sys.stderr)
            continue
        count = len(conversion.episode_set.episodes)
        print(f"{path}: ok ({count} {conversion.task} episode{'' if count == 1 else 's'}, habitat layout)")
        for note in notes:
            print(f"  note: {note}")
    return 2 if failed else 0


def _sweep(args: argparse.Namespace) -> int:
    from .sweep import load_sweep, run_sweep

    config = load_sweep(args.config)
    if args.workers is not None:
        from dataclasses import replace

        config = replace(config, workers=args.workers)
    combined = run_sweep(config, args.out, progress=not args.quiet, retry_failed=args.retry_failed)
    print(combined["markdown"])
    print(f"summary: {args.out}/summary.json")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "eval",
        help="evaluate a method on ObjectNav or GOAT episodes (resumable)",
        description="Evaluate a method + VLM backend on an episode set; writes DIR/episodes.jsonl, "
        "DIR/steps.jsonl, DIR/summary.json and prints the paper-shaped table.",
        epilog=EVAL_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_eval_arguments(parser)
    parser.add_argument("--workers", type=int, default=1, metavar="N",
                        help="parallel worker processes, for CPU-bound runs (the oracle, random); each builds only its own share of the scenes")
    parser.add_argument("--concurrency", type=int, default=1, metavar="N",
                        help="episodes in flight at once per process, for a remote model (the wait is I/O); with --workers W, "
                        "W x N in all, divided among the workers by the size of their share of the scenes")
    parser.add_argument("--executor", choices=EXECUTORS, default="local",
                        help="where episodes run: this machine (default), or shards on a Ray cluster "
                        "(optional extra: pip install 'vlmnav-app[ray]'); with ray, --workers is the number "
                        "of shards (default: one per scene) and --concurrency the episodes in flight in each")
    parser.add_argument("--address", metavar="HOST:PORT",
                        help="with --executor ray: the cluster to join (default: start a local Ray for this run)")
    parser.add_argument("--retry-failed", action="store_true", help="rerun episodes recorded as failed (errors)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--out", required=True, metavar="DIR", help="run directory (created, or resumed)")
    parser.set_defaults(handler=_eval)

    episodes = subparsers.add_parser(
        "episodes", help="generate or validate episode sets",
        description="Episode sets (format: docs/EVALUATION.md).",
    )
    commands = episodes.add_subparsers(dest="episodes_command", metavar="COMMAND")
    generate = commands.add_parser(
        "generate", help="generate an episode set from scenes, deterministically",
        description="Generate ObjectNav or GOAT episodes from the bundled scenes (or given scene files). "
        "The same arguments always give the same file.",
    )
    generate.add_argument("--task", choices=("objectnav", "goat"), required=True)
    generate.add_argument("--per-scene", type=int, default=None, metavar="N",
                          help="episodes per scene (default 8 ObjectNav, 1 GOAT)")
    generate.add_argument("--seed", type=int, default=0)
    generate.add_argument("--min-geodesic", type=float, default=2.0, metavar="M",
                          help="minimum geodesic distance from the start to the (first) goal")
    generate.add_argument("--scenes", nargs="+", default=(), metavar="NAME_OR_PATH", help="default: all bundled")
    generate.add_argument("--name", default="", help="the set's name (default: the file's stem)")
    generate.add_argument("--out", required=True, metavar="FILE")
    generate.set_defaults(handler=_generate)
    validate = commands.add_parser(
        "validate", help="check episode files (format, scenes, instances)",
        description="Load episode files and check them against the scenes they name.",
    )
    validate.add_argument("files", nargs="+", metavar="FILE")
    validate.add_argument("--deep", action="store_true",
                          help="also rebuild the simulator: start poses navigable, goals reachable")
    validate.add_argument("--scene-dir", default="", metavar="DIR",
                          help="read the files as habitat ObjectNav / GOAT-Bench episodes over scenes in DIR "
                          "(as eval --scene-dir); with --deep, every start the agent cannot stand on is a note")
    validate.set_defaults(handler=_validate)
    episodes.set_defaults(handler=lambda args: episodes.print_help() or 0)

    sweep = subparsers.add_parser(
        "sweep", help="run many evaluations from a config file, one combined table",
        description="Run methods x backends x settings from a TOML or JSON file (format: docs/EVALUATION.md); "
        "writes DIR/results.md, DIR/summary.json and a PNG for sweeps over a number. Resumable.",
    )
    sweep.add_argument("config", metavar="CONFIG")
    sweep.add_argument("--out", required=True, metavar="DIR")
    sweep.add_argument("--workers", type=int, default=None, help="override the file's workers")
    sweep.add_argument("--retry-failed", action="store_true")
    sweep.add_argument("--quiet", action="store_true")
    sweep.set_defaults(handler=_sweep)
