"""Where an in-flight eval stands against what the machine allows (issue 30's roofline).

With N episodes in flight against a model that answers in L seconds, a step takes at least one
latency: at most N / L steps per second (the latency bound). Each step also costs c seconds of
CPU (all in: rendering, the method, the SDK's calls, records, start-up shared over the steps),
and `cores` cores give at most cores / c steps per second (the CPU bound). The achievable rate
is the smaller of the two; the benchmark reports its run as a fraction of that.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Roofline:
    cpu_ms_per_step: float  # c
    cores: int
    latency_bound: float  # N / L, steps per second
    cpu_bound: float  # cores / c, steps per second
    achieved: float  # steps per second
    bound_by: str  # "latency" | "cpu": the smaller bound

    @property
    def bound(self) -> float:
        return min(self.latency_bound, self.cpu_bound)

    @property
    def fraction(self) -> float:
        return self.achieved / self.bound if self.bound > 0 else 0.0

    def as_row(self) -> dict:
        return {**asdict(self), "latency_bound": round(self.latency_bound, 2), "cpu_bound": round(self.cpu_bound, 2),
                "cpu_ms_per_step": round(self.cpu_ms_per_step, 1), "achieved": round(self.achieved, 2),
                "fraction_of_roofline": round(self.fraction, 3)}


def roofline(in_flight: int, latency_s: float, cpu_s: float, steps: float, achieved: float,
             cores: int | None = None) -> Roofline:
    """`cpu_s` of CPU over `steps` steps at `achieved` steps per second, `in_flight` episodes at
    once against a `latency_s` model, on `cores` cores (default: the cores this process may run on)."""
    cores = cores or len(os.sched_getaffinity(0))
    c = cpu_s / steps if steps > 0 else float("inf")
    latency_bound = in_flight / latency_s if latency_s > 0 else float("inf")
    cpu_bound = cores / c if c > 0 else float("inf")
    return Roofline(cpu_ms_per_step=1000 * c, cores=cores, latency_bound=latency_bound, cpu_bound=cpu_bound,
                    achieved=achieved, bound_by="latency" if latency_bound <= cpu_bound else "cpu")
