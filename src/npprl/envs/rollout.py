"""Run a controller over a fixed set of episodes, all in one batched plant."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from npprl.envs import mdp
from npprl.envs.vector import HeatupVectorEnv
from npprl.plant import PlantParams

Controller = Callable[[dict[str, NDArray[np.float32]]], NDArray[np.float32]]


@dataclass(frozen=True)
class Episode:
    """What one episode did."""

    seed: int
    steps: int
    episode_return: float
    reward_terms: dict[str, float]
    final_info: dict[str, Any]

    @property
    def success(self) -> bool:
        """All three objectives met at the last step, and no violation."""
        return bool(self.final_info["is_success"])

    @property
    def violation(self) -> str | None:
        return self.final_info["violation"]  # type: ignore[no-any-return]


def run_episodes(
    controller: Controller,
    seeds: Sequence[int],
    options: Sequence[Mapping[str, Any] | None] | None = None,
    max_steps: int = 360,
    observe_devices: bool = False,
    plant_params: PlantParams | None = None,
) -> list[Episode]:
    """One episode per seed (with its reset options), stepped together until each ends by
    a violation or at ``max_steps``. ``controller`` maps a batched observation to actions."""
    n = len(seeds)
    options = list(options) if options is not None else [None] * n
    if len(options) != n:
        raise ValueError(f"{len(options)} option sets for {n} seeds")
    env = HeatupVectorEnv(
        num_envs=n,
        max_episode_steps=max_steps,
        observe_devices=observe_devices,
        plant_params=plant_params,
    )
    batch = env._batch
    for i, (seed, opt) in enumerate(zip(seeds, options, strict=True)):
        batch.reset_env(i, int(seed), dict(opt) if opt else None)
    core = batch.core
    active = np.ones(n, dtype=bool)
    returns = np.zeros(n)
    terms = np.zeros((n, len(mdp.REWARD_TERMS)))
    steps = np.zeros(n, dtype=np.int64)
    finals: list[dict[str, Any] | None] = [None] * n
    obs = core.observation()
    while active.any():
        reward, terminated, truncated = batch.step(controller(obs))
        obs = core.observation()
        now_terms = core.now().terms
        returns[active] += reward[active]
        terms[active] += now_terms[active]
        steps[active] += 1
        ended = active & (terminated | truncated)
        if ended.any():
            infos = core.infos()
            for j in np.flatnonzero(ended).tolist():
                finals[j] = infos[j]
            active &= ~ended
    return [
        Episode(
            int(seeds[i]),
            int(steps[i].item()),
            float(returns[i]),
            dict(zip(mdp.REWARD_TERMS, terms[i].tolist(), strict=True)),
            finals[i] or {},
        )
        for i in range(n)
    ]


def summarize(episodes: Sequence[Episode]) -> dict[str, float]:
    """Success and violation rates, per-objective success, mean return."""
    n = len(episodes)
    met = np.array([[e.final_info["objectives_met"][o] for o in mdp.OBJECTIVES] for e in episodes])
    return {
        "episodes": float(n),
        "success_rate": float(np.mean([e.success for e in episodes])),
        "violation_rate": float(np.mean([e.violation is not None for e in episodes])),
        **{f"{o}_met_rate": float(met[:, j].mean()) for j, o in enumerate(mdp.OBJECTIVES)},
        "mean_return": float(np.mean([e.episode_return for e in episodes])),
    }
