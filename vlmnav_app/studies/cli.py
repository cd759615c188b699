"""`vlmnav-app report DIR` for a study directory (wired in console/cli.py)."""

from __future__ import annotations

from pathlib import Path

from vlmnav_app.errors import UserError

from .baseline_report import (baseline_path, episode_table, format_baseline, load_eval_run, paired_figures,
                              summarise_baseline)
from .report import (decision_table, format_report, load_study, probe_figures, summarise, summary_path, summary_table,
                     write_table)


def report_study(directory: Path, csv_path: Path | None = None, parquet_path: Path | None = None,
                 against: Path | None = None) -> int:
    for path, suffix in ((csv_path, ".csv"), (parquet_path, ".parquet")):
        if path is not None and Path(path).suffix != suffix:
            raise UserError(f"{path}: the file name must end in {suffix}")
    run = load_eval_run(against) if against is not None else None
    data = load_study(directory)
    rows = summarise(data)
    probes = probe_figures(data)
    baseline = summarise_baseline(data)
    paired = paired_figures(data, run, str(against)) if run is not None else None
    if against is not None and not baseline:
        raise UserError(f"--against {against}: {directory} has no episode block results to compare")
    notes: list[str] = []
    extra = format_baseline(baseline, paired, notes)
    print(format_report(data, rows, probes, extra_lines=extra, extra_notes=notes))
    summary = summary_table(rows, probes)
    decisions = decision_table(data)
    for path in (csv_path, parquet_path):
        if path is not None:
            write_table(decisions, path)
            write_table(summary, summary_path(path))
            print(f"wrote {len(decisions)} decision(s) to {path} and the statistics to {summary_path(path)}")
            if baseline:
                episodes = episode_table(data, run)
                write_table(episodes, baseline_path(path, "episodes"))
                write_table(baseline + (paired.rows() if paired is not None else []), baseline_path(path, "baseline"))
                print(f"wrote {len(episodes)} episode result(s) to {baseline_path(path, 'episodes')} and the "
                      f"baseline figures to {baseline_path(path, 'baseline')}")
    return 0
