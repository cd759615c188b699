"""Benchmark: episodes in flight against a remote model that answers in a fixed time.

    python -m vlmnav_app.bench.inflight [--latency 1.0]
        [--modes concurrency:64,workers:2+concurrency:32,workers:2]
        [--episodes 64] [--max-steps 5] [--width 512 --height 288]
        [--baseline-code DIR] [--repeat 3] [--no-replay-images]

A loopback fake Gemini server (`testing/fake_vlm.py`, through the real google-genai SDK) answers
every request after `--latency` seconds in the method's format (first valid action, never done),
so every episode runs exactly `--max-steps` steps of two concurrent calls: a step takes at least
one latency, and the latency-bound ideal is (episodes in flight) / latency steps per second.
Each mode runs `vlmnav-app eval` as a child process into a fresh run directory; throughput is
counted at the server (steps = requests / 2, from the first request to the last answer), and
peak memory is the summed RSS of the eval process and its children, sampled every 0.1 s; CPU
per step is the eval's (its workers included) user + system time over its steps, and the fake
server's (this process) beside it. Each row also holds the roofline (`bench/roofline.py`):
c (the eval's CPU a step, all in), the cores, the latency bound N/L, the CPU bound cores/c, which
of them binds, and the achieved rate as a fraction of the smaller (`fraction_of_roofline`).
`--baseline-code DIR` (a `git archive` of another commit) runs every mode with that tree's eval
too, alternating with this tree's, against this tree's fake server: the side-by-side figures of
docs/BENCHMARKS.md; `--repeat N` runs each N times and prints the medians last.
Never a test: the figures depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable


from vlmnav_app.core.cli_args import add_switch
from vlmnav_app.evaluation.generate import GenerateSettings, generate_to_file
from vlmnav_app.evaluation.settings import EvalSettings
from vlmnav_app.testing.fake_vlm import FakeVLMServer
from vlmnav_app.testing.fake_vlm import prompt_following

from .roofline import roofline


def tree_usage(pid: int) -> tuple[int, float]:
    """Summed resident memory (bytes) and CPU time (seconds, user + system, reaped children
    included) of a process and all its descendants (Linux /proc)."""
    rss, cpu = 0, 0
    page, tick = os.sysconf("SC_PAGE_SIZE"), os.sysconf("SC_CLK_TCK")
    for current in _tree(pid):
        try:
            rss += int((Path("/proc") / str(current) / "statm").read_text().split()[1]) * page
            fields = (Path("/proc") / str(current) / "stat").read_text().rsplit(")", 1)[1].split()
            cpu += sum(int(value) for value in fields[11:15])  # utime stime cutime cstime
        except (OSError, IndexError, ValueError):
            pass
    return rss, cpu / tick


def _tree(pid: int) -> list[int]:
    """`pid` and its descendants. Each thread's `children` file names the processes it started:
    reading those is a few files a sample, where a scan of every process's `stat` took ~4 ms of
    this process's CPU, ten times a second, on the two cores the measured eval runs on."""
    if not _HAS_CHILDREN_FILES:
        return _tree_by_scan(pid)
    return _walk(pid, _started_by)


