"""The pictures of docs/EXPORT.md: `python -m tests.replay.export_screenshots RUN docs/export`.

Exports RUN's first episode in every format (through the CLI, as a user would), then saves one
decoded frame of each (the GIF's last step, an MP4 frame, the LeRobot dataset's last annotated
frame, the camera image of the .rrd's last step) and a headless Chromium screenshot of the HTML
page opened offline. Needs rerun-sdk and Debian's chromium."""

from __future__ import annotations

import io
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import av
import rerun as rr
from PIL import Image

from vlmnav_app.testing.browser import headless_browser


def export(run: Path, *args: str) -> None:
    subprocess.run([sys.executable, "-m", "vlmnav_app", "export", str(run), *args], check=True,
                   stderr=subprocess.DEVNULL)


def decoded(path: Path) -> list[Image.Image]:
    with av.open(str(path)) as container:
        return [frame.to_image() for frame in container.decode(container.streams.video[0])]


def page_screenshot(page_path: Path, out: Path) -> None:
    with headless_browser() as browser:
        context = browser.new_context(viewport={"width": 1280, "height": 1500})
        context.route("**/*", lambda r: r.continue_() if r.request.url.startswith("file://") else r.abort())
        page = context.new_page()
        page.goto(page_path.as_uri())
        page.frame_locator("#scene3d").locator("canvas").first.wait_for(timeout=60_000)
        time.sleep(10)  # the player draws the apartment, then plays a few steps
        shot = Image.open(io.BytesIO(page.screenshot(full_page=True))).convert("RGB")
    shot.resize((shot.width * 2 // 3, shot.height * 2 // 3), Image.LANCZOS).save(out, optimize=True)


def main(run: Path, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        for suffix in ("gif", "mp4", "html"):
            export(run, "--out", str(work / f"episode.{suffix}"))
        export(run, "--format", "lerobot", "--out", str(work / "lerobot"))
        export(run, "--format", "rrd", "--out", str(work / "rrd"))
        with Image.open(work / "episode.gif") as gif:
            gif.seek(gif.n_frames - 2)
            gif.convert("RGB").save(out / "gif_last_step.png", optimize=True)
        frames = decoded(work / "episode.mp4")
        frames[len(frames) // 2].save(out / "mp4_frame.png", optimize=True)
        key = "observation.images.annotated"
        decoded(work / "lerobot" / f"videos/{key}/chunk-000/file-000.mp4")[-1].save(
            out / "lerobot_annotated_last.png", optimize=True)
        for chunk in rr.chunk.RrdReader(sorted((work / "rrd").glob("*.rrd"))[0]).stream():
            if chunk.entity_path == "/camera":
                row = chunk.to_record_batch().to_pylist()[-1]
                Image.open(io.BytesIO(bytes(row["EncodedImage:blob"][0]))).save(out / "rrd_camera.png", optimize=True)
        page_screenshot(work / "episode.html", out / "html_page.png")
    for path in sorted(out.glob("*.png")):
        print(path, f"{path.stat().st_size / 1024:.0f} KiB")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
