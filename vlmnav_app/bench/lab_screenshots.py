"""Regenerate the teaching lab's screenshots in docs/ (headless Chromium, the oracle, a bundled
scene). The viewport is tall so that the left panel shows a whole tab.

    python -m vlmnav_app.bench.lab_screenshots [OUT_DIR]     # default: docs/

lab_compare.png   Compare after Ask all and Reveal outcomes (privileged)
lab_whatif.png    What if with a narrower FOV and the ray navigability, the flags to copy
lab_explain.png   Explain at the answer stage (Next / Back)
lab_quiz.png      Be the VLM after a pick: the model's choice and every candidate's outcome
"""

from __future__ import annotations

import sys
from pathlib import Path

from .screenshots import _settle, snap, stepped_console

VIEWPORT = (1600, 2800)


def open_lab_tab(page, name: str) -> None:
    page.get_by_role("tab", name=name).click()
    page.wait_for_timeout(300)


def take(out_dir: Path, seed: int = 0, steps: int = 2) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    with stepped_console(seed, steps, VIEWPORT) as (app, page):
        open_lab_tab(page, "Compare")
        page.get_by_role("button", name="Update to the current view").first.click()
        _settle(page, app, 300)
        page.get_by_role("button", name="Ask all (each method's calls to the current backend)").click()
        _settle(page, app, 300)
        page.get_by_role("button", name="Reveal outcomes (privileged)").click()
        written.append(snap(page, app, out_dir / "lab_compare.png"))

        open_lab_tab(page, "What if")
        app.lab.whatif.controls["hfov_deg"].value = 100.0
        app.lab.whatif.controls["navigability"].value = "ray"
        written.append(snap(page, app, out_dir / "lab_whatif.png"))

        open_lab_tab(page, "Explain")
        page.get_by_role("button", name="Update to the current view").last.click()
        _settle(page, app, 300)
        page.get_by_role("button", name="Ask the VLM for this step").click()
        _settle(page, app, 300)
        for _ in range(6):
            page.get_by_role("button", name="Next").click()
            _settle(page, app, 200)
        written.append(snap(page, app, out_dir / "lab_explain.png"))

        open_lab_tab(page, "Be the VLM")
        page.get_by_role("button", name="New round (the current view)").click()
        _settle(page, app, 300)
        round_ = app.lab.quiz.book.current
        worst = min(round_.offered, key=lambda n: (round_.outcome(n).gained_m, n))
        next(b for b in page.get_by_role("button", name=str(worst), exact=True).all()
             if b.is_visible() and b.bounding_box()["x"] < 560).click()  # a plausible mistake (left panel)
        written.append(snap(page, app, out_dir / "lab_quiz.png"))
    return written


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs")
    for path in take(target):
        print(path)