def _tree_by_scan(pid: int) -> list[int]:
    """`pid` and its descendants, from every process's parent in /proc/*/stat."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
                children.setdefault(int(fields[1]), []).append(int(entry.name))
            except (OSError, IndexError, ValueError):
                continue
    return _walk(pid, lambda parent: children.get(parent, []))


def _walk(pid: int, children_of: Callable[[int], list[int]]) -> list[int]:
    found, todo = [], [pid]
    while todo:
        current = todo.pop()
        found.append(current)
        todo += children_of(current)
    return found


def _started_by(pid: int) -> list[int]:
    """The processes the threads of `pid` started (none once it is gone)."""
    try:
        tasks = list((Path("/proc") / str(pid) / "task").iterdir())
    except OSError:
        return []  # ended meanwhile
    children = []
    for task in tasks:
        try:
            children += [int(child) for child in (task / "children").read_text().split()]
        except (OSError, ValueError):
            continue  # that thread ended meanwhile
    return children


# Linux with CONFIG_PROC_CHILDREN (most distributions' kernels) has the files.
_HAS_CHILDREN_FILES = Path(f"/proc/self/task/{threading.get_native_id()}/children").exists()


def cpu_between(samples: list[tuple[float, float]], start: float, end: float) -> float:
    """CPU seconds spent between two moments, from (time, cumulative CPU) samples."""
    def at(moment: float) -> float:
        before = [cpu for when, cpu in samples if when <= moment]
        return before[-1] if before else samples[0][1]
    return at(end) - at(start) if samples else 0.0


class TimedResponder:
    def __init__(self, latency_s: float):
        self.latency_s, self._follow = latency_s, prompt_following
        self.lock = threading.Lock()
        self.first = self.last = None
        self.count = 0
        self.now = self.peak = 0

    def __call__(self, request):
        with self.lock:
            self.count += 1
            self.now += 1
            self.peak = max(self.peak, self.now)
            if self.first is None:
                self.first = time.monotonic()
        time.sleep(self.latency_s)
        with self.lock:
            self.now -= 1
            self.last = time.monotonic()
        return self._follow(request)


def episode_file(folder: Path, episodes: int) -> Path:
    path = folder / "episodes.json"
    per_scene = -(-episodes // 5)
    generate_to_file(GenerateSettings(task="objectnav", per_scene=per_scene, seed=0), path)
    return path


def run_mode(mode: str, args, episodes_path: Path, folder: Path, code: str | None = None) -> dict:
    # A mode is "kind:N" or several joined by "+" ("workers:2+concurrency:32"): episodes at once
    # are threads per process times processes (a worker alone runs one episode at a time).
    parts = dict(part.split(":") for part in mode.split("+"))
    in_flight = int(parts.get("workers", 1)) * int(parts.get("concurrency", 1))
    flags = [item for kind, count in parts.items() for item in (f"--{kind}", count)]
    episodes = args.episodes if "concurrency" in parts else min(args.episodes, args.baseline_episodes)
    responder = TimedResponder(args.latency)
    out = Path(tempfile.mkdtemp(prefix=_folder_name(mode) + "-", dir=folder))
    with FakeVLMServer(responder) as server:
        command = [sys.executable, "-m", "vlmnav_app", "eval", "--task", "objectnav", "--method", "vlmnav",
                   "--vlm", "gemini", "--model", "fake-model", "--base-url", server.url, "--episode-file",
                   str(episodes_path), "--episodes", str(episodes), "--max-steps", str(args.max_steps),
                   "--width", str(args.width), "--height", str(args.height), "--quiet",
                   *flags, *([] if args.replay_images else ["--no-replay-images"]), "--out", str(out)]
        env = dict(os.environ, GEMINI_API_KEY="benchmark-key")
        if code is not None:  # the eval (and its workers) import vlmnav_app from that tree
            env["PYTHONPATH"] = os.pathsep.join([code, *filter(None, [os.environ.get("PYTHONPATH")])])
        started, cpu_before = time.monotonic(), _cpu_seconds()
        # `python -m` puts the working directory first on sys.path: run in the tree it is to import.
        process = subprocess.Popen(command, env=env, cwd=code, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        peak, cpu_samples = 0, []
        while process.poll() is None:
            rss, cpu = tree_usage(process.pid)
            peak = max(peak, rss)
            cpu_samples.append((time.monotonic(), cpu))
            time.sleep(0.1)
        wall = time.monotonic() - started
        eval_cpu, bench_cpu = (after - before for after, before in zip(_cpu_seconds(), cpu_before))
        assert process.stderr is not None  # Popen(stderr=PIPE)
        stderr = process.stderr.read()
    if process.returncode != 0:
        raise SystemExit(f"{mode}: eval failed: {stderr.strip().splitlines()[-1] if stderr.strip() else process.returncode}")
    summary = json.loads((out / "summary.json").read_text())
    steps = responder.count / 2
    window = (responder.last or 0) - (responder.first or 0)
    throughput = steps / window if window > 0 else 0.0
    # The eval's CPU while the model was being asked (its start-up and its records' end left out).
    busy = cpu_between(cpu_samples, responder.first or 0, responder.last or 0)
    ideal = min(in_flight, episodes) / args.latency
    return {"mode": mode, "code": "baseline" if code else "this", "episodes": episodes, "steps": summary["steps"], "requests": responder.count,
            "peak_requests_in_flight": responder.peak, "window_s": round(window, 2), "wall_s": round(wall, 2),
            "steps_per_s": round(throughput, 2), "ideal_steps_per_s": ideal,
            "fraction_of_ideal": round(throughput / ideal, 3), "peak_rss_mb": round(peak / 2**20),
            "eval_cpu_ms_per_step": round(1000 * eval_cpu / max(steps, 1), 1),
            "server_cpu_ms_per_step": round(1000 * bench_cpu / max(steps, 1), 1),
            "window_cpu_cores": round(busy / window, 2) if window > 0 else 0.0,
            "failed": summary["episodes_failed"],
            **roofline(min(in_flight, episodes), args.latency, eval_cpu, steps, throughput).as_row()}


def _cpu_seconds() -> tuple[float, float]:
    """CPU seconds (user + system) of the finished eval processes, and of this one (the fake server)."""
    children, own = resource.getrusage(resource.RUSAGE_CHILDREN), resource.getrusage(resource.RUSAGE_SELF)
    return children.ru_utime + children.ru_stime, own.ru_utime + own.ru_stime


def _folder_name(mode: str) -> str:
    return mode.replace(":", "-").replace("+", "_")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--latency", type=float, default=1.0)
    parser.add_argument("--modes", default="concurrency:64,workers:2")
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--baseline-episodes", type=int, default=8, help="episodes for --workers modes (slow)")
    parser.add_argument("--max-steps", type=int, default=5)
    parser.add_argument("--width", type=int, default=512)
    parser.add_argument("--height", type=int, default=288)
    parser.add_argument("--baseline-code", help="a source tree of another commit to run each mode with too")
    parser.add_argument("--repeat", type=int, default=1)
    add_switch(parser, "replay-images", EvalSettings.replay_images,
               "the evals' replay images (off: what those cost a step)")
    args = parser.parse_args(argv)
    codes = [None] if not args.baseline_code else [str(Path(args.baseline_code).resolve()), None]
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        episodes_path = episode_file(folder, args.episodes)
        print(f"load average before: {os.getloadavg()[0]:.1f}", flush=True)
        for repeat in range(args.repeat):
            for mode in args.modes.split(","):
                # Alternate which code goes first, so that neither always gets the cooler machine.
                for code in codes if repeat % 2 == 0 else codes[::-1]:
                    row = run_mode(mode, args, episodes_path, folder, code)
                    rows.append(row)
                    print(json.dumps({**row, "load_1min": round(os.getloadavg()[0], 1)}), flush=True)
    if args.repeat > 1:
        for mode in args.modes.split(","):
            for code in ("baseline", "this") if args.baseline_code else ("this",):
                runs = [r for r in rows if r["mode"] == mode and r["code"] == code]
                print(json.dumps({"median_of": len(runs), "mode": mode, "code": code,
                                  **{key: statistics.median(r[key] for r in runs)
                                     for key in ("steps_per_s", "fraction_of_ideal", "peak_rss_mb", "wall_s",
                                                 "eval_cpu_ms_per_step", "cpu_ms_per_step", "cpu_bound",
                                                 "latency_bound", "fraction_of_roofline")}}))

if __name__ == "__main__":
    main()
