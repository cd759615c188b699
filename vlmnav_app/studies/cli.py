"""`vlmnav-app report DIR` for a study directory (wired in console/cli.py)."""

from __future__ import annotations

from pathlib import Path

from vlmnav_app.errors import UserError

from .report import (decision_table, format_report, load_study, probe_figures, summarise, summary_path, summary_table,
                     write_table)


def report_study(directory: Path, csv_path: Path | None = None, parquet_path: Path | None = None) -> int:
    for path, suffix in ((csv_path, ".csv"), (parquet_path, ".parquet")):
        if path is not None and Path(path).suffix != suffix:
            raise UserError(f"{path}: the file name must end in {suffix}")
    data = load_study(directory)
    rows = summarise(data)
    probes = probe_figures(data)
    print(format_report(data, rows, probes))
    summary = summary_table(rows, probes)
    decisions = decision_table(data)
    for path in (csv_path, parquet_path):
        if path is not None:
            write_table(decisions, path)
            write_table(summary, summary_path(path))
            print(f"wrote {len(decisions)} decision(s) to {path} and the statistics to {summary_path(path)}")
    return 0
