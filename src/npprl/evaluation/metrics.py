"""Metrics over evaluated episodes (the evaluation JSON's ``metrics`` object)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from npprl.envs import mdp
from npprl.envs.rollout import Episode
from npprl.plant import DEVICES, Violation

VIOLATIONS = tuple(v.label for v in Violation if v.label)


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion."""
    if n <= 0:
        raise ValueError(f"n = {n}: need at least one episode")
    if not 0 <= successes <= n:
        raise ValueError(f"successes = {successes} outside [0, {n}]")
    p = successes / n
    denom = 1.0 + z * z / n
    center = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, center - half), min(1.0, center + half)


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def aggregate(episodes: Sequence[Episode]) -> dict[str, Any]:
    """All metrics of a set of episodes (schema: docs/results.md)."""
    n = len(episodes)
    if n == 0:
        raise ValueError("no episodes to aggregate")
    successes = sum(e.success for e in episodes)
    lo, hi = wilson_interval(successes, n)
    finals = [e.final_info for e in episodes]
    deviation = np.array([[f["target"][k] - f[k] for k in mdp.TARGET_KEYS] for f in finals])
    objectives = (*mdp.OBJECTIVES, "all")
    travel = np.array([[e.device_travel[d] for d in DEVICES] for e in episodes])
    returns = np.array([e.episode_return for e in episodes])
    return {
        "episodes": n,
        "success_rate": successes / n,
        "success_ci95": [lo, hi],
        "violation_rate": float(np.mean([e.violation is not None for e in episodes])),
        "violations": {v: float(np.mean([e.violation == v for e in episodes])) for v in VIOLATIONS},
        "objective_met_rate": {
            o: float(np.mean([f["objectives_met"][o] for f in finals])) for o in mdp.OBJECTIVES
        },
        "reached_rate": {
            o: float(np.mean([e.first_met_s[o] is not None for e in episodes])) for o in objectives
        },
        "median_time_to_reach_s": {
            o: _median([t for e in episodes if (t := e.first_met_s[o]) is not None])
            for o in objectives
        },
        "final_abs_deviation_median": {
            o: float(np.median(np.abs(deviation[:, j]))) for j, o in enumerate(mdp.OBJECTIVES)
        },
        "max_heatup_rate_c_per_h": float(max(e.max_heatup_rate_c_per_h for e in episodes)),
        "device_travel_mean": {
            **{d: float(travel[:, j].mean()) for j, d in enumerate(DEVICES)},
            "total": float(travel.sum(axis=1).mean()),
        },
        "return_mean": float(returns.mean()),
        "return_std": float(returns.std()),
        "steps_mean": float(np.mean([e.steps for e in episodes])),
    }
