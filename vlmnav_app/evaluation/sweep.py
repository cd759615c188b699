"""Sweeps: many evaluations (methods x backends x settings) from one small config file.

TOML (read with tomllib) or JSON with the same structure:

    name = "objectnav-methods"
    workers = 2                       # worker processes for each run
    concurrency = 1                   # episodes in flight per worker process (a remote model)
    [defaults]                        # shared by every run (EvalSettings fields or their aliases)
    task = "objectnav"
    vlm = "oracle"
    episodes = 40
    [grid]                            # the product of these lists, one run per combination
    method = ["vlmnav", "wo_nav", "prompt_only", "pivot"]
    slide = [true, false]
    [[runs]]                          # explicit runs, added after the grid
    method = "vlmnav"
    vlm = "random"
    label = "random policy (floor)"
    [plot]                            # optional; a PNG of SR/SPL against this number
    x = "hfov"

Each run writes its own resumable directory DIR/runs/<label>-<fingerprint>/; the sweep writes
DIR/summary.json, DIR/results.md and, for a sweep over a number, DIR/<x>.png.
"""

from __future__ import annotations

import itertools
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import UserError
from .settings import FLAT_FIELDS, EvalSettings
from .plots import plot_sweep
from .runner import evaluate, run_fingerprint
from .store import SUMMARY, RunDirectory
from .tables import details_table, results_table

# Friendlier names accepted in sweep files (the CLI's flag names).
ALIASES = {
    "slide": "allow_slide",
    "hfov": "hfov_deg",
    "success_distance": "success_distance_m",
    "episode-file": "episode_file",
    "episode_file": "episode_file",
    "max-steps": "max_steps",
    "depth-noise": "depth_noise",
}
NUMERIC_AXES = ("hfov_deg", "history", "depth_noise", "success_distance_m", "max_steps", "width")
_SETTING_NAMES = set(FLAT_FIELDS)
_TOP_KEYS = {"name", "workers", "concurrency", "defaults", "grid", "runs", "plot"}


@dataclass(frozen=True)
class SweepRun:
    label: str
    settings: EvalSettings


@dataclass(frozen=True)
class SweepConfig:
    name: str
    runs: tuple[SweepRun, ...]
    workers: int = 1
    concurrency: int = 1
    plot_x: str | None = None
    source: str = field(default="", compare=False)


def _fail(source: str, where: str, problem: str) -> UserError:
    return UserError(f"{source}: {where}: {problem}")


def _settings_dict(source: str, where: str, raw: Any) -> dict[str, Any]:
    if not isinstance(raw, dict):
        raise _fail(source, where, "expected a table of settings")
    out = {}
    for key, value in raw.items():
        name = ALIASES.get(key, key)
        if name == "label":
            out[name] = value
            continue
        if name not in _SETTING_NAMES:
            raise _fail(source, f"{where}.{key}", f"unknown setting (known: {', '.join(sorted(_SETTING_NAMES))})")
        if name == "scenes":
            value = tuple(value) if isinstance(value, list) else (value,)
        out[name] = value
    return out


def parse_sweep(data: Any, source: str) -> SweepConfig:
    if not isinstance(data, dict):
        raise _fail(source, "(file)", "expected a table at the top level")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise _fail(source, unknown[0], f"unknown key (known: {', '.join(sorted(_TOP_KEYS))})")
    defaults = _settings_dict(source, "defaults", data.get("defaults", {}))
    grid_raw = data.get("grid", {})
    if not isinstance(grid_raw, dict):
        raise _fail(source, "grid", "expected a table of lists")
    grid = _settings_dict(source, "grid", grid_raw)
    for key, values in grid.items():
        if not isinstance(values, (list, tuple)) or not values:
            raise _fail(source, f"grid.{key}", "expected a non-empty list of values")
    combos: list[dict[str, Any]] = []
    if grid:
        keys = list(grid)
        combos = [dict(zip(keys, values)) for values in itertools.product(*(grid[k] for k in keys))]
    runs_raw = data.get("runs", [])
    if not isinstance(runs_raw, list):
        raise _fail(source, "runs", "expected a list of tables ([[runs]])")
    combos += [_settings_dict(source, f"runs[{i}]", r) for i, r in enumerate(runs_raw)]
    if not combos:
        combos = [{}] if defaults else []
    if not combos:
        raise _fail(source, "(file)", "no runs: add a [grid] or [[runs]]")
    runs = []
    for index, combo in enumerate(combos):
        merged = {**defaults, **combo}
        label = merged.pop("label", None)
        try:
            settings = EvalSettings.of(**merged)
        except UserError as error:
            raise _fail(source, f"run {index + 1}", str(error)) from None
        except TypeError as error:
            raise _fail(source, f"run {index + 1}", f"bad value ({error})") from None
        runs.append(SweepRun(label=str(label) if label else settings.label(), settings=settings))
    labels = [r.label for r in runs]
    duplicate = next((l for l in labels if labels.count(l) > 1), None)
    if duplicate:
        raise _fail(source, "runs", f"two runs share the label {duplicate!r}; set label = ... on one")
    workers = data.get("workers", 1)
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise _fail(source, "workers", f"expected a positive integer, got {workers!r}")
    concurrency = data.get("concurrency", 1)
    if not isinstance(concurrency, int) or isinstance(concurrency, bool) or concurrency < 1:
        raise _fail(source, "concurrency", f"expected a positive integer, got {concurrency!r}")
    plot = data.get("plot", {})
    raw_x = plot.get("x") if isinstance(plot, dict) else None
    plot_x = ALIASES.get(raw_x, raw_x) if isinstance(raw_x, str) else raw_x
    if plot_x is not None and plot_x not in NUMERIC_AXES:
        raise _fail(source, "plot.x", f"expected one of {', '.join(NUMERIC_AXES)}, got {plot_x!r}")
    return SweepConfig(
        name=str(data.get("name", Path(source).stem)), runs=tuple(runs), workers=workers, concurrency=concurrency,
        plot_x=plot_x, source=source
    )


