"""A PNG of SR and SPL against one numeric setting (FOV, history length, ...), one line per group."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence


def plot_sweep(
    points: Sequence[tuple[str, float, dict[str, Any]]],  # (group label, x, summary)
    x_name: str,
    out: Path,
    title: str = "",
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups: dict[str, list[tuple[float, dict[str, Any]]]] = {}
    for group, x, summary in points:
        groups.setdefault(group, []).append((x, summary))
    figure, (sr_axis, spl_axis) = plt.subplots(1, 2, figsize=(9, 3.6))
    for group, values in groups.items():
        values.sort(key=lambda v: v[0])
        xs = [v[0] for v in values]
        sr = [100.0 * (v[1]["sr"] or 0.0) for v in values]
        spl = [v[1]["spl"] or 0.0 for v in values]
        sr_axis.plot(xs, sr, marker="o", label=group)
        spl_axis.plot(xs, spl, marker="o", label=group)
    sr_axis.set_ylabel("SR (%)")
    spl_axis.set_ylabel("SPL")
    for axis in (sr_axis, spl_axis):
        axis.set_xlabel(x_name)
        axis.grid(alpha=0.3)
    sr_axis.set_ylim(bottom=0)
    spl_axis.set_ylim(bottom=0)
    if len(groups) > 1 or next(iter(groups), ""):
        sr_axis.legend(fontsize=8)
    if title:
        figure.suptitle(title)
    figure.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out
