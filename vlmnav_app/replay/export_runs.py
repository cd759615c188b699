"""What an export reads: one run (eval, episode, console recording) through reader.py, or a whole
study directory, whose participants' folders are console recordings of their own."""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError
from ..studies.report import is_study
from .reader import ReplayRun, open_run, run_kind


def open_runs(path: str | Path, study: bool = True) -> list[ReplayRun]:
    """The run at `path`, or (a study directory, when `study`) each participant's recording in order."""
    path = Path(path)
    if not (study and path.is_dir() and is_study(path)):
        return [open_run(path)]
    runs = [open_run(folder) for folder in sorted(p for p in path.iterdir() if p.is_dir()) if _is_run(folder)]
    if not runs:
        raise UserError(f"{path}: a study with no participant's recording in it")
    return runs


def _is_run(folder: Path) -> bool:
    try:
        run_kind(folder)
    except UserError:
        return False
    return True
