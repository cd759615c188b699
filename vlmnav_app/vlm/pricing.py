"""Approximate prices per model family, to put a dollar figure next to token counts.

APPROXIMATE, USD per million tokens, list prices for short prompts as published by the providers
in 2026; they change often and ignore caching, batch discounts, free tiers and long-context
tiers. Pass your own table to a backend's settings for real accounting. The first matching
pattern (fnmatch, case-insensitive) wins; a model that matches none costs 0.0 (right for local
servers such as Ollama, unknown for anything else).
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass


@dataclass(frozen=True)
class Price:
    input_per_mtok: float  # USD per 1e6 input (prompt + image) tokens
    output_per_mtok: float  # USD per 1e6 output tokens (thinking tokens included)


DEFAULT_PRICES: tuple[tuple[str, Price], ...] = (
    ("gemini-*flash-lite*", Price(0.10, 0.40)),
    ("gemini-*flash*", Price(0.50, 3.00)),
    ("gemini-*pro*", Price(2.00, 12.00)),
    ("gpt-4o-mini*", Price(0.15, 0.60)),
    ("gpt-4o*", Price(2.50, 10.00)),
    ("gpt-4.1-mini*", Price(0.40, 1.60)),
    ("gpt-4.1*", Price(2.00, 8.00)),
)


def price_for(model: str, table: tuple[tuple[str, Price], ...] = DEFAULT_PRICES) -> Price | None:
    name = model.lower().removeprefix("models/")
    for pattern, price in table:
        if fnmatch.fnmatchcase(name, pattern.lower()):
            return price
    return None


def estimate_cost(
    model: str,
    input_tokens: int,
    output_tokens: int,
    table: tuple[tuple[str, Price], ...] = DEFAULT_PRICES,
) -> float:
    """Approximate cost in USD of one call; 0.0 for a model the table does not know."""
    price = price_for(model, table)
    if price is None:
        return 0.0
    return (input_tokens * price.input_per_mtok + output_tokens * price.output_per_mtok) / 1e6
