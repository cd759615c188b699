"""The report's human baseline (episode blocks, baseline.py): human SR, SPL and mean steps per block
and pooled, and with `--against EVAL_RUN_DIR` the model's on the same episode ids beside them.

- One result per (participant, episode of their run): the last `episodes.jsonl` line of that item
  whose outcome is a result (success, stopped, budget); "abandoned" lines (a session closed
  mid-episode, later resumed) are not results. The numbers are the core's measures as recorded
  (`success`, `spl`, `steps`): nothing is recomputed here.
- Per block and pooled: the mean over the episodes played, with a 95% percentile bootstrap
  that resamples whole participants (one person's episodes are not independent), stats.py's
  `estimate` with its caveat flags.
- `--against DIR` (an eval run: its `episodes.jsonl`): units are the episode ids present in both
  (study episodes named by an eval episode file, and eval lines). Per id the human value is the
  mean over the participants who played it; the paired difference human - model is bootstrapped
  by resampling episode ids (the same draws for both sides). How many ids were paired and how
  many were left out (played but not in the run; in the run but not played; inline episodes,
  which have no id) is said.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

from vlmnav_app.core.recorder import read_jsonl
from vlmnav_app.errors import UserError
from vlmnav_app.terminal import for_terminal

from .baseline import FINISHED
from .records import StudyData
from .stats import BootstrapSettings, Estimate, estimate

FIGURES = (("success", "SR", 2), ("spl", "SPL", 3), ("steps", "steps", 1))
EVAL_EPISODES = "episodes.jsonl"
LEGACY_EPISODE_SCHEMA = "vlmnav-console-episode/1"
EPISODE_COLUMNS = ("participant", "participant_number", "block", "item", "eval_episode_id", "scene", "goal", "outcome",
                   "success", "spl", "steps", "path_length_m", "shortest_path_m", "teleop_moves", "stopped",
                   "max_steps")


def results(data: StudyData) -> list[dict]:
    """One result per (participant, item), in the order read (participant folders, then lines)."""
    last: dict[tuple, dict] = {}
    for row in data.episodes:
        if row.get("outcome") in FINISHED:
            last[(row.get("participant_number"), row["participant"], row["item"])] = row
    return list(last.values())


def value_of(row: dict, name: str) -> float:
    if name == "success":
        return 1.0 if row.get("success") else 0.0
    return float(row[name])


def _mean(values: list[float]) -> float | None:
    return math.fsum(values) / len(values) if values else None


def _units_mean(units: list[list[dict]], name: str) -> float | None:
    """Figure `name` over every row of the (resampled) participants' `units`."""
    return _mean([value_of(r, name) for u in units for r in u])


def summarise_baseline(data: StudyData, settings: BootstrapSettings = BootstrapSettings()) -> list[dict]:
    """Rows: each episode block, then "pooled" (every episode block), resampling participants."""
    rows = results(data)
    if not rows:
        return []
    blocks = list(dict.fromkeys(r["block"] for r in rows))
    out = []
    for scope, chosen in [(b, [r for r in rows if r["block"] == b]) for b in blocks] + [("pooled", rows)]:
        people = list(dict.fromkeys((r.get("participant_number"), r["participant"]) for r in chosen))
        units = [[r for r in chosen if (r.get("participant_number"), r["participant"]) == p] for p in people]
        line = {"scope": scope, "kind": "human", "episodes": len(chosen), "participants": len(units)}
        for name, _, _ in FIGURES:
            line.update(estimate(units, functools.partial(_units_mean, name=name), settings).as_row(name))
        out.append(line)
    return out


# -- against an eval run ----------------------------------------------------------------------------


def load_eval_run(directory: Path) -> dict[str, dict]:
    """episode id -> its eval record (the last line per id: a resumed or retried run's)."""
    path = Path(directory) / EVAL_EPISODES
    if not path.is_file():
        raise UserError(f"--against {directory}: no {EVAL_EPISODES} (give an `eval` run's directory)")
    lines, _ = read_jsonl(path)
    records = {}
    for line in lines:
        episode_id = line.get("episode_id")
        if isinstance(episode_id, str) and all(_number(line.get(k)) for k in ("success", "spl", "steps")):
            records[episode_id] = line
    if not records:
        raise UserError(f"--against {directory}: {EVAL_EPISODES} holds no episode results")
    return records


