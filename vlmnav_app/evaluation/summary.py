"""Episode records -> one summary (what DIR/summary.json holds and the tables print).

SR and SPL are means over subtasks (GOAT-Bench's convention; an ObjectNav episode is one subtask,
so for ObjectNav they are means over episodes). An episode that raised counts with every subtask
failed. Sums use math.fsum, so the summary does not depend on the order episodes finished in.
"""

from __future__ import annotations

import math
from typing import Any, Iterable

MODALITIES = ("object", "description", "image")
_COUNTS = (
    "steps",
    "collisions",
    "vlm_calls",
    "invalid_answers",
    "vlm_errors",
    "input_tokens",
    "output_tokens",
    "cost_usd",
)


def _mean(values: list[float]) -> float | None:
    return math.fsum(values) / len(values) if values else None


def _ratio(numerator: float, denominator: float) -> float | None:
    return numerator / denominator if denominator else None


def summarize(records: Iterable[dict[str, Any]], *, selected: int | None = None) -> dict[str, Any]:
    """Aggregate episode records (as written to episodes.jsonl)."""
    records = sorted(records, key=lambda r: (r.get("index", 0), r.get("episode_id", "")))
    subtasks = [s for r in records for s in r.get("subtasks", [])]
    totals = {name: math.fsum(float(r.get(name, 0) or 0) for r in records) for name in _COUNTS}
    steps = totals["steps"]
    summary: dict[str, Any] = {
        "episodes_selected": selected if selected is not None else len(records),
        "episodes_run": len(records),
        "episodes_failed": sum(1 for r in records if r.get("status") != "ok"),
        "subtasks": len(subtasks),
        "sr": _mean([float(s["success"]) for s in subtasks]),
        "spl": _mean([float(s["spl"]) for s in subtasks]),
        "episode_sr": _mean([float(r.get("success", 0.0)) for r in records]),
    }
    for kind in MODALITIES:
        of_kind = [s for s in subtasks if s.get("goal_kind") == kind]
        summary[f"sr_{kind}"] = _mean([float(s["success"]) for s in of_kind])
        summary[f"spl_{kind}"] = _mean([float(s["spl"]) for s in of_kind])
        summary[f"subtasks_{kind}"] = len(of_kind)
    summary.update(
        {
            "stop_rate": _mean([1.0 if s.get("stopped") else 0.0 for s in subtasks]),
            "steps": int(steps),
            "steps_per_subtask": _ratio(steps, len(subtasks)),
            "collisions_per_step": _ratio(totals["collisions"], steps),
            "invalid_answer_rate": _ratio(totals["invalid_answers"], totals["vlm_calls"]),
            "vlm_error_rate": _ratio(totals["vlm_errors"], totals["vlm_calls"]),
            "vlm_calls": int(totals["vlm_calls"]),
            "vlm_calls_per_step": _ratio(totals["vlm_calls"], steps),
            "input_tokens": int(totals["input_tokens"]),
            "output_tokens": int(totals["output_tokens"]),
            "tokens_per_step": _ratio(totals["input_tokens"] + totals["output_tokens"], steps),
            "cost_usd": totals["cost_usd"],
            "wall_time_s": math.fsum(float(r.get("wall_time_s", 0.0)) for r in records),
            "mean_final_distance_m": _mean(
                [float(s["final_distance_m"]) for s in subtasks if _finite(s.get("final_distance_m"))]
            ),
            "code_versions": sorted({r["code"] for r in records if r.get("code")}),
            "failed_episodes": [
                {"episode_id": r.get("episode_id"), "error": r.get("error")} for r in records if r.get("status") != "ok"
            ][:20],
        }
    )
    return summary


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


# Fields that change from one run to the next even with the same seed (for comparisons).
TIMING_FIELDS = ("wall_time_s",)
