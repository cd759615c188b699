"""`vlmnav-app report DIR` on a study's record directory (one with study.json): per participant
and pooled, by condition (blind vs suggest, so anchoring shows), top-1 agreement, Cohen's kappa
and mean angular difference between human and VLM, each with a bootstrap 95% interval and what
weakens it (too few units, undefined resamples: stats.py); on the probes, Fleiss' kappa and
Krippendorff's alpha of the participants, and intra-rater agreement where the protocol repeats
them (`repeat_probes = true`). Decisions and the summary export to CSV and Parquet. Reading
the directory (bounded, damaged files skipped and counted) is records.py.

Human-vs-VLM figures use the block decisions (probes are for human-human agreement only)."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Sequence

from vlmnav_app.csv_cells import write_csv
from vlmnav_app.errors import UserError
from vlmnav_app.terminal import for_terminal

from .records import STUDY_FILE, StudyData, is_study, load_study  # noqa: F401 - the report's entry points
from .stats import (BootstrapSettings, Estimate, agreement, agreement_counts, angle_counts, cohen_kappa, estimate,
                    estimate_counts, fleiss_kappa, kappa_counts, krippendorff_alpha)

CONDITIONS = ("all", "blind", "suggest")
DECISION_COLUMNS = ("participant", "participant_number", "block", "condition", "probe", "item", "episode",
                    "step", "scene", "goal", "vlm_visible_before_choice", "vlm_choice", "human_choice",
                    "agreed", "angle_difference_deg", "time")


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
    """`units`: participants' decision lists (cluster=True) or one participant's decisions.
    The figures are computed from counts that add up over units (stats.Counts): the same
    values and intervals as recomputing them on each resample's pooled rows, much faster."""
    groups = units if cluster else [[row] for row in units]
    pairs = [_pairs(group) for group in groups]
    angles = [[r.get("angle_difference_deg") for r in group] for group in groups]
    labels = sorted({choice for unit in pairs for pair in unit for choice in pair})
    figures = {
        "agreement": estimate_counts(pairs, agreement_counts(), settings),
        "cohen_kappa": estimate_counts(pairs, kappa_counts(labels), settings),
        "mean_angle_deg": estimate_counts(angles, angle_counts(), settings),
    }
    out = {"scope": scope, "condition": condition, "decisions": len(_flat(groups)),
           "participants": len(units) if cluster else 1}
    for name, value in figures.items():
        out.update(value.as_row(name))
    return out


def probe_answers(data: StudyData) -> dict[int, dict[str, list[int]]]:
    """probe -> participant -> that participant's answers to it, in the order given."""
    answers: dict[int, dict[str, list[int]]] = {}
    for r in data.decisions:
        if r.get("block") == "probe" and r.get("probe") is not None and r.get("human_choice") is not None:
            answers.setdefault(r["probe"], {}).setdefault(r["participant"], []).append(r["human_choice"])
    return answers


def probe_agreement(data: StudyData, settings: BootstrapSettings = BootstrapSettings()) -> Estimate:
    """Fleiss' kappa of the participants' choices on the probes (each probe once per participant:
    a participant's first answer to it)."""
    return estimate(_first_answers(data), fleiss_kappa, settings)


def _first_answers(data: StudyData) -> list[list[int]]:
    return [[given[0] for given in by_code.values()] for _, by_code in sorted(probe_answers(data).items())]


@dataclass(frozen=True)
class ProbeFigures:
    fleiss: Estimate
    alpha: Estimate  # Krippendorff's alpha, nominal, on the same first answers
    repeats: int  # (participant, probe) pairs answered twice or more
    intra_agreement: Estimate  # share of repeated probes answered the same both times
    intra_kappa: Estimate  # Cohen's kappa of first against second answers


def probe_figures(data: StudyData, settings: BootstrapSettings = BootstrapSettings()) -> ProbeFigures:
    """Human-human figures on the probes. Intra-rater figures pool every participant's
    (first, second) answer pairs and resample whole participants."""
    first = _first_answers(data)
    repeated: dict[str, list[tuple[int, int]]] = {}
    for by_code in probe_answers(data).values():
        for code, given in by_code.items():
            if len(given) >= 2:
                repeated.setdefault(code, []).append((given[0], given[1]))
    people = [pairs for _, pairs in sorted(repeated.items())]
    pooled = lambda units: [pair for unit in units for pair in unit]  # noqa: E731
    return ProbeFigures(
        fleiss=estimate(first, fleiss_kappa, settings), alpha=estimate(first, krippendorff_alpha, settings),
        repeats=sum(map(len, people)),
        intra_agreement=estimate(people, lambda units: agreement(pooled(units)), settings),
        intra_kappa=estimate(people, lambda units: cohen_kappa(pooled(units)), settings))


