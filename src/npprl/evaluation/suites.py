"""Evaluation suites: a fixed, seeded list of episodes per suite.

The environment's scenarios, plus ``robustness``: paper-heatup episodes on perturbed plants
(RCP heat ±20%, decay heat x0.5–x2, RHR Hx UA ±20%, spray capacity ±20%, each drawn per
episode) seen through noisy sensors (1 sigma: P 0.2 kg/cm², V 0.5%, T 0.5 °C); and
``tech-spec``: paper-heatup episodes under a heat-up-rate limit of 28 °C/h (the check in the
authors' code), whose breach ends the episode in the violation ``heatup_rate``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from npprl.envs import mdp, scenarios
from npprl.envs.rollout import Controller
from npprl.plant import PlantParams
from npprl.plant.limits import TECH_SPEC_HEATUP_RATE_C_PER_H

ROBUSTNESS = "robustness"
TECH_SPEC = "tech-spec"
SUITES = (*scenarios.SCENARIOS, ROBUSTNESS, TECH_SPEC)
SENSOR_SIGMA = np.array([0.2, 0.5, 0.5])
"""Sensor noise of the robustness suite, 1 sigma: P [kg/cm²], V [%], T [°C]."""


@dataclass(frozen=True)
class SuiteEpisodes:
    seeds: list[int]
    options: list[dict[str, Any]]
    sensor_sigma: NDArray[np.float64] | None = None
    """Sensor noise the controller sees (1 sigma of P, V, T), or None."""
    heatup_rate_limit_c_per_h: float | None = None
    """The environment's heat-up-rate limit for this suite, or None."""


def perturbed_params(rng: np.random.Generator) -> dict[str, float]:
    """One robustness draw of plant-parameter overrides."""
    base = PlantParams()
    return {
        "rcp_heat_w": base.rcp_heat_w * rng.uniform(0.8, 1.2),
        "decay_heat_w": base.decay_heat_w * float(np.exp(rng.uniform(np.log(0.5), np.log(2)))),
        "rhr_ua_w_per_k": base.rhr_ua_w_per_k * rng.uniform(0.8, 1.2),
        "spray_max_kg_s": base.spray_max_kg_s * rng.uniform(0.8, 1.2),
    }


def episodes(suite: str, n: int, seed: int) -> SuiteEpisodes:
    """n episodes of ``suite``: episode k resets with seed + k, and its random parts come
    from a generator seeded (seed, k)."""
    if n < 1:
        raise ValueError(f"episodes = {n}: need at least 1")
    if suite not in SUITES:
        raise ValueError(f"unknown suite {suite!r}; known: {list(SUITES)}")
    seeds = [seed + k for k in range(n)]
    if suite == ROBUSTNESS:
        rngs = [np.random.default_rng([seed, k]) for k in range(n)]
        return SuiteEpisodes(
            seeds, [{"plant_params": perturbed_params(r)} for r in rngs], SENSOR_SIGMA
        )
    if suite == TECH_SPEC:
        scenario = scenarios.get("paper-heatup")
        return SuiteEpisodes(
            seeds,
            [scenario.options(np.random.default_rng([seed, k])) for k in range(n)],
            heatup_rate_limit_c_per_h=TECH_SPEC_HEATUP_RATE_C_PER_H,
        )
    scenario = scenarios.get(suite)
    return SuiteEpisodes(
        seeds, [scenario.options(np.random.default_rng([seed, k])) for k in range(n)]
    )


class NoisySensors:
    """Shows a controller noisy measurements: P, V and T with Gaussian noise, and the
    features derived from them (60-s change, PT and level margins) recomputed from the
    noisy values. The plant and the reward see the truth."""

    def __init__(self, controller: Controller, sigma: NDArray[np.float64], seed: int) -> None:
        self.controller = controller
        self.sigma = np.asarray(sigma, dtype=np.float64)
        self.rng = np.random.default_rng(seed)
        self.previous: NDArray[np.float64] | None = None

    def __call__(self, obs: dict[str, NDArray[np.float32]]) -> NDArray[np.float32]:
        true = mdp.denormalize_goal(obs["achieved_goal"])
        measured = true + self.rng.normal(0.0, 1.0, true.shape) * self.sigma
        if self.previous is None or self.previous.shape != measured.shape:
            self.previous = measured
        features = np.array(obs["observation"], dtype=np.float32)
        rate = features[:, 3].astype(np.float64) * mdp.HEATUP_RATE_SCALE
        features[:, : len(mdp.FEATURES)] = mdp.features(measured, self.previous, rate)
        self.previous = measured
        noisy = {
            "observation": features,
            "achieved_goal": mdp.normalize_goal(measured),
            "desired_goal": obs["desired_goal"],
        }
        return self.controller(noisy)
