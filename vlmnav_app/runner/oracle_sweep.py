"""Oracle episodes over every bundled scene and ObjectNav category: a check of the pipeline.

    python -m vlmnav_app.runner.oracle_sweep [--method vlmnav] [--seeds 0] [--max-steps 40]

The oracle is privileged (it reads geodesic distances), so the success rate says how often the
proposer's arrows, the parser, the stop rule and the simulator let a perfect chooser succeed -
never how well a VLM does.
"""

from __future__ import annotations

import argparse
import time

from ..core.build import build_agent, build_backend, build_env
from ..core.settings import EpisodeSettings
from ..defaults import MAX_STEPS_OBJECTNAV
from ..plugins import METHODS
from ..scenes import catalog
from ..scenes.goals import located_goal
from ..scenes.schema import OBJECTNAV_CATEGORIES
from .episode import run_episode


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--method", default=METHODS.names()[0], choices=METHODS.names())
    parser.add_argument("--seeds", default="0", help="comma-separated")
    parser.add_argument("--max-steps", type=int, default=MAX_STEPS_OBJECTNAV)
    args = parser.parse_args(argv)
    settings = EpisodeSettings(method=args.method, vlm="oracle", max_steps=args.max_steps)
    results = []
    for name in catalog.list_scenes():
        scene = catalog.load_named(name)
        env = build_env(scene, settings)
        for category in OBJECTNAV_CATEGORIES:
            if not any(obj.category == category for obj in scene.objects):
                continue
            for seed in (int(s) for s in args.seeds.split(",")):
                backend = build_backend(settings, seed)
                started = time.monotonic()
                result = run_episode(env, build_agent(settings, backend, seed), backend, located_goal(scene, category),
                                     max_steps=args.max_steps, seed=seed)
                results.append(result)
                print(f"{name:16s} {category:7s} seed {seed}: {'success' if result.success else result.end_reason:9s} "
                      f"steps {result.steps:2d}  SPL {result.spl:.2f}  l {result.shortest_path_m:4.1f} m  "
                      f"final {result.final_distance_m:4.2f} m  {time.monotonic() - started:4.1f} s", flush=True)
        env.close()
    wins = sum(r.success for r in results)
    spl = sum(r.spl for r in results) / len(results)
    print(f"{args.method} + oracle (privileged, not a VLM): {wins}/{len(results)} succeed "
          f"({wins / len(results):.0%}), mean SPL {spl:.3f}")


if __name__ == "__main__":
    main()
