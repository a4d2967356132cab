"""Named scenarios: reset-options bundles (some with a target schedule) for the environment.

>>> options = scenarios.get("cooldown-a").options(np.random.default_rng(0))
>>> obs, info = env.reset(seed=0, options=options)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from npprl.envs.mdp import TargetSampler
from npprl.plant.limits import TECH_SPEC_HEATUP_RATE_C_PER_H

COOLDOWN_START = {"pressure_kgcm2": 33.0, "level_pct": 80.0, "temperature_c": 160.0, "steady": True}
COOLDOWN_TARGET = {"pressure_kgcm2": 25.0, "level_pct": 50.0, "temperature_c": 100.0}
TARGET_STEP_S = 7200.0


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    build: Callable[[np.random.Generator], dict[str, Any]]

    def options(self, rng: np.random.Generator) -> dict[str, Any]:
        """Reset options for one episode (random parts drawn from ``rng``)."""
        return self.build(rng)


def _paper_heatup(rng: np.random.Generator) -> dict[str, Any]:
    return {}


def _table1(rng: np.random.Generator) -> dict[str, Any]:
    sampler = TargetSampler(
        pressure_kgcm2=(30.0, 45.0), level_pct=(50.0, 50.0), temperature_c=(171.0, 176.0)
    )
    return {"target": sampler.sample(rng)}


def _tech_spec_heatup(rng: np.random.Generator) -> dict[str, Any]:
    return {**_table1(rng), "heatup_rate_limit_c_per_h": TECH_SPEC_HEATUP_RATE_C_PER_H}


def _cooldown_a(rng: np.random.Generator) -> dict[str, Any]:
    return {"initial_condition": dict(COOLDOWN_START), "target": dict(COOLDOWN_TARGET)}


def _cooldown_b(rng: np.random.Generator) -> dict[str, Any]:
    start = {k: v for k, v in COOLDOWN_START.items() if k != "steady"}
    return {
        "initial_condition": dict(COOLDOWN_START),
        "target": start | {"pressure_kgcm2": COOLDOWN_TARGET["pressure_kgcm2"]},
    }


def _target_steps(rng: np.random.Generator) -> dict[str, Any]:
    sampler = TargetSampler()
    return {
        "target": sampler.sample(rng),
        "target_schedule": [
            (TARGET_STEP_S, sampler.sample(rng)),
            (2 * TARGET_STEP_S, sampler.sample(rng)),
        ],
    }


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "paper-heatup",
            "the paper's training distribution: random snapshot, "
            "random target (P 20–35, V 20–60, T 110–180)",
            _paper_heatup,
        ),
        Scenario(
            "table1",
            "paper snapshot; target the paper's Table 1 final condition "
            "(P 30–45 kg/cm², V 50%, T 171–176 °C)",
            _table1,
        ),
        Scenario(
            "tech-spec-heatup",
            "as table1, under the technical specifications' heat-up-rate limit "
            f"({TECH_SPEC_HEATUP_RATE_C_PER_H:g} °C/h over any hour)",
            _tech_spec_heatup,
        ),
        Scenario(
            "cooldown-a",
            "the paper's untrained cooldown: steady at 33 kg/cm², 80%, "
            "160 °C; target 25 kg/cm², 50%, 100 °C",
            _cooldown_a,
        ),
        Scenario(
            "cooldown-b", "same start; only the pressure target changes, to 25 kg/cm²", _cooldown_b
        ),
        Scenario("target-steps", "paper snapshot; a new random target every 2 h", _target_steps),
    )
}


def get(name: str) -> Scenario:
    """The scenario of that name (ValueError lists the names)."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; known: {sorted(SCENARIOS)}") from None
