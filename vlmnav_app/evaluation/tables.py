"""Markdown tables in the shape of the paper's: ObjectNav `Method | Backend | SR | SPL`, GOAT with
the per-modality columns (Image SR, Object SR, Description SR), plus an optional details table.
The Backend column names who chose the actions (a privileged oracle is marked as one), so that
no oracle row can be read as a VLM's result."""

from __future__ import annotations

from typing import Any, Sequence

Row = tuple[str, dict[str, Any]]  # (label, summary)


def _percent(value: Any) -> str:
    return "-" if value is None else f"{100.0 * value:.1f}%"


def _fixed(value: Any, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _backend(summary: dict[str, Any]) -> str:
    return summary.get("backend") or "-"  # runs written before the column: not recorded


def _markdown(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    widths = [max(len(str(c)) for c in column) for column in zip(header, *rows)]
    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(str(c).ljust(w) for c, w in zip(cells, widths)) + " |"
    separator = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(header), separator, *(line(r) for r in rows)])


def results_table(task: str, rows: Sequence[Row]) -> str:
    """The paper's table: Method | SR | SPL (GOAT: + Image SR | Object SR | Description SR)."""
    if task == "goat":
        header = ["Method", "Backend", "SR", "SPL", "Image SR", "Object SR", "Description SR"]
        body = [
            [label, _backend(s), _percent(s["sr"]), _fixed(s["spl"]), _percent(s.get("sr_image")),
             _percent(s.get("sr_object")), _percent(s.get("sr_description"))]
            for label, s in rows
        ]
    else:
        header = ["Method", "Backend", "SR", "SPL"]
        body = [[label, _backend(s), _percent(s["sr"]), _fixed(s["spl"])] for label, s in rows]
    return _markdown(header, body)


def details_table(rows: Sequence[Row]) -> str:
    """What the paper's tables leave out: how many episodes, failures, collisions, calls, cost."""
    header = ["Method", "Backend", "Episodes", "Failed", "Subtasks", "Stop rate", "Steps/subtask",
              "Collisions/step", "Invalid answers", "VLM calls/step", "Tokens/step", "Cost (USD)"]
    body = [
        [label, _backend(s), str(s["episodes_run"]), str(s["episodes_failed"]), str(s["subtasks"]),
         _percent(s.get("stop_rate")), _fixed(s.get("steps_per_subtask"), 1),
         _fixed(s.get("collisions_per_step")), _percent(s.get("invalid_answer_rate")),
         _fixed(s.get("vlm_calls_per_step"), 2), _fixed(s.get("tokens_per_step"), 0),
         _fixed(s.get("cost_usd"), 4)]
        for label, s in rows
    ]
    return _markdown(header, body)