def summary_table(rows: list[dict], probes: ProbeFigures) -> list[dict]:
    """The statistics as rows: the human-vs-VLM rows, then the probes' human-human row."""
    probe_row = {"scope": "probes", "condition": "blind", "decisions": None, "participants": None,
                 **probes.fleiss.as_row("fleiss_kappa"), **probes.alpha.as_row("krippendorff_alpha"),
                 "probes": probes.fleiss.n}
    out = rows + [probe_row]
    if probes.repeats:
        out.append({"scope": "probes-repeated", "condition": "blind", "decisions": probes.repeats,
                    "participants": probes.intra_agreement.n, **probes.intra_agreement.as_row("intra_agreement"),
                    **probes.intra_kappa.as_row("intra_kappa")})
    return out


def format_report(data: StudyData, rows: list[dict], probes: ProbeFigures, extra_lines: Sequence[str] = (),
                  extra_notes: Sequence[str] = ()) -> str:
    """The printed report. Outside text (the title, participant codes) is escaped for the
    terminal; a figure whose interval has a caveat is marked "!" and the caveat follows."""
    title = for_terminal(data.study.get("title", "?"))[:200]
    damaged = f", {data.bad_lines} damaged line(s) or file(s) skipped" if data.bad_lines else ""
    episodes = f", {len(data.episodes)} episode line(s)" if data.episodes else ""
    lines = [f"study {title!r}: {len(data.participants)} participant(s), {len(data.decisions)} decision(s)"
             f"{episodes}{damaged}"]
    if data.skipped_folders:
        lines.append(f"({data.skipped_folders} participant folder(s) past the limit not read)")
    header = (f"{'scope':<16} {'condition':<8} {'n':>4}  {'agreement [95% CI]':<24} {'kappa [95% CI]':<26} "
              f"{'angle deg [95% CI]':<26}")
    lines += ["", header, "-" * len(header)]
    notes: list[str] = []
    for r in rows:
        scope = for_terminal(r["scope"])[:16]
        cells = [_ci(r, name, notes, f"{scope}/{r['condition']}", digits)
                 for name, digits in (("agreement", 2), ("cohen_kappa", 2), ("mean_angle_deg", 1))]
        lines.append(f"{scope:<16} {r['condition']:<8} {r['decisions']:>4}  {cells[0]:<24} {cells[1]:<26} "
                     f"{cells[2]:<26}".rstrip())
    fleiss = _estimate(probes.fleiss, notes, "probes fleiss_kappa")
    alpha = _estimate(probes.alpha, notes, "probes krippendorff_alpha")
    lines += ["", "probes, human-human (first answers):",
              f"  Fleiss' kappa over {probes.fleiss.n} probe(s): {fleiss}", f"  Krippendorff's alpha (nominal): {alpha}"]
    if probes.repeats:
        same = _estimate(probes.intra_agreement, notes, "probes-repeated intra_agreement")
        kappa = _estimate(probes.intra_kappa, notes, "probes-repeated intra_kappa")
        lines += [f"probes answered twice ({probes.repeats} pair(s), {probes.intra_agreement.n} participant(s)), "
                  "intra-rater:", f"  same answer: {same}", f"  Cohen's kappa, first vs second: {kappa}"]
    lines += list(extra_lines)  # the episode blocks' human baseline (baseline_report.py)
    notes += list(extra_notes)
    if notes:
        lines += ["", "! caveats (95% percentile bootstrap intervals):", *notes]
    return "\n".join(lines)


def _ci(row: dict, name: str, notes: list[str], where: str, digits: int = 2) -> str:
    flags = row.get(f"{name}_flags")
    if flags:
        notes.append(f"  {where} {name}: {flags}")
    return _interval(row[name], row[f"{name}_low"], row[f"{name}_high"], digits) + (" !" if flags else "")


def _estimate(figure: Estimate, notes: list[str], where: str) -> str:
    if figure.flags:
        notes.append(f"  {where}: {'; '.join(figure.flags)}")
    return _interval(figure.value, figure.low, figure.high) + (" !" if figure.flags else "")


def _interval(value, low, high, digits: int = 2) -> str:
    if value is None:
        return "n/a"
    text = f"{value:.{digits}f}"
    return text + (f" [{low:.{digits}f}, {high:.{digits}f}]" if low is not None else " [n/a]")


def decision_table(data: StudyData) -> list[dict]:
    """One row per decision. `episode` counts each participant's episodes from 1 in the order
    they were played (the console's own counter does not start at 1 for a participant: the
    session loads its first scene before the code is entered); `time` is ISO 8601, UTC."""
    table: list[dict] = []
    episodes: dict[tuple, dict] = {}  # (number, code) -> {(session, episode): its number}
    for r in data.decisions:
        row = {column: r.get(column) for column in DECISION_COLUMNS}
        goal = r.get("goal") or {}
        row["goal"] = goal.get("text") or goal.get("category") if isinstance(goal, dict) else str(goal)
        seen = episodes.setdefault((r.get("participant_number"), r["participant"]), {})
        row["episode"] = seen.setdefault((r.get("session"), r.get("episode")), len(seen) + 1)
        row["time"] = iso_time(r.get("time"))
        table.append(row)
    return table


def iso_time(epoch: float | None) -> str | None:
    """Seconds since the epoch -> "2026-12-22T03:08:08.123+00:00"."""
    if epoch is None:
        return None
    return datetime.fromtimestamp(epoch, timezone.utc).isoformat(timespec="milliseconds")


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
