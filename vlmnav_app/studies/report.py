"""`vlmnav-app report DIR` on a study's record directory (one with study.json): per participant
and pooled, by condition (blind vs suggest, so anchoring shows), top-1 agreement, Cohen's kappa
and mean angular difference between human and VLM, each with a bootstrap 95% interval; Fleiss'
kappa of the participants on the probes. Decisions and the summary export to CSV and Parquet.

Human-vs-VLM figures use the block decisions (probes are for human-human agreement only)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from vlmnav_app.console.recording import DECISIONS_FILE, read_jsonl
from vlmnav_app.csv_cells import write_csv
from vlmnav_app.errors import UserError

from .participant import PARTICIPANT_FILE
from .stats import BootstrapSettings, Estimate, agreement, cohen_kappa, estimate, fleiss_kappa, mean_angle

STUDY_FILE = "study.json"
CONDITIONS = ("all", "blind", "suggest")
DECISION_COLUMNS = ("participant", "participant_number", "block", "condition", "probe", "item", "episode",
                    "step", "scene", "goal", "vlm_visible_before_choice", "vlm_choice", "human_choice",
                    "agreed", "angle_difference_deg", "time")


@dataclass
class StudyData:
    directory: Path
    study: dict
    decisions: list[dict]
    participants: list[dict]
    bad_lines: int = 0


def is_study(directory: Path) -> bool:
    return (Path(directory) / STUDY_FILE).is_file()


def load_study(directory: Path) -> StudyData:
    directory = Path(directory)
    try:
        study = json.loads((directory / STUDY_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise UserError(f"{directory / STUDY_FILE}: cannot read the study: {error}") from None
    decisions, participants, bad = [], [], 0
    for folder in sorted(p for p in directory.iterdir() if p.is_dir()):
        if (folder / PARTICIPANT_FILE).is_file():
            try:
                participants.append(json.loads((folder / PARTICIPANT_FILE).read_text(encoding="utf-8")))
            except ValueError:
                bad += 1
        if (folder / DECISIONS_FILE).is_file():
            rows, damaged = read_jsonl(folder / DECISIONS_FILE)
            decisions.extend(r for r in rows if "participant" in r)
            bad += damaged
    return StudyData(directory, study, decisions, participants, bad)


def _pairs(rows) -> list[tuple[int, int]]:
    return [(r["human_choice"], r["vlm_choice"]) for r in rows
            if r.get("human_choice") is not None and r.get("vlm_choice") is not None]


def _flat(groups) -> list:
    return [row for group in groups for row in group]


def summarise(data: StudyData, settings: BootstrapSettings = BootstrapSettings()) -> list[dict]:
    """One row per (scope, condition): scope "pooled" or a participant code."""
    blocks = [r for r in data.decisions if r.get("block") != "probe"]
    codes = sorted({r["participant"] for r in blocks})
    rows = []
    for condition in CONDITIONS:
        chosen = [r for r in blocks if condition == "all" or r.get("condition") == condition]
        by_participant = [[r for r in chosen if r["participant"] == code] for code in codes]
        by_participant = [group for group in by_participant if group]
        rows.append(_row("pooled", condition, by_participant, cluster=True, settings=settings))
        for group in by_participant:
            rows.append(_row(group[0]["participant"], condition, group, cluster=False, settings=settings))
    return rows


def _row(scope: str, condition: str, units: list, cluster: bool, settings: BootstrapSettings) -> dict:
    """`units`: participants' decision lists (cluster=True) or one participant's decisions."""
    rows_of = _flat if cluster else list
    figures = {
        "agreement": estimate(units, lambda u: agreement(_pairs(rows_of(u))), settings),
        "cohen_kappa": estimate(units, lambda u: cohen_kappa(_pairs(rows_of(u))), settings),
        "mean_angle_deg": estimate(units, lambda u: mean_angle([r.get("angle_difference_deg") for r in rows_of(u)]),
                                   settings),
    }
    out = {"scope": scope, "condition": condition, "decisions": len(rows_of(units)),
           "participants": len(units) if cluster else 1}
    for name, value in figures.items():
        out.update(value.as_row(name))
    return out


def probe_agreement(data: StudyData, settings: BootstrapSettings = BootstrapSettings()) -> Estimate:
    """Fleiss' kappa of the participants' choices on the probes (each probe once per participant:
    a participant's first answer to it)."""
    answers: dict[int, dict[str, int]] = {}
    for r in data.decisions:
        if r.get("block") == "probe" and r.get("probe") is not None and r.get("human_choice") is not None:
            answers.setdefault(r["probe"], {}).setdefault(r["participant"], r["human_choice"])
    subjects = [list(by_code.values()) for _, by_code in sorted(answers.items())]
    return estimate(subjects, fleiss_kappa, settings)


def format_report(data: StudyData, rows: list[dict], fleiss: Estimate) -> str:
    lines = [f"study {data.study.get('title', '?')!r}: {len(data.participants)} participant(s), "
             f"{len(data.decisions)} decision(s)" + (f", {data.bad_lines} damaged line(s) skipped" if data.bad_lines else "")]
    header = f"{'scope':<16} {'condition':<8} {'n':>4}  {'agreement [95% CI]':<22} {'kappa [95% CI]':<24} {'angle deg [95% CI]':<24}"
    lines += ["", header, "-" * len(header)]
    for r in rows:
        lines.append(f"{r['scope'][:16]:<16} {r['condition']:<8} {r['decisions']:>4}  "
                     f"{_ci(r, 'agreement'):<22} {_ci(r, 'cohen_kappa'):<24} {_ci(r, 'mean_angle_deg', 1):<24}")
    lines += ["", f"probes, human-human (Fleiss' kappa over {fleiss.n} probe(s)): "
              f"{_interval(fleiss.value, fleiss.low, fleiss.high)}"]
    return "\n".join(lines)


def _ci(row: dict, name: str, digits: int = 2) -> str:
    return _interval(row[name], row[f"{name}_low"], row[f"{name}_high"], digits)


def _interval(value, low, high, digits: int = 2) -> str:
    if value is None:
        return "n/a"
    text = f"{value:.{digits}f}"
    return text + (f" [{low:.{digits}f}, {high:.{digits}f}]" if low is not None else " [n/a]")


def decision_table(data: StudyData) -> list[dict]:
    table = []
    for r in data.decisions:
        row = {column: r.get(column) for column in DECISION_COLUMNS}
        goal = r.get("goal") or {}
        row["goal"] = goal.get("text") or goal.get("category") if isinstance(goal, dict) else str(goal)
        table.append(row)
    return table


def write_table(rows: list[dict], path: Path) -> None:
    """CSV or Parquet by the file's suffix."""
    path = Path(path)
    columns = list(dict.fromkeys(key for row in rows for key in row)) or list(DECISION_COLUMNS)
    rows = [{c: row.get(c) for c in columns} for row in rows]
    if path.suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist(rows) if rows else pa.table({c: pa.array([], pa.null()) for c in columns})
        pq.write_table(table, path)
    elif path.suffix == ".csv":
        write_csv(path, columns, rows)  # no cell can be a formula (csv_cells.py)
    else:
        raise UserError(f"{path}: write .csv or .parquet")


def summary_path(path: Path) -> Path:
    path = Path(path)
    return path.with_name(f"{path.stem}.summary{path.suffix}")
