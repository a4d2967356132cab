"""Evaluation suites: a fixed, seeded list of episodes per suite."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from npprl.envs import scenarios

SUITES = tuple(scenarios.SCENARIOS)


@dataclass(frozen=True)
class SuiteEpisodes:
    seeds: list[int]
    options: list[dict[str, Any]]


def episodes(suite: str, n: int, seed: int) -> SuiteEpisodes:
    """n episodes of ``suite``: episode k resets with seed + k, and its scenario's random
    parts come from a generator seeded (seed, k)."""
    if n < 1:
        raise ValueError(f"episodes = {n}: need at least 1")
    scenario = scenarios.get(suite)
    seeds = [seed + k for k in range(n)]
    options = [scenario.options(np.random.default_rng([seed, k])) for k in range(n)]
    return SuiteEpisodes(seeds, options)
