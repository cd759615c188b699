"""Time and peak memory of each export of one long run, this tree beside another (the baseline,
e.g. `git archive 887a64f` unpacked), taking turns, one run of each. Not a test:

    PYTHONPATH=$PWD .venv/bin/python -m tests.replay.bench_export RUN BASELINE_TREE

RUN: a 1,000-step run (`vlmnav-app episode --scene family_flat --goal sofa --vlm random
--max-steps 1000 --out RUN`). Each export is its own process under /usr/bin/time, so the peak
resident memory is the export's alone (docs/BENCHMARKS.md)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[2]
# (label, arguments after RUN, output name); the baseline had no --steps, LeRobot or Rerun.
EXPORTS = (
    ("mp4, whole run", [], "run.mp4"),
    ("gif, whole run", [], "run.gif"),
    ("gif, steps 0-399 (the GIF's limit)", ["--steps", "0:400"], "part.gif"),
    ("html, whole run", [], "run.html"),
    ("html, steps 0-399", ["--steps", "0:400"], "part.html"),
    ("lerobot, whole run", ["--format", "lerobot"], "lerobot"),
    ("rrd, whole run", ["--format", "rrd"], "rrd"),
)


def timed_export(tree: Path, run: Path, args: list[str], out: Path) -> tuple[int, float, int, str]:
    """(exit code, seconds, peak RSS in MB, last stderr line) of one export by `tree`'s code."""
    measure = out.parent / (out.name + ".time")
    command = ["/usr/bin/time", "-o", str(measure), "-f", "%e %M", sys.executable, "-m", "vlmnav_app",
               "export", str(run), *args, "--out", str(out)]
    done = subprocess.run(command, cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)},
                          capture_output=True, text=True)
    seconds, kilobytes = measure.read_text().split()[-2:]
    last = (done.stderr.strip().splitlines() or [""])[-1].split("\r")[-1][:160]
    return done.returncode, float(seconds), int(kilobytes) // 1024, last


def main(run: Path, baseline: Path) -> None:
    steps = sum(1 for _ in (run / "steps.jsonl").open()) - 1  # the summary line
    print(f"run {run} ({steps} steps)")
    print("| export | tree | exit | time | time / step | peak RSS | output |")
    print("|---|---|---|---|---|---|---|")
    for label, args, name in EXPORTS:
        for tree_name, tree in (("baseline", baseline), ("this tree", HERE)):
            if tree_name == "baseline" and ("--steps" in args or "--format" in args):
                continue  # not in the baseline
            with tempfile.TemporaryDirectory() as scratch:
                out = Path(scratch) / name
                code, seconds, mb, last = timed_export(tree, run, args, out)
                size = sum(p.stat().st_size for p in out.rglob("*")) if out.is_dir() else \
                    (out.stat().st_size if out.exists() else 0)
                exported = steps if "--steps" not in args else 400
                per_step = f"{1000 * seconds / exported:.0f} ms" if code == 0 else "-"
                print(f"| {label} | {tree_name} | {code} | {seconds:.1f} s | {per_step} | {mb} MB | "
                      f"{size / 1024**2:.1f} MB{'' if code == 0 else ': ' + last} |", flush=True)
                shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main(Path(sys.argv[1]).resolve(), Path(sys.argv[2]).resolve())
