"""Task distributions: what an episode reset without options starts from and aims at.

* ``paper`` (the default): one of the paper's three snapshots (bubble just created, level
  30/50/90%, 80 °C), a target drawn from the paper's ranges (P 20–35 kg/cm², V 20–60%,
  T 110–180 °C). Exactly the paper's training distribution.
* ``whole``: the whole reachable task, for an operator that must do everything the suites and
  the console ask. Half the episodes start at a paper snapshot, half at a steady state drawn
  over the plant's operating region (P 20–40 kg/cm², V 25–80%, T 100–175 °C: mid-heat-up
  states, the cooldown's start); targets over the reachable space (P 20–45 kg/cm², V 20–60%,
  T 100–180 °C, Table 1's final conditions included), every draw refused and redrawn where the
  plant could not hold it (``npprl.envs.mdp.target_problem``); and in 30% of the episodes the
  target changes once or twice, at random times between 30 min and 4.5 h; and in 30% (drawn
  on their own) a heat-up-rate limit between 20 and 55 °C/h is in force (the tech-spec
  suite's 28 °C/h among them), which an agent sees with ``observe_rate_limit``.
* ``wide``: ``whole`` with level targets over the operating region, 20–80% (``whole``'s stop
  at 60%, so cooldown-b, which holds its start's 80%, asks for a target ``whole`` never
  draws). Every other draw as ``whole``'s, from the same generator in the same order.
* ``wide-limits``: ``wide`` with the heat-up-rate limit in force in 60% of the episodes
  (``wide``'s 30%), for an agent that must learn to heat up under a limit as well as without
  one (npprl 0.6's agents spread 35–100% across seeds on the tech-spec suite). Every draw as
  ``wide``'s except which episodes get a limit.

A draw uses the episode's own generator, so a seed gives the same episode, bit for bit.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from npprl.envs.mdp import TARGET_KEYS, TargetSampler, target_problem
from npprl.plant import PlantParams

WHOLE_TARGETS = TargetSampler(
    pressure_kgcm2=(20.0, 45.0), level_pct=(20.0, 60.0), temperature_c=(100.0, 180.0)
)
WIDE_TARGETS = replace(WHOLE_TARGETS, level_pct=(20.0, 80.0))
RATE_LIMIT_SHARE = 0.3
LIMITED_RATE_LIMIT_SHARE = 0.6
DRAWN_TASKS = {
    "whole": (WHOLE_TARGETS, RATE_LIMIT_SHARE),
    "wide": (WIDE_TARGETS, RATE_LIMIT_SHARE),
    "wide-limits": (WIDE_TARGETS, LIMITED_RATE_LIMIT_SHARE),
}
"""The tasks whose episodes ``whole`` draws: their target ranges and the share of episodes
with a heat-up-rate limit."""
TASKS = ("paper", *DRAWN_TASKS)
WHOLE_STARTS = {
    "pressure_kgcm2": (20.0, 40.0),
    "level_pct": (25.0, 80.0),
    "temperature_c": (100.0, 175.0),
}
STEADY_SHARE = 0.5
SCHEDULE_SHARE = 0.3
SCHEDULE_WINDOW_S = (1800.0, 16200.0)
RATE_LIMITS_C_PER_H = (20.0, 55.0)
"""Heat-up-rate limits of the whole task: from the authors' 28 °C/h check's neighbourhood
up to the 55 °C/h (100 °F/h) of a typical PWR technical specification."""


def check(task: Any) -> str:
    if task not in TASKS:
        raise ValueError(f"task = {task!r}: use one of {list(TASKS)}")
    return str(task)


def steady_start(rng: np.random.Generator, params: PlantParams) -> dict[str, Any]:
    """A steady state over the operating region that the plant can hold (drawn again until
    ``target_problem`` has nothing against it)."""
    while True:
        p, v, t = (float(rng.uniform(*WHOLE_STARTS[k])) for k in TARGET_KEYS)
        if target_problem(p, v, t, params) is None:
            return dict(zip(TARGET_KEYS, (p, v, t), strict=True)) | {"steady": True}


def whole(
    rng: np.random.Generator,
    params: PlantParams,
    targets: TargetSampler = WHOLE_TARGETS,
    rate_limit_share: float = RATE_LIMIT_SHARE,
) -> dict[str, Any]:
    """Reset options of one ``whole`` episode (``initial_condition`` None: a paper
    snapshot, drawn by the environment as for ``paper``); ``targets``: the ranges of its
    targets (``WIDE_TARGETS`` for ``wide``); ``rate_limit_share``: the chance that a
    heat-up-rate limit is in force."""
    options: dict[str, Any] = {"target": targets.sample(rng, params)}
    if rng.random() < STEADY_SHARE:
        options["initial_condition"] = steady_start(rng, params)
    if rng.random() < SCHEDULE_SHARE:
        times = np.sort(rng.uniform(*SCHEDULE_WINDOW_S, size=int(rng.integers(1, 3))))
        options["target_schedule"] = [(float(t), targets.sample(rng, params)) for t in times]
    if rng.random() < rate_limit_share:  # drawn last: the draws above are the npprl 0.3 task's
        options["heatup_rate_limit_c_per_h"] = float(rng.uniform(*RATE_LIMITS_C_PER_H))
    return options
