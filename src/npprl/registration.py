"""Registers npprl's environments with Gymnasium (done by ``import npprl``)."""

from __future__ import annotations

import gymnasium as gym

ENV_ID = "npprl/Heatup-v0"
MAX_EPISODE_STEPS = 360  # 21,600 s of plant time at 60 s per step


def register() -> None:
    if ENV_ID in gym.registry:
        return
    gym.register(
        id=ENV_ID,
        entry_point="npprl.envs.heatup:HeatupEnv",
        vector_entry_point="npprl.envs.vector:HeatupVectorEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )
