"""The study report's human-vs-VLM bootstrap, row-wise (as it was: each resample pools its
participants' decisions and recomputes the figure) against from counts (stats.Counts: what the
report runs now), on a made-up study of 30 participants x 40 decisions, taking turns, three
runs each. Not a test: `PYTHONPATH=$PWD .venv/bin/python -m tests.studies.bench_report`
(docs/BENCHMARKS.md)."""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from vlmnav_app.studies.report import _pairs, load_study
from vlmnav_app.studies.stats import agreement, agreement_counts, cohen_kappa, estimate, estimate_counts, kappa_counts

from tests.studies.test_report import block_row, write_participant


def made_up_study(root: Path, participants: int = 30, episodes: int = 8, decisions: int = 5) -> Path:
    rng = np.random.default_rng(0)
    (root / "study.json").write_text(json.dumps({"title": "bench"}))
    for number in range(1, participants + 1):
        rows = []
        for episode in range(episodes):
            for _ in range(decisions):
                vlm = int(rng.integers(0, 5))
                human = vlm if rng.random() < 0.6 else int(rng.integers(0, 5))
                rows.append(block_row(episode + 2, human, vlm))
        write_participant(root, number, f"P{number:02d}", rows)
    return root


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        data = load_study(made_up_study(Path(folder)))
    codes = sorted({r["participant"] for r in data.decisions})
    pairs = [_pairs([r for r in data.decisions if r["participant"] == code]) for code in codes]
    labels = sorted({c for unit in pairs for pair in unit for c in pair})
    pooled = lambda units: [pair for unit in units for pair in unit]  # noqa: E731
    ways = {
        "row-wise": lambda: (estimate(pairs, lambda us: agreement(pooled(us))),
                             estimate(pairs, lambda us: cohen_kappa(pooled(us)))),
        "counts": lambda: (estimate_counts(pairs, agreement_counts()), estimate_counts(pairs, kappa_counts(labels))),
    }
    times: dict[str, list[float]] = {name: [] for name in ways}
    for _ in range(3):
        for name, way in ways.items():
            started = time.perf_counter()
            way()
            times[name].append(time.perf_counter() - started)
    print(f"pooled agreement + Cohen's kappa, {len(pairs)} participants, {sum(map(len, pairs))} decisions, "
          "2000 resamples each:")
    for name, values in times.items():
        print(f"  {name}: median {statistics.median(values):.2f} s ({', '.join(f'{v:.2f}' for v in values)})")


if __name__ == "__main__":
    main()
