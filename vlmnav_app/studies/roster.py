"""Who has taken part in a study: the participant folders on disk (`pNNN-CODE/participant.json`).

The folders are the one authority on codes and numbers (issue 27, "participants are people"), so
that a restart changes nothing: a code that has a folder is in use, and only the browser that
started it (its session cookie, kept as a digest) may take it up again; a new participant's
number is one more than the highest on disk, and the folder is created with `mkdir` that fails
on an existing one, so no folder is ever written by two participants or overwritten.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import threading
from dataclasses import dataclass
from pathlib import Path

from vlmnav_app.errors import UserError

from .protocol import CODE_PATTERN

PARTICIPANT_FILE = "participant.json"
FOLDER_PATTERN = re.compile(r"p(\d{3,})-(" + CODE_PATTERN.pattern + r")")


def browser_digest(session_id: str | None) -> str | None:
    """What participant.json keeps of the browser's session cookie: a digest (the folder's
    reader cannot become that browser); None for a connection without a cookie."""
    if not session_id or session_id.startswith("anonymous-"):
        return None
    return hashlib.sha256(session_id.encode()).hexdigest()


@dataclass(frozen=True)
class Claim:
    number: int
    directory: Path
    saved: dict | None  # the returning participant's participant.json; None for a new one


class Roster:
    def __init__(self, root: Path):
        self.root = Path(root)
        self.lock = threading.Lock()

    def folders(self) -> dict[str, tuple[int, Path]]:
        """code -> (number, folder) for every participant folder."""
        found = {}
        for entry in self.root.iterdir() if self.root.is_dir() else ():
            match = FOLDER_PATTERN.fullmatch(entry.name)
            if match and entry.is_dir():
                found[match.group(2)] = (int(match.group(1)), entry)
        return found

    def claim(self, code: str, browser: str | None, first_save) -> Claim:
        """The code's place: a new folder (its participant.json written by `first_save(claim)`
        under the lock), or the folder this browser started. A code in use is one line."""
        with self.lock:
            folders = self.folders()
            if code in folders:
                number, directory = folders[code]
                saved = read_participant(directory)
                if browser is None or saved is None or saved.get("browser") != browser:
                    raise UserError(f"the code {code} is already in use in this study: "
                                    "check it, or ask the experimenter for a new one")
                return Claim(number, directory, saved)
            number = max((n for n, _ in folders.values()), default=0) + 1
            directory = self.root / f"p{number:03d}-{code}"
            directory.mkdir(parents=False, exist_ok=False)
            claim = Claim(number, directory, None)
            first_save(claim)
            return claim


def read_participant(directory: Path) -> dict | None:
    try:
        data = json.loads((directory / PARTICIPANT_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def write_participant(directory: Path, data: dict) -> None:
    """Replace participant.json whole (a temporary file, fsync'ed, renamed): a kill leaves the
    old file or the new one, never half of one."""
    path = directory / PARTICIPANT_FILE
    temporary = directory / f".{PARTICIPANT_FILE}.tmp"
    with open(temporary, "w", encoding="utf-8") as handle:
        handle.write(json.dumps(data, indent=2))
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, path)