def eval_episode_id(row: dict) -> str | None:
    """The eval episode a human result played. A study line of the older console layout kept it
    as "episode_id" (before the run format took that name for its own ids)."""
    if "eval_episode_id" in row:
        return row["eval_episode_id"]
    return row.get("episode_id") if row.get("schema") == LEGACY_EPISODE_SCHEMA else None


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class Paired:
    source: str
    paired: tuple[str, ...]  # episode ids in both
    human_only: tuple[str, ...]  # played in the study, not in the eval run
    eval_only: int  # eval episodes nobody played
    inline: int  # results of inline episodes (no eval id): never paired
    figures: dict  # name -> {"human": Estimate, "model": Estimate, "difference": Estimate}

    def rows(self) -> list[dict]:
        out = []
        for name, _, _ in FIGURES:
            f = self.figures[name]
            out.append({"scope": "paired", "kind": name, "episodes": len(self.paired), "against": self.source,
                        "left_out_human_only": len(self.human_only), "left_out_eval_only": self.eval_only,
                        "left_out_inline": self.inline, **f["human"].as_row("human"),
                        **f["model"].as_row("model"), **f["difference"].as_row("difference")})
        return out


def paired_figures(data: StudyData, run: dict[str, dict], source: str,
                   settings: BootstrapSettings = BootstrapSettings()) -> Paired:
    rows = results(data)
    by_id: dict[str, list[dict]] = {}
    for r in rows:
        if episode_id := eval_episode_id(r):
            by_id.setdefault(episode_id, []).append(r)
    paired = tuple(i for i in by_id if i in run)
    figures = {}
    for name, _, _ in FIGURES:
        units = [(_mean([value_of(r, name) for r in by_id[i]]), float(run[i][name])) for i in paired]
        figures[name] = {
            "human": estimate(units, lambda us: _mean([h for h, _ in us]), settings),
            "model": estimate(units, lambda us: _mean([m for _, m in us]), settings),
            "difference": estimate(units, lambda us: _mean([h - m for h, m in us]), settings),
        }
    return Paired(source, paired, tuple(i for i in by_id if i not in run), sum(1 for i in run if i not in by_id),
                  sum(1 for r in rows if not eval_episode_id(r)), figures)


# -- printing and export --------------------------------------------------------------------------


def format_baseline(rows: list[dict], paired: Paired | None, notes: list[str]) -> list[str]:
    """The report's lines for the episode blocks (caveats appended to `notes`)."""
    if not rows:
        return []
    lines = ["", "human baseline (episode blocks; 95% bootstrap over participants):",
             f"{'scope':<16} {'episodes':>8} {'people':>6}  {'SR [95% CI]':<22} {'SPL [95% CI]':<25} "
             "steps [95% CI]"]
    for r in rows:
        scope = for_terminal(r["scope"])[:16]
        cells = []
        for name, label, digits in FIGURES:
            flags = r.get(f"{name}_flags")
            if flags:
                notes.append(f"  baseline {scope} {label}: {flags}")
            cells.append(_interval(r[name], r[f"{name}_low"], r[f"{name}_high"], digits) + (" !" if flags else ""))
        lines.append(f"{scope:<16} {r['episodes']:>8} {r['participants']:>6}  {cells[0]:<22} {cells[1]:<25} "
                     f"{cells[2]:<22}".rstrip())
    if paired is not None:
        left = (f"left out: {len(paired.human_only)} played but not in the run, {paired.eval_only} in the run but "
                f"not played, {paired.inline} inline result(s) without an episode id")
        lines += ["", f"against {for_terminal(paired.source)[:200]}: paired on {len(paired.paired)} episode id(s); "
                  f"{left}; 95% paired bootstrap over episode ids:",
                  f"{'figure':<8} {'human [95% CI]':<25} {'model [95% CI]':<25} human - model [95% CI]"]
        for name, label, digits in FIGURES:
            cells = []
            for side in ("human", "model", "difference"):
                figure: Estimate = paired.figures[name][side]
                if figure.flags:
                    notes.append(f"  paired {label} {side}: {'; '.join(figure.flags)}")
                cells.append(_interval(figure.value, figure.low, figure.high, digits) + (" !" if figure.flags else ""))
            lines.append(f"{label:<8} {cells[0]:<25} {cells[1]:<25} {cells[2]:<26}".rstrip())
    return lines


def _interval(value, low, high, digits: int) -> str:
    if value is None:
        return "n/a"
    text = f"{value:.{digits}f}"
    return text + (f" [{low:.{digits}f}, {high:.{digits}f}]" if low is not None else " [n/a]")


def episode_table(data: StudyData, run: dict[str, dict] | None = None) -> list[dict]:
    """One row per human result (the export); with an eval run, its figures on the same id."""
    table = []
    for r in results(data):
        row = {column: r.get(column) for column in EPISODE_COLUMNS}
        row["eval_episode_id"] = eval_episode_id(r)
        goal = r.get("goal") or {}
        row["goal"] = (goal.get("text") or goal.get("category")) if isinstance(goal, dict) else str(goal)
        row["success"] = value_of(r, "success")
        if run is not None:
            model = run.get(eval_episode_id(r) or "")
            for name, _, _ in FIGURES:
                row[f"model_{name}"] = float(model[name]) if model is not None else None
        table.append(row)
    return table


def baseline_path(path: Path, part: str) -> Path:
    path = Path(path)
    return path.with_name(f"{path.stem}.{part}{path.suffix}")
