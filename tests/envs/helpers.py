"""Helpers of the environment tests: the registered environment, a random-action rollout."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

import npprl  # noqa: F401  (registers the environment)


def make(**kwargs: Any) -> gym.Env[Any, Any]:
    return gym.make("npprl/Heatup-v1", **kwargs)


def rollout(
    env: gym.Env[Any, Any],
    seed: int,
    steps: int,
    action_seed: int = 0,
    options: dict[str, Any] | None = None,
) -> list[tuple[Any, ...]]:
    """(obs, reward, terminated, truncated, info) per step, resetting on episode end."""
    rng = np.random.default_rng(action_seed)
    obs, info = env.reset(seed=seed, options=options)
    out: list[tuple[Any, ...]] = [(obs, 0.0, False, False, info)]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 5))
        out.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            obs, info = env.reset()
            out.append((obs, 0.0, False, False, info))
    return out
