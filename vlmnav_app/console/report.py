"""`vlmnav-app report DIR`: summarise a console recording, optionally export one flat row per
decision (CSV or JSONL, chosen by the file's extension; columns in EXPORT_COLUMNS and
docs/CONSOLE.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

from vlmnav_app.core.recorder import DECISIONS_FILE, EPISODES_FILE, IMAGES_DIR, decision_is_well_formed, read_jsonl
from vlmnav_app.csv_cells import write_csv
from vlmnav_app.errors import UserError
from vlmnav_app.jsonl import dumps_line
from vlmnav_app.terminal import for_terminal

from vlmnav_app.web.agreement import AgreementTally, choice_theta

# One row per decision. Angles in degrees; distances in metres; null / empty when unknown.
EXPORT_COLUMNS = (
    "session",
    "episode",
    "step",
    "scene",
    "method",
    "backend",
    "model",
    "mode",
    "goal_kind",
    "goal_text",
    "x",
    "y",
    "yaw_deg",
    "candidates",
    "vlm_choice",
    "human_choice",
    "agreed",
    "vlm_theta_deg",
    "human_theta_deg",
    "angle_difference_deg",
    "collided",
    "distance_to_goal_before",
    "distance_to_goal_after",
    "latency_s",
    "input_tokens",
    "output_tokens",
    "annotated_image",
    "raw_image",
)


@dataclass
class Recording:
    directory: Path
    decisions: list[dict[str, Any]]
    episodes: list[dict[str, Any]]
    skipped_lines: int = 0


def load_recording(directory: Path | str) -> Recording:
    directory = Path(directory)
    if not directory.is_dir():
        raise UserError(f"{directory}: not a directory")
    decisions_path = directory / DECISIONS_FILE
    # A console in auto mode records no decision (nobody chose against the VLM) but leaves its
    # images/ folder and, after an episode, episodes.jsonl: an empty recording is a recording.
    if not any((directory / name).exists() for name in (DECISIONS_FILE, EPISODES_FILE, IMAGES_DIR)):
        raise UserError(f"{directory}: no {DECISIONS_FILE} here (not a console record directory)")
    decisions, bad_decisions = read_jsonl(decisions_path) if decisions_path.exists() else ([], 0)
    episodes, bad_episodes = read_jsonl(directory / EPISODES_FILE)
    well_formed = [row for row in decisions if decision_is_well_formed(row)]
    bad_decisions += len(decisions) - len(well_formed)
    return Recording(directory, well_formed, episodes, bad_decisions + bad_episodes)


@dataclass
class Summary:
    overall: AgreementTally
    by_scene: dict[str, AgreementTally] = field(default_factory=dict)
    by_goal_kind: dict[str, AgreementTally] = field(default_factory=dict)
    episodes: int = 0
    successes: int = 0


def summarise(recording: Recording) -> Summary:
    summary = Summary(overall=AgreementTally().extend(recording.decisions))
    for decision in recording.decisions:
        scene = str(decision.get("scene", "?"))
        kind = str((decision.get("goal") or {}).get("kind", "?"))
        summary.by_scene.setdefault(scene, AgreementTally()).add(decision)
        summary.by_goal_kind.setdefault(kind, AgreementTally()).add(decision)
    summary.episodes = len(recording.episodes)
    summary.successes = sum(1 for episode in recording.episodes if episode.get("success"))
    return summary


def format_summary(recording: Recording, summary: Summary) -> str:
    # Scene names and goal kinds are the recording's text: escaped for the terminal (terminal.py)
    lines = [f"recording {for_terminal(recording.directory)}: {_count(len(recording.decisions), 'decision')}, "
             f"{_count(summary.episodes, 'episode')} ({summary.successes} successful)"]
    if recording.skipped_lines:
        lines.append(f"({recording.skipped_lines} unreadable or malformed line(s) skipped, e.g. a step cut off by a kill)")
    lines.append("overall: " + summary.overall.summary_line())
    lines += ["", _tally_table("scene", summary.by_scene), "", _tally_table("goal type", summary.by_goal_kind)]
    lines += ["", "confusion (rows: VLM choice, columns: human choice)", _confusion_table(summary.overall)]
    return "\n".join(lines)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _tally_table(title: str, tallies: Mapping[str, AgreementTally]) -> str:
    rows: list[tuple[str, ...]] = [(title, "decisions", "top-1", "mean angle")]
    for name in sorted(tallies):
        tally = tallies[name]
        angle = tally.mean_angle_deg
        rows.append((for_terminal(name), str(tally.decisions), f"{100 * (tally.top1 or 0):.0f}%",
                     "n/a" if angle is None else f"{angle:.1f} deg"))
    return _format_rows(rows)


def _confusion_table(tally: AgreementTally) -> str:
    if not tally.confusion:
        return "(empty)"
    labels = sorted({label for pair in tally.confusion for label in pair}, key=_label_order)
    rows = [("vlm \\ human", *map(for_terminal, labels))]
    for vlm in labels:
        rows.append((for_terminal(vlm), *(str(tally.confusion.get((vlm, human), 0) or ".") for human in labels)))
    return _format_rows(rows)


def _label_order(label: str) -> tuple[int, str]:
    return (0, f"{int(label):04d}") if label.isdigit() else (1, label)


def _format_rows(rows: list[tuple[str, ...]]) -> str:
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(cell.ljust(width) for cell, width in zip(row, widths)).rstrip() for row in rows)


# -- export ----------------------------------------------------------------------------------


def export_rows(decisions: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    return [_flat_row(decision) for decision in decisions]


def _flat_row(decision: Mapping[str, Any]) -> dict[str, Any]:
    goal = decision.get("goal") or {}
    pose = decision.get("pose") or [None, None, None]
    outcome = decision.get("outcome") or {}
    usage = decision.get("usage") or {}
    images = decision.get("images") or {}
    vlm, human = decision.get("vlm_choice"), decision.get("human_choice")
    return {
        "session": decision.get("session"),
        "episode": decision.get("episode"),
        "step": decision.get("step"),
        "scene": decision.get("scene"),
        "method": decision.get("method"),
        "backend": decision.get("backend"),
        "model": decision.get("model_version") or decision.get("model"),
        "mode": decision.get("mode"),
        "goal_kind": goal.get("kind"),
        "goal_text": goal.get("text"),
        "x": pose[0],
        "y": pose[1],
        "yaw_deg": _degrees(pose[2]),
        "candidates": len(decision.get("candidates", ())),
        "vlm_choice": vlm,
        "human_choice": human,
        "agreed": decision.get("agreed", vlm is not None and vlm == human),
        "vlm_theta_deg": _degrees(decision.get("vlm_theta", choice_theta(decision, vlm))),
        "human_theta_deg": _degrees(decision.get("human_theta", choice_theta(decision, human))),
        "angle_difference_deg": decision.get("angle_difference_deg"),
        "collided": outcome.get("collided"),
        "distance_to_goal_before": decision.get("distance_to_goal_before"),
        "distance_to_goal_after": outcome.get("distance_to_goal"),
        "latency_s": decision.get("latency_s"),
        "input_tokens": usage.get("input_tokens"),
        "output_tokens": usage.get("output_tokens"),
        "annotated_image": images.get("annotated"),
        "raw_image": images.get("raw"),
    }


def _degrees(radians: float | None) -> float | None:
    return None if radians is None else round(math.degrees(float(radians)), 3)


def export(recording: Recording, path: Path | str) -> int:
    """Write one row per decision to `path` (.csv or .jsonl); returns the number of rows."""
    path = Path(path)
    rows = export_rows(recording.decisions)
    suffix = path.suffix.lower()
    try:
        if suffix == ".csv":
            write_csv(path, EXPORT_COLUMNS, rows)  # no cell can be a formula (csv_cells.py)
        elif suffix in (".jsonl", ".ndjson"):
            with open(path, "w", encoding="utf-8") as handle:
                for row in rows:
                    handle.write(dumps_line(row))
        else:
            raise UserError(f"{path}: export format is chosen by extension: use .csv or .jsonl")
    except OSError as error:
        raise UserError(f"cannot write {path}: {error.strerror}") from None
    return len(rows)