MAX_SWEEP_BYTES = 1_000_000  # a sweep file is a few lines


def load_sweep(path: str | Path) -> SweepConfig:
    path = Path(path)
    if path.exists() and not path.is_file():  # a directory, or a device that never ends (/dev/zero)
        raise UserError(f"{path}: not a regular file")
    if path.is_file() and path.stat().st_size > MAX_SWEEP_BYTES:
        raise UserError(f"{path}: larger than {MAX_SWEEP_BYTES // 1_000_000} MB (not a sweep file)")
    try:
        raw = path.read_bytes()
    except OSError:
        raise UserError(f"{path}: cannot read the sweep file") from None
    try:
        if path.suffix.lower() == ".json":
            data = json.loads(raw)
        else:
            import tomllib

            data = tomllib.loads(raw.decode("utf-8"))
    except (ValueError, UnicodeDecodeError, RecursionError) as error:
        first_line = str(error).splitlines()[0] if str(error) else error.__class__.__name__
        raise UserError(f"{path}: not valid {'JSON' if path.suffix == '.json' else 'TOML'} ({first_line})") from None
    return parse_sweep(data, str(path))


def slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")[:60] or "run"


def plot_axis(config: SweepConfig) -> str | None:
    """The numeric setting to plot: the configured one, or the only numeric one that varies."""
    if config.plot_x:
        return config.plot_x
    varying = [
        name for name in NUMERIC_AXES if len({r.settings.to_json()[name] for r in config.runs}) > 1
    ]
    return varying[0] if len(varying) == 1 else None


def run_sweep(config: SweepConfig, out_dir: str | Path, *, progress: bool = True, retry_failed: bool = False) -> dict[str, Any]:
    """Run (or resume) every run of the sweep; write the combined summary, table and plot."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results: list[dict[str, Any]] = []
    for index, run in enumerate(config.runs, 1):
        run_dir = out / "runs" / f"{slug(run.label)}-{run_fingerprint(run.settings)[:8]}"
        if progress:
            print(f"[{index}/{len(config.runs)}] {run.label} -> {run_dir}", flush=True)
        result = evaluate(run.settings, run_dir, workers=config.workers, concurrency=config.concurrency, progress=progress,
                          print_table=False, retry_failed=retry_failed)
        results.append({"label": run.label, "dir": str(run_dir.relative_to(out)), "settings": run.settings.to_json(),
                        "summary": result.summary})
    tasks = sorted({r.settings.task for r in config.runs})
    sections = [f"# Sweep {config.name}\n"]
    for task in tasks:
        rows = [(r["label"], r["summary"]) for r in results if r["settings"]["task"] == task]
        sections += [f"## {task}\n", results_table(task, rows), "", details_table(rows), ""]
    markdown = "\n".join(sections)
    combined = {"name": config.name, "source": config.source, "runs": results}
    store = RunDirectory(out)
    store.write_json(SUMMARY, combined)
    (out / "results.md").write_text(markdown + "\n", encoding="utf-8")
    axis = plot_axis(config)
    if axis:
        points = []
        for run, done in zip(config.runs, results):
            x = run.settings.to_json()[axis]
            if x is None:
                continue
            group = f"{run.settings.with_(**{axis: None}).label()}, {run.settings.backend()}"  # legends name the backend
            points.append((group, float(x), done["summary"]))
        if points:
            combined["plot"] = str(plot_sweep(points, axis, out / f"{axis}.png", title=config.name).relative_to(out))
            store.write_json(SUMMARY, combined)
    combined["markdown"] = markdown
    return combined
