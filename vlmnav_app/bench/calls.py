"""Measure VLM calls and image bytes per step for each method, from the runner's own records.

    python -m vlmnav_app.bench.calls [--scenes compact_flat,family_flat] [--steps 8]
        [--resolutions 512x288,1920x1080] [--max-sides 1024,0]

Every call goes through the real google-genai SDK to a loopback fake Gemini server that answers
in the method's format (first valid action, never done, first k PIVOT labels), so the bytes
counted are the JPEGs the SDK actually sent. Prints one Markdown table row per configuration.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

from vlmnav_app.core.build import build_agent, build_env
from vlmnav_app.core.settings import EpisodeSettings
from vlmnav_app.plugins import METHODS
from vlmnav_app.runner.episode import run_episode
from vlmnav_app.runner.records import read_steps
from vlmnav_app.scenes import catalog
from vlmnav_app.scenes.goals import located_goal
from vlmnav_app.vlm.gemini import GeminiBackend, GeminiSettings
from vlmnav_app.vlm.images import JpegSettings
from vlmnav_app.vlm.retry import RetryPolicy
from vlmnav_app.testing.fake_vlm import FakeVLMServer, prompt_following


def measure(scenes, steps, width, height, max_side, methods=METHODS.names()):
    rows = {m: [] for m in methods}
    with FakeVLMServer(responder=prompt_following) as server, tempfile.TemporaryDirectory() as tmp:
        settings = GeminiSettings(base_url=server.url, jpeg=JpegSettings(max_side=max_side), retry=RetryPolicy(max_attempts=1))
        backend = GeminiBackend(settings, api_key="benchmark-key")
        for scene_name in scenes:
            env = build_env(catalog.load_named(scene_name), EpisodeSettings(width=width, height=height))
            for method in methods:
                agent = build_agent(EpisodeSettings(method=method), backend, seed=0)
                out = Path(tmp) / f"{scene_name}-{method}-{width}-{max_side}"
                run_episode(env, agent, backend, located_goal(env.scene, "bed"), max_steps=steps, out_dir=out, save_images=False)
                rows[method] += read_steps(out / "steps.jsonl")
            env.close()
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", default="compact_flat,family_flat")
    parser.add_argument("--steps", type=int, default=8)
    parser.add_argument("--resolutions", default="512x288,1920x1080")
    parser.add_argument("--max-sides", default="1024,0")
    args = parser.parse_args(argv)
    print("| camera | max side | method | steps | VLM calls / step | images / step | KB / image (median) | KB / step (median) |")
    print("|---|---|---|---|---|---|---|---|")
    max_sides = [int(v) for v in args.max_sides.split(",")]
    for resolution in args.resolutions.split(","):
        width, height = (int(v) for v in resolution.split("x"))
        for max_side in max_sides:
            if max_side == 0 and any(side >= max(width, height) for side in max_sides if side):
                continue  # no downscaling happens: the same bytes as the row above
            rows = measure(args.scenes.split(","), args.steps, width, height, max_side)
            for method, lines in rows.items():
                usage = [line["event"]["usage"] for line in lines]
                calls = statistics.mean(u["vlm_calls"] for u in usage)
                images = statistics.mean(u["images_sent"] for u in usage)
                per_step = statistics.median(u["image_bytes"] for u in usage) / 1000
                per_image = statistics.median(
                    image["nbytes"] for line in lines for call in line["record"]["calls"] for image in call["images"]
                ) / 1000
                side = "full" if max_side == 0 else str(max_side)
                print(f"| {width}x{height} | {side} | {method} | {len(lines)} | {calls:.1f} | {images:.1f} | {per_image:.0f} | {per_step:.0f} |", flush=True)


if __name__ == "__main__":
    main()
